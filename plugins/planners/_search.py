"""Machinery shared by the sampling planners: simulated turns, budgets and anytime search loops.

The simulated turn (:mod:`hexplan_plugins.planners._turn`: the episode engine's turn order inside a
planner's imagination) calls the predator's own :class:`PredatorModel` kernels and
:func:`hexplan.rules.captured`, never the simulator, so the planners and the engine agree on the game
by construction. Those kernels reach the turn through :func:`hexplan.kernels.bind` (:func:`turn_kernels`),
and each planner's search reaches the bound turn the same way, so that every search loop is compiled
once and cached on disk rather than compiled in every process.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Callable

import numba
import numpy as np

from hexplan import Budget, Observation, Problem, Waiting
from hexplan.kernels import bind, slots
from hexplan.views import borrowed, borrowed_world  # noqa: F401  (the planners' kernels import them from here)
from hexplan.world.routes import path_distance

STAY = 6  # action index of "stay" after the 6 neighbour directions
ONGOING, GOAL, CAPTURE = 0, 1, 2


@dataclass(frozen=True)
class Game:
    """A problem's rules as kernel arguments: world arrays, predator parameters, capture rule, rewards,
    and ``turn``, the simulated turn bound to the predator's kernels (:func:`turn_kernels`)."""

    w: object
    pparams: np.ndarray
    capture: tuple[int, float, bool]
    rewards: np.ndarray  # step, discount, capture, goal, end, cut (see :func:`decision_rewards`)
    timeout: float  # the value of reaching the episode's end (the arena's ``rewards.timeout``)
    state_size: int
    turn: ModuleType


