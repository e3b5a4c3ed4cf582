"""``sim-realtime``: the world on a clock (driven here by a fake clock, so nothing depends on timing)."""

from __future__ import annotations

import math

import pytest

from hexplan import Decision
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.errors import ConfigError
from hexplan_plugins.transports._clock import ClockedWorld
from hexplan_plugins.transports.realtime import RealtimeParams, RealtimeTransport, build

ARENA = """\
name: small
layout: {radius: 5}
obstacles: [12, 13, 14, 30, 31]
"""


@pytest.fixture(scope="module")
def arena_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("arena") / "small.yaml"
    path.write_text(ARENA)
    return path


def problem_for(arena_file, *sets):
    return make_problem(load_arena(arena_file, sets))


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.now += max(seconds, 0.0)


def transport(problem, **params):
    clock = FakeClock()
    return RealtimeTransport(problem, RealtimeParams(**params), clock=clock, sleep=clock.sleep), clock


def test_prey_step_period_is_cell_spacing_over_prey_speed(arena_file):
    problem = problem_for(arena_file)
    world = ClockedWorld(problem)
    assert world.period == pytest.approx(problem.arena.spacing / problem.arena.prey.speed_mps)
    assert 0.14 < world.period < 0.15  # the paper's ~150 ms per cell


def test_on_time_decisions_walk_the_prey_along_them(arena_file):
    problem = problem_for(arena_file, ("predator.speed", 0.01))  # a predator that barely moves
    t, clock = transport(problem, time_scale=1.0)
    obs = t.start_episode(0, seed=3)
    path = problem.world.path(problem.world.start, problem.world.goal)
    visited = [obs.prey]
    while not obs.done:
        assert t.deadline_ms() > 0
        obs = t.act(Decision(cell=path[len(visited)]))
        visited.append(obs.prey)
        assert obs.time == pytest.approx(obs.step * t.world.period)
    assert visited == path[: len(visited)]
    assert t.faults()["deadline_misses"] == 0 and t.faults()["late_decisions"] == 0
    assert obs.outcome in ("goal", "capture")


def test_deadline_is_the_wall_time_to_the_next_step_scaled(arena_file):
    problem = problem_for(arena_file)
    t, clock = transport(problem, time_scale=10.0, margin_ms=0.0)
    t.start_episode(0, seed=1)
    assert t.deadline_ms() == pytest.approx(t.world.period / 10 * 1000)
    clock.now += 0.005
    assert t.deadline_ms() == pytest.approx(t.world.period / 10 * 1000 - 5)
    clock.now += 1.0
    assert t.deadline_ms() == 0.0


@pytest.mark.parametrize("late, moves", [("hold", False), ("heading", True)])
def test_a_late_decision_costs_the_step_and_is_counted(arena_file, late, moves):
    problem = problem_for(arena_file, ("predator.speed", 0.01))
    t, clock = transport(problem, late=late)
    obs = t.start_episode(0, seed=2)
    path = problem.world.path(problem.world.start, problem.world.goal)
    w = problem.world

    def ahead_of(i):  # the cell after path[i] in the direction path[i-1] -> path[i]
        return int(w.neighbours[path[i], list(w.neighbours[path[i - 1]]).index(path[i])])

    # walk on time to a cell with room ahead, so that the two policies differ
    i = next(i for i in range(1, len(path) - 2) if ahead_of(i) >= 0)
    for k in range(1, i + 1):
        obs = t.act(Decision(cell=path[k]))
    assert obs.prey == path[i] and not obs.done
    clock.now += t.world.period * 1.5  # the agent thinks too long
    obs = t.act(Decision(cell=path[i + 1]))
    assert obs.step == i + 1
    assert t.faults()["deadline_misses"] == 1 and t.faults()["late_decisions"] == 1
    if moves:
        assert obs.prey == ahead_of(i)  # kept its heading without a decision
    else:
        assert obs.prey == path[i]
        # the late decision was still a legal move from where the prey held: it goes out at the next step
        obs = t.act(Decision(cell=path[i + 1]))
        assert obs.prey == path[i + 1]


def test_counters_are_per_episode(arena_file):
    problem = problem_for(arena_file, ("predator.speed", 0.01))
    t, clock = transport(problem)
    t.start_episode(0, seed=2)
    clock.now += 1.0
    t.act(Decision(cell=t.world.prey))
    assert t.faults()["deadline_misses"] > 0
    t.start_episode(1, seed=2)
    assert t.faults() == {"deadline_misses": 0, "late_decisions": 0, "dropped_decisions": 0}
    assert t.totals["deadline_misses"] > 0


def test_the_predator_takes_its_turn_after_each_prey_step_spread_over_the_period(arena_file):
    # speed 2 in the sub-step form: moves() is always 2, so the turn after prey step k has its
    # sub-steps at k and k + 1/2 periods (hexplan.clock); none before the first prey step
    fast = ClockedWorld(problem_for(arena_file, ("predator.speed", 2.0)))
    fast.reset(5)
    fast.advance(0.99 * fast.period)
    assert fast.predator_moves == 0 and fast.next_predator == pytest.approx(fast.period)
    fast.advance(2.25 * fast.period)
    assert fast.next_predator == pytest.approx(2.5 * fast.period) or fast.done
    # speed 0.5: a turn of 0 or 1 sub-step after each prey step, at its instant; the next event is the
    # turn that follows the next prey step
    world = ClockedWorld(problem_for(arena_file, ("predator.speed", 0.5)))
    world.reset(5)
    world.advance(4.5 * world.period)  # no decisions: the prey holds at the start
    assert world.step == 4 and world.misses == 4
    assert world.next_predator == pytest.approx(5 * world.period) or world.done


def test_the_predator_is_seen_only_with_line_of_sight(arena_file):
    problem = problem_for(arena_file)
    world = ClockedWorld(problem)
    for seed in range(20):
        world.reset(seed)
        obs = world.observe()
        visible = bool(problem.world.visible[obs.prey, obs.truth])
        assert obs.predator == (obs.truth if visible else -1)


def test_same_seed_same_world(arena_file):
    problem = problem_for(arena_file)
    a, b = ClockedWorld(problem), ClockedWorld(problem)
    a.reset(11)
    b.reset(11)
    for k in range(1, 30):
        a.command(a.prey)
        b.command(b.prey)
        a.advance(k * a.period)
        b.advance(k * b.period)
        assert (a.prey, a.predator, a.outcome) == (b.prey, b.predator, b.outcome)


def test_bad_parameters_are_config_errors(arena_file):
    problem = problem_for(arena_file)
    # the params dataclass refuses out-of-range numbers itself (a located issue when read from a file or --set)
    for make in (lambda: RealtimeParams(time_scale=0), lambda: RealtimeParams(late="wander"), lambda: RealtimeParams(margin_ms=-1),
                 lambda: RealtimeParams(time_scale=float("inf")), lambda: RealtimeParams(margin_ms=float("nan"))):
        with pytest.raises((ConfigError, ValueError)):
            build(problem, make(), {})


def test_runs_through_the_agent_loop(arena_file):
    from hexplan.agent import run_episodes

    results = run_episodes(arena_file, "shortest-path", 10, seed=0, episodes=3, transport="sim-realtime",
                           overrides=[("plugins.sim-realtime.time_scale", 50.0)])
    assert [r["outcome"] in ("goal", "capture", "timeout") for r in results] == [True] * 3
    assert all("deadline_misses" in r["faults"] for r in results)
    assert all(math.isfinite(r["steps"]) and r["steps"] >= 1 for r in results)
