"""The ``reactive`` predator: the paper's Algorithm 1, with the lab's 2022 variants as parameters.

If it sees the prey it heads to the last cell where it saw it; otherwise to a random destination,
drawn from the destination candidates that it cannot see (``destinations: hidden``, the paper) or that
it can see (``visible``, the lab's 2022 simulator), and a new one each time it arrives. ``speed`` is in
cells per prey step, its fractional part the probability of one more cell. All rules come from the
arena's ``predator:`` section (see :class:`hexplan.arena.model.PredatorRule`).

Two forms of turn. With ``randomness_per: step``, ``targeting: step`` and one speed (the sub-step
form), ``moves`` draws the number of sub-steps and each ``step`` re-targets, then moves at random with
probability ``randomness`` or one hop. Otherwise (the turn form, which the lab's 2022 simulator needs)
the turn's decisions are taken at its first sub-step and kept in the state: ``moves`` returns the most
sub-steps a turn can take (``REACH``), and the first ``step`` of a turn draws a random turn (one random
move, ``randomness_per: turn``) or the turn's behaviour, destination (``targeting: turn``) and number of
hops at the speed of that behaviour; the later sub-steps carry them out and the last one ends the turn.
With ``capture.checked: turn`` (``WHOLE_TURN``) ``moves`` returns 1 and that one sub-step plays all of
them, so that the engine, which checks capture after each sub-step, checks only where the turn ends.

The numba kernels are in :mod:`hexplan_plugins.predators._reactive_kernels`, imported when a model is
built (or a kernel is asked of this module: ``reactive.step``), so that loading the plugin, which every
command does, does not import numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexplan import PredatorModel, hookimpl

HIDDEN, VISIBLE = 0, 1
EXPLORING, PURSUING = 0, 1
# params layout: SPEED is the exploration speed (the only one in the sub-step form)
(SPEED, RANDOMNESS, DESTINATIONS, TRIES, PURSUIT_SPEED, RANDOM_TURN, TARGET_TURN, OWN_CELL, REACH, TURN_FORM,
 WHOLE_TURN, PURSUE_AFTER_RANDOM) = range(12)
# state layout: cell, destination, and in the turn form: behaviour, sub-step of the turn, hops planned
# for this turn (RANDOM_MOVE: the turn is one random move)
CELL, DESTINATION, BEHAVIOUR, SUBSTEP, PLANNED = range(5)
RANDOM_MOVE = -1


@dataclass(frozen=True)
class ReactiveParams:
    """``tries``: rejection-sampling attempts for a destination before any candidate is accepted."""

    tries: int = 64


def transition(model: PredatorModel, w, capture):
    """The exact one-turn distribution over cells (:mod:`._reactive_transition`) for ``model`` on world
    ``w``, or None when ``model`` does not run this plugin's kernels (one that wraps or replaces any)."""
    if not runs_own_kernels(model):
        return None
    from hexplan_plugins.predators._reactive_transition import ReactiveTransition

    return ReactiveTransition(w, model.params, capture)


def table(model: PredatorModel, w) -> np.ndarray | None:
    """The table ``table_turns`` reads for world ``w`` (:mod:`._reactive_table`), or None when ``model``
    does not run this plugin's kernels or its form or the world's size has no table."""
    if not runs_own_kernels(model):
        return None
    from hexplan_plugins.predators._reactive_table import build_table

    return build_table(w, model.params)


def form_kernels(params: np.ndarray):
    """``(step, moves)`` for the form ``params`` describe: each form's own kernels, so that a planner's
    search or a filter's loop compiles only the form it plays (``step`` and ``moves`` of the module take
    either form, for callers that pass parameters of both)."""
    from hexplan_plugins.predators import _reactive_kernels as k

    if params[TURN_FORM] > 0.0:
        return k.turn_step, k.turn_moves
    return k.substep_step, k.substep_moves


def runs_own_kernels(model: PredatorModel) -> bool:
    """Whether ``model`` runs this plugin's kernels for its parameters' form (not kernels that wrap or
    replace any), so that its exact transition and its table follow the same rules."""
    from hexplan_plugins.predators import _reactive_kernels as k

    step, moves = form_kernels(model.params)
    return (model.step in (step, k.step)) and (model.moves in (moves, k.moves)) and model.place is k.place
def batch_place(model: PredatorModel):
    """The kernel that places a batch of states with ``place``'s draws (``_reactive_kernels.place_many``),
    or None when ``model.place`` is not this plugin's ``place``."""
    from hexplan_plugins.predators import _reactive_kernels as k

    return k.place_many if model.place is k.place else None


def parameters(rule, tries: int, whole_turn: bool = False) -> tuple[np.ndarray, int]:
    """The kernels' parameter array for an arena's ``predator:`` rule, and the state size it needs;
    ``whole_turn``: the turn is one sub-step (``capture.checked: turn``)."""
    exploration, pursuit = rule.speeds()
    random_turn = rule.randomness_per == "turn"
    target_turn = rule.targeting == "turn"
    turn_form = random_turn or target_turn or exploration != pursuit or whole_turn
    reach = max(math.ceil(exploration), math.ceil(pursuit), 1 if random_turn and rule.randomness > 0 else 0)
    p = np.array([exploration, rule.randomness, VISIBLE if rule.destinations == "visible" else HIDDEN, tries,
                  pursuit, random_turn, target_turn, rule.own_cell == "included", reach, turn_form, whole_turn,
                  rule.pursue_after_random_turn],
                 dtype=np.float64)
    return p, (5 if turn_form else 2)


def build(arena, params: ReactiveParams) -> PredatorModel:
    """The reactive predator for ``arena``'s ``predator:`` rules."""
    from hexplan_plugins.predators._reactive_kernels import place, spawn
    from hexplan_plugins.predators._reactive_table import table_turns

    p, size = parameters(arena.predator, params.tries, arena.capture.checked == "turn")
    step, moves = form_kernels(p)
    return PredatorModel(name="reactive", params=p, state_size=size, spawn=spawn, step=step, moves=moves, place=place,
                         transition=transition, table=table, table_turns=table_turns,
                         batch_place=batch_place)


@hookimpl
def register_predators(register):
    register("reactive", build, params=ReactiveParams,
             rules=("destinations", "speed", "randomness", "randomness_per", "targeting", "own_cell", "exploration_speed",
                    "pursuit_speed", "pursue_after_random_turn"),
             help="The paper's robot: pursue when seen, else wander to random (hidden or visible) cells.")


#: The kernels, by name, for callers that take them from this module (tests, numba code).
KERNELS = ("spawn", "moves", "step", "place", "place_many", "pick_destination", "hops", "retarget", "turn_step",
           "substep_step", "substep_moves", "turn_moves")


def __getattr__(name: str):
    if name in KERNELS:
        from hexplan_plugins.predators import _reactive_kernels

        return getattr(_reactive_kernels, name)
    raise AttributeError(f"module 'hexplan_plugins.predators.reactive' has no attribute {name!r}")