def sample_states(belief, n: int, rng: np.random.Generator, fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``n`` predator states from ``belief`` and the parameters each one plays, as the searches take them.

    A belief that learns the predator's parameters hands each state its own row of them
    (:meth:`hexplan.BeliefFilter.sample_with_params`); any other gives states alone, and ``fixed`` (the
    empty ``(0, len(params))`` array the searches read as "the model's own parameters") is returned.
    """
    draw = getattr(belief, "sample_with_params", None)
    if draw is None:
        return np.ascontiguousarray(belief.sample(n, rng), dtype=np.int32), fixed
    states, rows = draw(n, rng)
    states = np.ascontiguousarray(states, dtype=np.int32)
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if rows.shape != (states.shape[0], fixed.shape[1]):
        raise ValueError(f"the belief's sample_with_params gave parameter rows of shape {rows.shape} for {states.shape[0]} "
                         f"states of a predator with {fixed.shape[1]} parameters")
    return states, rows


def turn_kernels(predator) -> ModuleType:
    """:mod:`hexplan_plugins.planners._turn` bound to ``predator``'s ``step`` and ``moves`` kernels.

    Its ``play_step`` and ``goal_rollout`` are what a planner's search template binds in turn.
    """
    from hexplan_plugins.planners import _turn

    return bind(_turn, predator_step=predator.step, predator_moves=predator.moves)


def search_kernels(template: ModuleType, game: Game) -> ModuleType:
    """A planner's search template bound to ``game``'s turn: the slots it declares among ``play_step``
    and ``goal_rollout`` (the turn's) and ``predator_step`` and ``predator_moves`` (the predator's, for a
    loop that plays the turn itself)."""
    offered = {"play_step": game.turn.play_step, "goal_rollout": game.turn.goal_rollout,
               "predator_step": game.turn.predator_step, "predator_moves": game.turn.predator_moves}
    return bind(template, **{name: offered[name] for name in slots(template) if name in offered})


def make_game(problem: Problem, step: float | None = None, discount: float | None = None,
              capture: float | None = None, goal: float | None = None, timeout: float | None = None) -> Game:
    """The kernel arguments of ``problem``; any reward given here replaces the arena's."""
    from hexplan.rules import capture_args

    r = problem.rewards
    rewards = np.array([
        r.step if step is None else step,
        r.discount if discount is None else discount,
        r.capture if capture is None else capture,
        r.goal if goal is None else goal,
        0.0, 0.0,
    ], dtype=np.float64)
    pm = problem.predator
    return Game(problem.world.arrays(), np.ascontiguousarray(pm.params, dtype=np.float64),
                capture_args(problem.capture), rewards, float(r.timeout if timeout is None else timeout),
                int(pm.state_size), turn_kernels(pm))


def decision_rewards(game: Game, observation: Observation, horizon: int, max_steps: int, horizon_value: str = "zero") -> np.ndarray:
    """The rewards of one decision's search: ``game.rewards`` with what a simulation gets when it reaches
    the horizon with neither goal nor capture (:func:`end_value`).

    When that horizon is the episode's end, ``[4]`` is the timeout reward (a timeout is a failure).
    When it cuts the episode short, ``horizon_value`` says what lies beyond: ``"zero"`` (nothing, Silver
    and Veness's rule), ``"free-run"`` (``[5] = 1``: the return of walking on to the goal with no
    predator, so that a search whose horizon is shorter than the way to the goal still tells moves
    towards it from moves away) or ``"timeout"`` (the timeout reward wherever the horizon falls: the
    lab's 2022 "incompleteness" reward).
    """
    return rewards_for(game, observation.step + horizon >= max_steps, horizon_value)


def rewards_for(game: Game, at_end: bool, horizon_value: str) -> np.ndarray:
    """:func:`decision_rewards` of a horizon that reaches the episode's end (``at_end``) or cuts it short.

    There are only these two per game and rule: a planner may make both once and hand the kernels,
    which only read them, the one a decision needs.
    """
    rewards = game.rewards.copy()
    if at_end or horizon_value == "timeout":
        rewards[4] = game.timeout
    elif horizon_value == "free-run":
        rewards[5] = 1.0
    return rewards


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def free_run(w, cell, rewards):
    """The discounted return of walking from ``cell`` to the goal with no predator (0 if unreachable)."""
    return walk_to_goal(path_distance(w, cell, w.goal), rewards)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def walk_to_goal(d, rewards):
    """The discounted return of walking ``d`` steps to the goal with no predator (0 if ``d < 0``)."""
    if d < 0:
        return 0.0
    return walk(d, rewards) + rewards[1] ** max(d - 1, 0) * rewards[3]


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def walk(steps, rewards):
    """The discounted step costs of ``steps`` steps."""
    step, gamma = rewards[0], rewards[1]
    return step * steps if gamma == 1.0 else step * (1.0 - gamma ** steps) / (1.0 - gamma)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def end_value(w, cell, rewards):
    """What a simulation that reaches the horizon at ``cell`` gets (see :func:`decision_rewards`)."""
    if rewards[5] != 0.0:
        return free_run(w, cell, rewards)
    return rewards[4]


def forced_move(world, observation: Observation, max_steps: int, waiting: Waiting, patience: int,
                deadline: bool = True) -> tuple[int, str] | None:
    """The shortest path's next cell, and why, when the search must not choose; else ``None``.

    ``"deadline"`` (unless ``deadline`` is False, as in the lab's 2022 planners): no other move can
    reach the goal in time (:func:`deadline_move`). ``"patience"``:
    the prey has waited ``patience`` steps with no predator in view and no progress (``waiting`` counts
    them; 0 turns this off): one step of progress, after which the search chooses again.
    """
    run = waiting.see(observation)
    cell = deadline_move(world, observation, max_steps) if deadline else None
    if cell is not None:
        return cell, "deadline"
    if patience > 0 and run >= patience and int(observation.prey) != world.goal:
        return fallback_move(world, int(observation.prey)), "patience"
    return None


def deadline_move(world, observation: Observation, max_steps: int) -> int | None:
    """The first step of the shortest path to the goal when the goal is about to fall out of reach, else ``None``.

    A move changes the distance to the goal by at most one while the steps left fall by one, so with
    ``d`` hops to go and ``L`` steps left, any move keeps the goal reachable while ``d <= L - 2``. From
    ``d >= L - 1`` on, only the shortest path is sure to (a step away would need ``d + 2`` steps): it
    is then taken whatever the belief, since every timeout is a failure.
    """
    prey = int(observation.prey)
    left = max_steps - int(observation.step)
    to_goal = int(world.distance[prey, world.goal])
    if prey == world.goal or to_goal < 0 or to_goal < left - 1:
        return None
    return fallback_move(world, prey)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def step_reward(outcome, discount_so_far, rewards):
    """The discounted reward of one step that ended in ``outcome``."""
    r = rewards[0]
    if outcome == GOAL:
        r += rewards[3]
    elif outcome == CAPTURE:
        r += rewards[2]
    return discount_so_far * r


def valid_moves(world, cell: int) -> list[int]:
    """The cells the prey may go to from ``cell``: free neighbours, then ``cell`` itself (stay)."""
    return [int(c) for c in world.neighbours[cell] if c >= 0] + [int(cell)]


def fallback_move(world, cell: int) -> int:
    """The first step of the shortest path to the goal (the answer before any branch is sampled)."""
    nxt = int(world.next_hop[cell, world.goal])
    return nxt if nxt >= 0 else int(cell)


def check_positive(value: float, name: str, strict: bool = True) -> None:
    """A ``ValueError`` naming ``name`` unless ``value`` is finite and > 0 (>= 0 if not ``strict``).

    Raised from a parameter dataclass's ``__post_init__``, it becomes a located ``ConfigError`` issue
    when the parameters come from an arena file (see :func:`hexplan.arena.params.build_params`).
    """
    if not (value > 0 if strict else value >= 0) or not math.isfinite(value):
        raise ValueError(f"{name} must be {'> 0' if strict else '>= 0'}, got {value!r}")


def check_patience(value: int) -> None:
    if not isinstance(value, int) or value < 0:
        raise ValueError(f"patience must be a whole number of steps >= 0 (0: off), got {value!r}")


def check_choice(value: str, name: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def check_discount(value: float | None) -> None:
    if value is not None and not 0.0 < value <= 1.0:
        raise ValueError(f"discount must be in (0, 1], got {value!r}")


def horizon_for(observation: Observation, horizon: int, max_steps: int) -> int:
    """Steps the search may look ahead: the planner's horizon, capped by the steps left in the episode."""
    left = max_steps - observation.step
    return max(1, min(horizon, left))


def run_anytime(search: Callable[[int], int], budget: Budget, first_chunk: int = 1, max_chunk: int = 1024,
                clock: Callable[[], float] = time.perf_counter) -> tuple[int, float]:
    """Call ``search(n)`` (which runs up to ``n`` branches and returns how many it ran) until the budget ends.

    Under a millisecond budget the clock is read between calls: the first call runs ``first_chunk``
    branches, then each aims at a quarter of the time left at the rate measured so far, so the budget
    is overshot by little; under a branch budget alone calls run ``max_chunk`` branches. At least one
    branch is always run. Returns ``(branches, elapsed_ms)``.
    """
    start = clock()
    if budget.ms is None and 0 < budget.branches <= max_chunk:  # the one call the loop below would make
        done = search(int(budget.branches))
        return done, (clock() - start) * 1000.0
    limit = budget.branches if budget.branches is not None else np.iinfo(np.int64).max
    deadline = start + budget.ms / 1000.0 if budget.ms is not None else math.inf
    done = 0
    chunk = min(first_chunk, limit) if budget.ms is not None else min(max_chunk, limit)
    per_branch = 0.0
    while done < limit:
        n = int(max(1, min(chunk, limit - done)))
        t0 = clock()
        ran = search(n)
        t1 = clock()
        done += ran
        if ran < n or t1 >= deadline:  # out of time, or the search has nothing left to do (tree full)
            break
        if budget.ms is not None:
            sample = (t1 - t0) / max(ran, 1)
            per_branch = sample if per_branch == 0.0 else 0.5 * (per_branch + sample)
            chunk = int(min(max_chunk, max(1, 0.25 * (deadline - t1) / max(per_branch, 1e-9))))
    return done, (clock() - start) * 1000.0
