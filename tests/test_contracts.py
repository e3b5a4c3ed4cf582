"""The built-in plugins keep the contracts any plugin is held to (hexplan.testing), and the checks catch
components that break them."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from test_small_arena_support import OBSTACLES, RULES

from hexplan import Budget, Decision, Observation
from hexplan.testing import (ContractError, FixedBelief, ScriptedBelief, check_filter, check_planner, check_predator,
                             check_transport, legal_moves, make, make_problem)

SMALL = {"name": "small", "layout": {"radius": 5}, "obstacles": OBSTACLES}


def overrides(rules):
    from hexplan.arena import parse_overrides

    return parse_overrides(rules)


@pytest.fixture(scope="module", params=RULES, ids=lambda r: ",".join(r))
def problem(request):
    return make_problem(SMALL, overrides(request.param))


@pytest.mark.parametrize("name", ["tlppo", "pomcp", "shortest-path"])
def test_builtin_planners_keep_the_planner_contract(problem, name):
    report = check_planner(problem, make("planner", name, problem))
    assert report["decisions"] == 12 * 7 and len(report["reproducible"]) == 2


def test_the_reactive_predator_keeps_its_kernels_and_transition_in_agreement(problem):
    report = check_predator(problem)
    assert report["steps"] == 400 and len(report["transition"]) == 6
    from hexplan_plugins.predators.reactive import TURN_FORM

    # its table turns (the sub-step form only) against its step
    assert report["table"] == "declined" if problem.predator.params[TURN_FORM] > 0 else len(report["table"]) > 0


def test_the_reactive_predators_batch_place_is_its_place(problem):
    assert check_predator(problem, pairs=1, draws=10)["batch_place"] == 1200


def test_check_predator_catches_a_batch_place_that_draws_differently(paper):
    import numba

    @numba.njit
    def one_draw_short(w, params, cells, prey, rng, states):
        for i in range(states.shape[0]):
            states[i, 0] = cells[i]
            states[i, 1] = cells[i]  # no destination drawn

    m = paper.predator
    with pytest.raises(ContractError, match="batch_place and place differ"):
        check_predator(dataclasses.replace(paper, predator=dataclasses.replace(m, batch_place=lambda model: one_draw_short)),
                       pairs=1, draws=10)


def test_check_predator_catches_table_turns_that_disagree_with_step(paper):
    import numba

    @numba.njit
    def frozen(table, params, states, prey, rng, stop, alive):
        pass  # never moves: a turn of speed 0.4 moves 40% of the time

    m = paper.predator
    with pytest.raises(ContractError, match="table_turns and step differ"):
        check_predator(dataclasses.replace(paper, predator=dataclasses.replace(m, table_turns=frozen)), pairs=4)


@pytest.mark.parametrize("name", ["particle", "occupancy"])
def test_builtin_filters_put_no_mass_where_the_prey_would_see_the_predator(problem, name):
    report = check_filter(problem, make("filter", name, problem))
    assert report["unseen"] > 0 and report["seen"] > 0


def test_the_sim_transport_keeps_the_episode_protocol(problem):
    report = check_transport(problem, make("transport", "sim", problem), episodes=3)
    assert report["lockstep"] is True and report["episodes"] == 4  # three, and the first replayed


def test_the_realtime_transport_keeps_the_episode_protocol():
    problem = make_problem({**SMALL, "plugins": {"sim-realtime": {"time_scale": 50.0}}})
    transport = make("transport", "sim-realtime", problem)
    try:
        report = check_transport(problem, transport, episodes=1)
    finally:
        transport.close()
    assert report["lockstep"] is False and report["episodes"] == 1


# -- the checks catch what they should ------------------------------------------------------------------

class Wanderer:
    """A planner that breaks rules on request."""

    def __init__(self, problem, illegal=False, ignore_clock=False, unseeded=False):
        self.problem, self.illegal, self.ignore_clock, self.unseeded = problem, illegal, ignore_clock, unseeded
        self.global_rng = np.random.default_rng()

    def reset(self, rng):
        pass

    def decide(self, observation, belief, budget, rng):
        if self.illegal:
            return Decision(cell=int(self.problem.world.goal))
        if self.ignore_clock and budget.ms is not None:
            time.sleep((budget.ms + 300) / 1000)
        moves = legal_moves(self.problem, observation.prey)
        r = self.global_rng if self.unseeded else rng
        return Decision(cell=int(r.choice(moves)))


@pytest.fixture(scope="module")
def paper():
    return make_problem(SMALL)


def test_check_planner_catches_illegal_moves_ignored_clocks_and_hidden_randomness(paper):
    check_planner(paper, Wanderer(paper), decisions=4)
    with pytest.raises(ContractError, match="not a legal move"):
        check_planner(paper, Wanderer(paper, illegal=True), decisions=2)
    with pytest.raises(ContractError, match="must stop when its time is up"):
        check_planner(paper, Wanderer(paper, ignore_clock=True), budgets=[Budget(ms=5.0)], decisions=2)
    with pytest.raises(ContractError, match="same seed gave different decisions"):
        check_planner(paper, Wanderer(paper, unseeded=True), decisions=8)


def test_check_predator_catches_a_transition_that_disagrees_with_the_kernels(paper):
    m = paper.predator
    fast_params = m.params.copy()
    fast_params[0] = 2.0  # the kernels take two sub-steps a turn; the transition still describes speed 0.4

    def stale(reach):
        class Stale:
            def __init__(self, w, capture):
                self.reach, self.t = reach, m.transition(m, w, capture)

            def turn(self, belief, prey):
                return self.t.turn(belief, prey)

        return dataclasses.replace(paper, predator=dataclasses.replace(m, params=fast_params, transition=lambda model, w, capture: Stale(w, capture)))

    with pytest.raises(ContractError, match="more than transition.reach"):
        check_predator(stale(reach=1))
    with pytest.raises(ContractError, match="total variation|probability 0"):
        check_predator(stale(reach=2), pairs=12)
    check_predator(paper, pairs=2)  # the honest model passes


def test_check_filter_catches_mass_where_the_prey_sees(paper):
    everywhere = FixedBelief(paper, paper.world.free_cells)
    with pytest.raises(ContractError, match="cells the prey sees|predator is seen"):
        check_filter(paper, everywhere)


def test_scripted_beliefs_follow_their_script(paper):
    cells = [int(c) for c in paper.world.free_cells[:3]]
    belief = ScriptedBelief(paper, [[cells[0]], [cells[1]], [cells[2]]])
    rng = np.random.default_rng(0)
    obs = Observation(step=0, prey=int(paper.world.start))
    seen = []
    belief.reset(obs, rng)
    for _ in range(4):
        seen.append(int(belief.sample(1, rng)[0, 0]))
        belief.update(obs, rng)
    assert seen == [cells[0], cells[1], cells[2], cells[2]]
    assert belief.probabilities()[cells[2]] == 1.0


class Sleeper:
    """A planner that takes a fixed time whatever its budget."""

    def __init__(self, problem, ms):
        self.problem, self.ms = problem, ms

    def reset(self, rng):
        pass

    def decide(self, observation, belief, budget, rng):
        time.sleep(self.ms / 1000)
        return Decision(cell=int(observation.prey))


def test_check_planner_catches_50_ms_on_a_1_ms_budget_by_default(paper):
    # the slack was once an undocumented 100 ms, which let this planner pass
    with pytest.raises(ContractError, match="median decision took"):
        check_planner(paper, Sleeper(paper, 50), budgets=[Budget(ms=1.0)], decisions=5)
    check_planner(paper, Sleeper(paper, 0), budgets=[Budget(ms=1.0)], decisions=5)
