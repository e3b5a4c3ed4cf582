"""Belief filters: no mass where the prey would have seen the predator, depletion recovery, truth tracking."""

from __future__ import annotations

import numpy as np
import pytest
from test_small_arena_support import problem_for

from hexplan import ConfigError, Observation
from hexplan.arena import load_arena
from hexplan.assemble import make_component, make_problem
from hexplan.rules import capture_args, capture_mask
from hexplan.simulation import LockstepWorld

FILTERS = ["particle", "occupancy"]
# the occupancy filter's generic path (sampled move tables), which models other than reactive get
SAMPLED = "occupancy-sampled"


def build_filter(problem, name):
    if name == SAMPLED:
        from hexplan_plugins.filters.occupancy import OccupancyFilter, OccupancyParams

        return OccupancyFilter(problem, OccupancyParams(exact=False))
    return make_component("filter", name, problem.arena, problem)


def check_consistent(problem, belief, obs):
    """The belief puts no mass where the observation rules the predator out."""
    w = problem.world.arrays()
    p = belief.probabilities()
    assert p.shape == (problem.world.size,)
    assert p.sum() == pytest.approx(1.0)
    assert (p >= 0).all()
    assert p[~problem.world.free].sum() == 0
    assert p[capture_mask(w, obs.prey, *capture_args(problem.capture))].sum() == 0
    if obs.predator >= 0:
        assert p[obs.predator] == pytest.approx(1.0)
    else:
        assert p[w.visible[obs.prey]].sum() == 0
    states = belief.sample(64, np.random.default_rng(0))
    assert states.shape == (64, problem.predator.state_size) and states.dtype == np.int32
    assert np.all(p[states[:, 0]] > 0)


def play(problem, names, episodes, seed, policy="random"):
    """Episodes with a random-ish prey; yields (obs, {name: belief}) after every update."""
    world = LockstepWorld(problem)
    rng = np.random.default_rng(seed)
    beliefs = {n: build_filter(problem, n) for n in names}
    for _ in range(episodes):
        obs = world.reset(rng)
        for b in beliefs.values():
            b.reset(obs, rng)
        yield obs, beliefs
        while not obs.done:
            moves = world.legal_moves()
            if policy == "random" or rng.random() < 0.3:
                nxt = int(moves[rng.integers(len(moves))])
            else:
                nxt = int(problem.world.next_hop[obs.prey, problem.world.goal])
            obs = world.step(nxt)
            if obs.done:
                break
            for b in beliefs.values():
                b.update(obs, rng)
            yield obs, beliefs


@pytest.mark.parametrize("rules", [("rules=paper",), ("rules=cellworld-2022",), ("predator.speed=1.5", "predator.randomness=0.2")])
def test_no_mass_where_the_prey_would_have_seen_the_predator(tmp_path, rules):
    problem = problem_for(tmp_path, *rules)
    steps = 0
    for obs, beliefs in play(problem, [*FILTERS, SAMPLED], 8, 1):
        for b in beliefs.values():
            check_consistent(problem, b, obs)
        steps += 1
    assert steps > 30


def test_beliefs_follow_the_truth_in_simulated_episodes(tmp_path):
    problem = problem_for(tmp_path)
    w = problem.world.arrays()
    cap = capture_args(problem.capture)
    names = [*FILTERS, SAMPLED]
    support = {n: 0 for n in names}
    mass = {n: 0.0 for n in names}
    baseline = 0.0
    hidden_steps = 0
    for obs, beliefs in play(problem, names, 25, 2, policy="goal"):
        if obs.predator >= 0:
            continue
        hidden_steps += 1
        # what a belief that knows only this observation would give the true cell
        ok = problem.world.free & ~w.visible[obs.prey] & ~capture_mask(w, obs.prey, *cap)
        baseline += 1.0 / ok.sum()
        for n, b in beliefs.items():
            p = b.probabilities()
            support[n] += p[obs.truth] > 0
            mass[n] += p[obs.truth]
    assert hidden_steps > 100
    for n in names:
        assert support[n] / hidden_steps >= 0.9, (n, support[n], hidden_steps)
        # the filters know where the predator can have got to: far better than uniform over hidden cells
        assert mass[n] > 2.0 * baseline, (n, mass[n], baseline)
    # the exact model (particles of cell and destination) is at least as sharp as the cell-only one
    assert mass["particle"] >= 0.9 * mass["occupancy"]


def test_particles_track_the_destination(tmp_path):
    problem = problem_for(tmp_path, "predator.speed=1")
    world = LockstepWorld(problem)
    rng = np.random.default_rng(5)
    pf = make_component("filter", "particle", problem.arena, problem)
    right = total = 0
    for _ in range(10):
        obs = world.reset(rng)
        pf.reset(obs, rng)
        while not obs.done:
            obs = world.step(int(problem.world.next_hop[obs.prey, problem.world.goal]) if rng.random() < 0.5 else obs.prey)
            if obs.done:
                break
            pf.update(obs, rng)
            if obs.predator < 0:
                total += 1
                right += np.any((pf.states[:, 0] == world.predator_state[0]) & (pf.states[:, 1] == world.predator_state[1]))
    assert total > 20 and right / total > 0.5


