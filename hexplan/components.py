"""The interfaces between the core and its plugins: plain data and a handful of methods each.

Components never talk to one another directly. A planner sees the world through a :class:`Problem`
(the precomputed world, the predator's generative model and the rules) and the belief through the
:class:`BeliefFilter` protocol; a transport turns decisions into observations. Cells are int ids.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, NamedTuple, Protocol, runtime_checkable

import numpy as np

from hexplan.arena.model import Arena, CaptureRule, Rewards
from hexplan.world.model import World

NO_CELL = -1  # the predator is not seen / no cell

OUTCOMES = ("goal", "capture", "timeout", "interrupted")

#: The largest budget a command line or sweep may ask for (docs/cli.md, "Input limits"): beyond
#: them a planner's preallocated tree (one node per branch) or a wait would outgrow any machine.
MAX_BUDGET_BRANCHES = 10_000_000
MAX_BUDGET_MS = 3_600_000.0


def budget_problems(branches: Any, ms: Any) -> list[str]:
    """Why ``branches``/``ms`` (either may be ``None``) cannot make a user's budget; empty when they can."""
    import math

    problems = []
    if branches is not None and not (isinstance(branches, int) and 1 <= branches <= MAX_BUDGET_BRANCHES):
        problems.append(f"branches must be at least 1 and at most {MAX_BUDGET_BRANCHES:,}, got {branches}")
    if ms is not None and not (isinstance(ms, (int, float)) and math.isfinite(ms) and 0 < ms <= MAX_BUDGET_MS):
        problems.append(f"milliseconds must be positive and at most {MAX_BUDGET_MS:,.0f}, got {ms}")
    return problems


@dataclass(frozen=True)
class Budget:
    """How much a planner may think: ``branches`` sampled and/or ``ms`` milliseconds, whichever ends first."""

    branches: int | None = None
    ms: float | None = None

    def __post_init__(self) -> None:
        if self.branches is None and self.ms is None:
            raise ValueError("a budget needs branches or ms")


@dataclass(frozen=True)
class Observation:
    """What the prey knows at one step.

    ``prey``: its own cell (always known). ``predator``: the predator's cell when the prey sees it, else
    :data:`NO_CELL`. ``done``/``outcome``: the episode ended (``goal``, ``capture``, ``timeout`` or
    ``interrupted``). ``stale``: the tracking behind this observation is missing or old (real-time
    transports). ``time``: seconds since the episode started. ``truth``: the true predator cell, only
    for logs (-1 when the transport does not know it): the agent sets it to -1 in what it hands to
    planners and filters (:func:`hexplan.agent.without_truth`). ``meta``: the
    transport's own facts about this step, copied into the episode log as they are (e.g. a tracker's
    frame number, time stamp and heading); planners do not read it.
    """

    step: int
    prey: int
    predator: int = NO_CELL
    done: bool = False
    outcome: str | None = None
    stale: bool = False
    time: float = 0.0
    truth: int = NO_CELL
    meta: dict[str, Any] | None = field(default=None, compare=False)


class OptionValue(NamedTuple):
    """One action a planner weighed at the root of its search, as the search left it (:attr:`Decision.options`).

    ``target``: the cell the option heads for (TLPPO: an LPPO, or the goal for the shortest path's arm;
    a per-move planner such as POMCP: the move's own cell). ``cell``: the prey's next cell if the option
    is taken. ``visits``: the branches that went through it (virtual ones such as TLPPO's ``prior``
    left out). ``value``: its mean return in reward units, as the planner's choice compares it.
    A named tuple (made in microseconds: a planner makes eight per logged decision).
    """

    target: int
    cell: int
    visits: int
    value: float


@dataclass(frozen=True)
class Decision:
    """A planner's answer: the next ``cell`` (a free neighbour of the prey or its own cell).

    ``options`` (optional): the root's options as the planner valued them, most visited first, so that
    a log or a viewer can show *why* it chose ``cell``. A planner fills it only after the agent asked
    with ``report_options(k)`` (see :class:`Planner`), because a log is being written; otherwise it
    stays empty and costs nothing. Any planner may fill it; none has to.
    """

    cell: int
    branches: int = 0
    elapsed_ms: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    options: tuple[OptionValue, ...] = ()


@dataclass(frozen=True)
class PredatorModel:
    """A predator's generative model: parameters as a float64 array and numba kernels over them.

    A state is an ``int32[state_size]`` array whose element 0 is the predator's cell; the rest is the
    predator's own (for ``reactive``: its destination). Kernels, all ``numba.njit``:

    - ``spawn(w, params, prey, rng, state)``: write a spawn state into ``state``;
    - ``step(w, params, state, prey, rng) -> int``: advance one *sub-step* in place (one cell at most)
      towards its goal given the prey's cell; returns the number of cells moved (0 or 1);
    - ``moves(params, rng) -> int``: how many sub-steps the predator takes in this prey step (speed); a
      clocked world spreads them over the prey's step period (:mod:`hexplan.clock`);
    - ``place(w, params, cell, prey, rng, state)`` (optional): write a plausible state with the predator
      at ``cell`` while the prey is at ``prey`` (belief filters refill and sample with it; when absent,
      every element of the state is set to ``cell``).

    ``w`` is :class:`hexplan.world.WorldArrays`, ``rng`` a :mod:`hexplan.rng` stream. Planners, filters and
    the simulator all use these same kernels, so they agree on what the predator does.

    ``transition(model, w, capture) -> Transition | None`` (optional, plain Python): the exact one-turn
    distribution of the predator's cell for world ``w`` (``capture``: the capture rule as kernel
    arguments, see :func:`hexplan.rules.capture_args`), for filters over cells; see :class:`Transition`.
    It returns None when ``model``'s kernels are not the ones it describes (a model built with
    :func:`dataclasses.replace` of ``step``, ``moves`` or ``place``), and filters then sample the kernels.

    ``table(model, w) -> int32 array | None`` (optional, plain Python) with ``table_turns(table, params,
    states, prey, rng, stop, alive)`` (optional kernel): one turn (``moves`` sub-steps of ``step``) of
    every row of ``states`` whose ``alive`` is set, reading the world only through ``table``, a 1-D int32
    array that ``table`` builds once per world in a layout of the model's own (for ``reactive``: next
    hops, sight and each cell's destination candidates listed, where ``step`` draws them by rejection
    sampling); a state that reaches a cell flagged in ``stop`` (bool per cell) after a sub-step ends its
    turn there with ``alive`` cleared. The turns must follow exactly the distribution of ``moves`` and
    ``step``; the random stream may differ. Loops over many states (the particle filter) call it once
    per batch instead of ``step`` per state: a kernel call pays reference-count calls for each array it
    receives (``w`` holds eleven), which costs more than a sub-step. ``table`` returns None when it
    cannot serve (the model's form, a world too large for a table, kernels replaced as for
    ``transition``), and ``step`` is used.

    ``batch_place(model) -> kernel | None`` (optional, plain Python): a kernel ``(w, params, cells, prey,
    rng, states)`` that does ``place`` for every row ``i`` of ``states`` at ``cells[i]`` with exactly
    ``place``'s draws, in the same order (the same states and stream as a loop of ``place``, in one
    call: filters place a thousand states to sample a belief over cells); None when ``model.place`` is
    not the kernel it batches, and the filters loop over ``place``.
    """

    name: str
    params: np.ndarray
    state_size: int
    spawn: Callable[..., None]
    step: Callable[..., int]
    moves: Callable[..., int]
    place: Callable[..., None] | None = None
    transition: Callable[..., "Transition | None"] | None = None
    table: Callable[..., np.ndarray | None] | None = None
    table_turns: Callable[..., None] | None = None
    batch_place: Callable[..., Callable[..., None] | None] | None = None


@runtime_checkable
class Transition(Protocol):
    """A predator's exact one-turn move distribution over cells, for one world (:attr:`PredatorModel.transition`).

    ``reach``: the most sub-steps (so cells) one turn can take.
    """

    reach: int

    def turn(self, belief: np.ndarray, prey: int) -> np.ndarray:
        """``(N,)`` float64: where the mass of ``belief`` (per cell) is after one predator turn.

        The prey has just moved to ``prey``. Each cell's mass moves by the distribution of where a state
        placed at that cell (``place``) ends after its ``moves()`` sub-steps of ``step``, exactly as the
        kernels would draw it; mass that a capture ends (at the prey's move or any sub-step) is dropped,
        so the result sums to at most ``belief``'s total. A new array each call.
        """


@dataclass(frozen=True)
class Problem:
    """Everything a planner or filter may know: the world, the predator model and the rules.

    Kernels take the capture rule as arguments: ``hexplan.rules.capture_args(problem.capture)``
    (see :func:`hexplan.rules.captured`). ``budget``: the run's planning budget when the problem was
    built for a run (:class:`hexplan.agent.Session`), else None; for components whose own size follows
    the planner's budget, as the lab's particle counts did (``plugins.particle.count: lab-2022``).
    """

    arena: Arena
    world: World
    predator: PredatorModel
    budget: Budget | None = None

    @property
    def capture(self) -> CaptureRule:
        return self.arena.capture

    @property
    def rewards(self) -> Rewards:
        return self.arena.rewards

    @property
    def max_steps(self) -> int:
        return self.arena.episode.max_steps