@pytest.mark.parametrize("name", [*FILTERS, SAMPLED])
def test_depletion_recovers_from_an_impossible_sighting(tmp_path, name):
    problem = problem_for(tmp_path)
    b = build_filter(problem, name)
    rng = np.random.default_rng(3)
    start = problem.world.start
    b.reset(Observation(step=0, prey=start), rng)
    # after one step the predator shows up where no spawn state can have got to
    prey = int(problem.world.grid.neighbours[start][3])
    d = problem.world.distance
    spawn = problem.world.spawn_cells
    cap = capture_args(problem.capture)
    far = next(int(c) for c in problem.world.free_cells
               if problem.world.visible[prey, c] and d[spawn, c].min() >= 3 and not capture_mask(problem.world.arrays(), prey, *cap)[c])
    obs = Observation(step=1, prey=prey, predator=far)
    b.update(obs, rng)
    p = b.probabilities()
    assert p[far] == pytest.approx(1.0)
    s = b.summary()
    assert s["depleted"] if name == "particle" else s["surprises"] == 1
    # and the belief keeps working afterwards
    b.update(Observation(step=2, prey=prey, predator=-1), rng)
    check_consistent(problem, b, Observation(step=2, prey=prey, predator=-1))


@pytest.mark.parametrize("name", [*FILTERS, SAMPLED])
def test_depletion_recovers_when_every_state_is_ruled_out_unseen(tmp_path, name):
    problem = problem_for(tmp_path)
    w = problem.world.arrays()
    cap = capture_args(problem.capture)
    b = build_filter(problem, name)
    rng = np.random.default_rng(4)
    b.reset(Observation(step=0, prey=problem.world.start), rng)
    # a belief sure of cell c, and a prey cell that sees c and every cell c can move to: all ruled out
    free = problem.world.free_cells
    c, prey = next((int(c), int(p)) for c in free for p in free
                   if all(w.visible[p, x] and not capture_mask(w, int(p), *cap)[x] for x in [c, *w.neighbours[c][w.neighbours[c] >= 0]]))
    if name == "particle":
        b.states[:] = (c, c)
    else:
        b.belief[:] = 0.0
        b.belief[c] = 1.0
    obs = Observation(step=1, prey=prey, predator=-1)
    b.update(obs, rng)
    check_consistent(problem, b, obs)
    s = b.summary()
    assert s["depleted"] and s["refills"] == 1 if name == "particle" else s["restarts"] == 1
    assert (b.probabilities() > 0).sum() > 10  # spread over the cells the prey cannot see


@pytest.mark.parametrize("name", [*FILTERS, SAMPLED])
def test_stale_observations_only_rule_out_captures(tmp_path, name):
    problem = problem_for(tmp_path)
    w = problem.world.arrays()
    b = build_filter(problem, name)
    rng = np.random.default_rng(6)
    b.reset(Observation(step=0, prey=problem.world.start), rng)
    prey = problem.world.start
    for step in range(1, 12):
        b.update(Observation(step=step, prey=prey, predator=-1, stale=True), rng)
    p = b.probabilities()
    assert p[capture_mask(w, prey, *capture_args(problem.capture))].sum() == 0
    assert p.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("name", [*FILTERS, SAMPLED])
def test_same_seed_same_belief(tmp_path, name):
    problem = problem_for(tmp_path, "predator.randomness=0.3")

    def run(seed):
        out = []
        for obs, beliefs in play(problem, [name], 2, seed):
            out.append(beliefs[name].probabilities().round(12))
        return np.array(out)

    assert np.array_equal(run(9), run(9))


def test_particle_samples_carry_plausible_destinations(tmp_path):
    problem = problem_for(tmp_path)
    w = problem.world.arrays()
    for name in FILTERS:
        b = build_filter(problem, name)
        b.reset(Observation(step=0, prey=problem.world.start), np.random.default_rng(1))
        states = b.sample(500, np.random.default_rng(2))
        assert np.all(problem.world.free[states[:, 1]])
        assert np.all(w.distance[states[:, 0], states[:, 1]] >= 0)


def test_bad_filter_parameters_are_config_errors(tmp_path):
    path = tmp_path / "arena.yaml"
    path.write_text("name: bad\nlayout: {radius: 3}\nplugins:\n  particle: {particles: 0}\n  occupancy: {mix: 2.0}\n")
    try:
        arena = load_arena(path)
    except ConfigError as exc:  # the loader may check plugin parameters itself
        assert "particles" in str(exc) or "mix" in str(exc)
        return
    problem = make_problem(arena)
    with pytest.raises(ConfigError, match="particles"):
        make_component("filter", "particle", arena, problem)
    with pytest.raises(ConfigError, match="mix"):
        make_component("filter", "occupancy", arena, problem)