@runtime_checkable
class BeliefFilter(Protocol):
    """A belief over the hidden predator state, updated from what the prey sees.

    Two optional methods, for a belief that also learns the predator's parameters (``adaptive``):

    - ``sample_with_params(n, rng) -> (states, params)``: ``n`` states as :meth:`sample` gives them and
      ``(n, len(problem.predator.params))`` float64, the parameter array each state plays (same layout
      as :attr:`PredatorModel.params`, same kernels). A planner that simulates asks for it when present
      and plays each state with its own row; one that does not (or a belief without it) plays
      ``problem.predator.params`` for every state.
    - ``end_episode(observation) -> dict``: the episode ended at ``observation`` (``done``); the agent
      calls it once per finished episode (never in its warm-up) and keeps the dict in the episode's
      result as ``belief`` (the log's ``end`` record, ``hexplan run --json``). What a belief keeps for
      the next episode it keeps here, so that a run is reproducible from its seed and the order of its
      episodes.
    """

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        """Start an episode from its first observation (the predator spawned by the spawn rule)."""

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        """Condition on a new observation: the prey moved to ``observation.prey``, then the predator moved."""

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` predator states ``(n, state_size)`` int32 drawn from the belief."""

    def probabilities(self) -> np.ndarray:
        """``(N,)`` float64 marginal probability of the predator's cell."""

    def summary(self) -> dict[str, Any]:
        """A small JSON-able summary for episode logs (e.g. particle count, entropy, MAP cell)."""


@runtime_checkable
class Planner(Protocol):
    """Chooses the prey's next cell. Must answer with its best action so far when the budget ends.

    Optionally, ``setup() -> dict`` says what the planner made of the problem when it was built (e.g.
    options it added); a run's log header and ``hexplan run`` report it.

    Optionally, ``report_options(k: int) -> None``: from now on fill :attr:`Decision.options` with up
    to ``k`` of the root's options (0: stop). The agent asks for it when it writes a log or a live
    view (:data:`hexplan.agent.LOG_OPTIONS`) and switches it off otherwise, so that reporting never
    slows a run that does not record it.
    """

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode."""

    def decide(self, observation: Observation, belief: BeliefFilter, budget: Budget, rng: np.random.Generator) -> Decision:
        """The next cell for the prey at ``observation``."""


@runtime_checkable
class Transport(Protocol):
    """The world the agent acts in: a simulator, a real-time simulator or a rig over Zenoh."""

    def start_episode(self, index: int, seed: int) -> Observation:
        """Begin episode ``index`` (seeded by ``seed`` where the transport simulates) and observe."""

    def act(self, decision: Decision) -> Observation:
        """Send a decision; return the observation at which the next decision is due."""

    def deadline_ms(self) -> float | None:
        """Milliseconds the agent has for its next decision (None: the world waits, lockstep)."""

    def faults(self) -> dict[str, int]:
        """Counters of the faults of the current episode (lost/malformed messages, deadline misses,
        reconnects...); the agent records them with each episode's result, and runs add them up."""

    def close(self) -> None:
        """Release sockets, threads and processes."""

    # Optional, for transports in real time (the agent loop calls them when present):
    #   send(decision) -> None: put the decision on the wire at once; the next act(decision) with the same
    #       decision then only waits for the observation. The agent logs between the two, so that nothing
    #       but the decision stands between a frame and its command.
    #   health() -> dict: the episode's health record (frames, gaps, commands acknowledged...), kept
    #       with the episode's result.


@dataclass(frozen=True)
class EpisodeTask:
    """One unit of sweep work: an arena (with ``overrides``), a planner and budget, and a seed.

    ``seed`` is the run seed of the task's point and ``index`` its episode (the episode's own seed
    derives from both); ``filter`` and ``transport`` name the belief filter and transport plugins
    ("" for the runner's defaults).
    """

    arena_path: str
    planner: str
    budget: Budget
    seed: int
    index: int
    overrides: tuple[tuple[str, str], ...] = ()
    variant: str = ""
    filter: str = ""
    transport: str = ""


@runtime_checkable
class Executor(Protocol):
    """Runs episode tasks, possibly elsewhere; yields results as they finish (in any order)."""

    def map(self, fn: Callable[[list[EpisodeTask]], list[dict[str, Any]]], chunks: list[list[EpisodeTask]]) -> Iterator[list[dict[str, Any]]]:
        """Apply ``fn`` to every chunk; yield each chunk's results as soon as it is done."""

    def close(self) -> None:
        """Shut workers down."""
