"""The plugin author's kit: problems from arenas, fixed and scripted beliefs, contract checks and replay.

Everything here is plain Python over the public API, usable from any test framework (nothing imports
pytest). A contract check plays the component against the lockstep world and raises
:class:`ContractError` (an ``AssertionError``) naming the first broken rule; it returns a dict of what it
checked, so a test can also assert on coverage. The built-in plugins' tests call the same checks
(tests/test_contracts.py)::

    from hexplan.testing import check_planner, make_problem

    def test_my_planner_keeps_the_contract():
        problem = make_problem({"name": "t", "layout": {"radius": 5}, "obstacles": [12, 13]})
        check_planner(problem, MyPlanner(problem, MyParams()))

See docs/plugins.md for the contracts themselves.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from hexplan.arena.model import Arena
from hexplan.components import NO_CELL, OUTCOMES, BeliefFilter, Budget, Decision, Observation, Planner, Problem, Transport

__all__ = [
    "ContractError", "FixedBelief", "ScriptedBelief", "check_filter", "check_planner", "check_predator",
    "check_transport", "legal_moves", "make", "make_problem", "replay",
]


class ContractError(AssertionError):
    """A component broke its contract (docs/plugins.md); the message says which rule, where."""


def _require(ok: Any, message: str) -> None:
    if not ok:
        raise ContractError(message)


# -- problems and components ---------------------------------------------------------------------------

def make_problem(arena: Arena | str | Path | dict[str, Any], overrides: Iterable[tuple[str, Any]] = ()) -> Problem:
    """The :class:`Problem` of ``arena``: an :class:`Arena`, an arena file, or the file's content as a dict.

    ``overrides`` are ``(key.path, value)`` pairs, as ``--set key.path=value`` gives them. The predator
    is the arena's ``predator.plugin`` (``reactive`` unless the arena says otherwise), from the registry.
    """
    from hexplan.arena import load_arena
    from hexplan.assemble import make_problem as assemble

    if isinstance(arena, Arena):
        return assemble(arena)
    if isinstance(arena, dict):
        import yaml

        with tempfile.TemporaryDirectory(prefix="hexplan-testing-") as folder:
            path = Path(folder) / f"{arena.get('name', 'arena')}.yaml"
            path.write_text(yaml.safe_dump(arena, sort_keys=False), encoding="utf-8")
            return assemble(load_arena(path, list(overrides)))
    return assemble(load_arena(arena, list(overrides)))


def make(kind: str, name: str, problem: Problem, options: dict[str, Any] | None = None) -> Any:
    """Component ``name`` of ``kind`` (``planner``, ``filter``, ``transport``) for ``problem``, built by the
    registry with its parameters from the arena's ``plugins.<name>`` section, as ``hexplan run`` builds it."""
    from hexplan.assemble import make_component

    if kind == "transport":
        return make_component(kind, name, problem.arena, problem, dict(options or {}))
    return make_component(kind, name, problem.arena, problem)


def legal_moves(problem: Problem, cell: int) -> np.ndarray:
    """The cells the prey may move to from ``cell``: itself and its free neighbours."""
    nb = problem.world.neighbours[int(cell)]
    return np.concatenate(([int(cell)], nb[nb >= 0])).astype(np.int32)


# -- beliefs ---------------------------------------------------------------------------------------------

class FixedBelief:
    """A belief that never changes: predator ``states`` (rows ``int32[state_size]``, or cells).

    ``sample`` draws rows uniformly (with the Generator given); ``probabilities`` is their cell
    histogram. Cells alone are widened to states as the simulator's ``place`` would (every element set
    to the cell when the model has no ``place``). For planner tests that want a known belief.
    """

    def __init__(self, problem: Problem, states: Sequence[int] | np.ndarray, seed: int = 0):
        self.problem = problem
        self.states = _as_states(problem, states, int(problem.world.start), seed)
        self._p = np.bincount(self.states[:, 0], minlength=problem.world.size).astype(np.float64)
        self._p /= self._p.sum()

    @classmethod
    def from_spawn(cls, problem: Problem, n: int = 256, seed: int = 0) -> "FixedBelief":
        """``n`` states drawn by the predator's ``spawn`` kernel: the belief at an episode's start."""
        from hexplan.rng import stream

        m, w = problem.predator, problem.world.arrays()
        s = stream(np.random.default_rng(seed))
        states = np.zeros((n, m.state_size), dtype=np.int32)
        for row in states:
            m.spawn(w, m.params, int(problem.world.start), s, row)
        return cls(problem, states)

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        pass

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        pass

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.states[rng.integers(0, len(self.states), size=int(n))].copy()

    def probabilities(self) -> np.ndarray:
        return self._p.copy()

    def summary(self) -> dict[str, Any]:
        return {"kind": "fixed", "states": int(len(self.states))}


class ScriptedBelief(FixedBelief):
    """A belief that follows a script: ``script[k]`` (states or cells) after the ``k``-th reset or update.

    Past the end of the script the last entry stays. For tests that need the belief to say something
    particular at a particular step (a predator appearing next to the prey, say).
    """

    def __init__(self, problem: Problem, script: Sequence[Sequence[int] | np.ndarray], seed: int = 0):
        if not script:
            raise ValueError("a script needs at least one belief")
        self.script = [_as_states(problem, entry, int(problem.world.start), seed + k) for k, entry in enumerate(script)]
        self.position = -1
        super().__init__(problem, self.script[0])

    def _advance(self) -> None:
        self.position = min(self.position + 1, len(self.script) - 1)
        self.states = self.script[self.position]
        self._p = np.bincount(self.states[:, 0], minlength=self.problem.world.size).astype(np.float64)
        self._p /= self._p.sum()

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        self.position = -1
        self._advance()

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        self._advance()

    def summary(self) -> dict[str, Any]:
        return {"kind": "scripted", "position": self.position, "states": int(len(self.states))}


def _as_states(problem: Problem, states: Sequence[int] | np.ndarray, prey: int, seed: int) -> np.ndarray:
    from hexplan.rng import stream

    a = np.asarray(states, dtype=np.int32)
    m = problem.predator
    if a.ndim == 2:
        if a.shape[1] != m.state_size or len(a) == 0:
            raise ValueError(f"states must be (n, {m.state_size}) rows, got shape {a.shape}")
        return a.copy()
    if a.ndim != 1 or len(a) == 0:
        raise ValueError("give a non-empty list of cells or of state rows")
    out = np.zeros((len(a), m.state_size), dtype=np.int32)
    if m.place is None:
        out[:] = a[:, None]
        return out
    w, s = problem.world.arrays(), stream(np.random.default_rng(seed))
    for row, cell in zip(out, a):
        m.place(w, m.params, int(cell), prey, s, row)
    return out


# -- planners ----------------------------------------------------------------------------------------------

#: The budgets :func:`check_planner` tries: ordinary ones, tiny ones (anytime), and a branch count too
#: large to reach, so that only the milliseconds can stop the search (whichever comes first).
PLANNER_BUDGETS = (Budget(branches=50), Budget(branches=1), Budget(ms=10.0), Budget(ms=1.0),
                   Budget(branches=10**9, ms=5.0))


#: How far past ``budget.ms`` :func:`check_planner` lets the median timed decision of a budget answer. A
#: loaded machine delays single decisions by tens of milliseconds, so the median is held to it, and every
#: single decision only to ``SPIKE_FACTOR`` times as much: a planner taking 50 ms on a 1 ms budget fails.
SLACK_MS = 20.0
SPIKE_FACTOR = 10


def check_planner(problem: Problem, planner: Planner, *, belief: BeliefFilter | None = None,
                  budgets: Sequence[Budget] = PLANNER_BUDGETS, decisions: int = 12, seed: int = 0,
                  slack_ms: float = SLACK_MS) -> dict[str, Any]:
    """Check a planner's contract on ``problem``; a dict of what was checked, or :class:`ContractError`.

    For each budget it plays ``decisions`` decisions in the lockstep world (a new episode when one
    ends), and requires: a :class:`Decision` whose cell is the prey's or a free neighbour; no more
    branches than ``budget.branches`` (when it reports them); with ``budget.ms``, an answer within the
    budget plus ``slack_ms`` for the median decision (default :data:`SLACK_MS`, 20 ms: a planner taking
    50 ms on a 1 ms budget fails) and plus ``SPIKE_FACTOR * slack_ms`` for every one (a loaded machine
    delays single decisions); and, with branch budgets only, the same decisions from the same seed after
    :meth:`Planner.reset`. The first decision is not timed (it may compile kernels). ``belief``:
    default a :class:`FixedBelief` of the predator's spawn.
    """
    from hexplan.agent import without_truth
    from hexplan.simulation import LockstepWorld

    belief = belief if belief is not None else FixedBelief.from_spawn(problem, seed=seed)
    world = LockstepWorld(problem)
    report: dict[str, Any] = {"decisions": 0, "budgets": [], "worst_ms_over": {}, "reproducible": []}

    def play(budget: Budget, timed: bool) -> list[int]:
        rng = np.random.default_rng(seed)
        obs = world.reset(np.random.default_rng(seed + 1))
        belief.reset(without_truth(obs), rng)
        planner.reset(rng)
        cells, worst, times = [], -math.inf, []
        for k in range(decisions):
            if obs.done:
                obs = world.reset(rng)
                belief.reset(without_truth(obs), rng)
                planner.reset(rng)
            t0 = time.perf_counter()
            decision = planner.decide(without_truth(obs), belief, budget, rng)
            ms = (time.perf_counter() - t0) * 1000.0
            where = f"budget {budget}, decision {k} (prey at {obs.prey}, step {obs.step})"
            _require(isinstance(decision, Decision), f"{where}: decide() returned {type(decision).__name__}, not a Decision")
            legal = world.legal_moves()
            _require(int(decision.cell) in legal,
                     f"{where}: cell {decision.cell} is not a legal move (legal: {', '.join(map(str, legal))})")
            if budget.branches is not None and decision.branches:
                _require(decision.branches <= budget.branches,
                         f"{where}: {decision.branches} branches for a budget of {budget.branches}")
            if timed and budget.ms is not None and k > 0:
                worst = max(worst, ms - budget.ms)
                times.append(ms)
                _require(ms <= budget.ms + SPIKE_FACTOR * slack_ms,
                         f"{where}: answered after {ms:.1f} ms for a budget of {budget.ms} ms "
                         f"(+{SPIKE_FACTOR * slack_ms} ms slack for one decision): "
                         "a planner must stop when its time is up and answer with its best move so far")
            cells.append(int(decision.cell))
            report["decisions"] += 1
            obs = world.step(int(decision.cell))
            if not obs.done:
                belief.update(without_truth(obs), rng)
        if times:
            median = float(np.median(times))
            _require(median <= budget.ms + slack_ms,
                     f"budget {budget}: the median decision took {median:.1f} ms for a budget of {budget.ms} ms "
                     f"(+{slack_ms} ms slack; slack_ms= widens it): a planner must stop when its time is up and "
                     "answer with its best move so far")
        if budget.ms is not None:
            report["worst_ms_over"][str(budget)] = round(worst, 3)
        return cells

    for budget in budgets:
        first = play(budget, timed=True)
        report["budgets"].append(str(budget))
        if budget.ms is None:
            again = play(budget, timed=False)
            _require(first == again, f"budget {budget}: the same seed gave different decisions after reset() "
                                     f"({first} then {again}): all randomness must come from the Generator given")
            report["reproducible"].append(str(budget))
    return report


# -- predators ---------------------------------------------------------------------------------------------

def _check_batch_place(problem: Problem, batch, rng: np.random.Generator) -> int:
    """``batch`` (a model's ``batch_place`` kernel) against ``place`` per row: the same states and the same
    stream afterwards, for prey cells in and out of sight; the rows compared."""
    from hexplan.rng import stream

    m, world = problem.predator, problem.world
    w = world.arrays()
    rows = 0
    for prey in [int(world.start), -1, *(int(c) for c in rng.choice(w.free_cells, 4))]:
        cells = rng.choice(w.free_cells, 200).astype(np.int32)
        one = stream(rng)
        many = one.copy()
        expected = np.zeros((len(cells), m.state_size), dtype=np.int32)
        for i, cell in enumerate(cells):
            m.place(w, m.params, int(cell), prey, one, expected[i])
        got = np.zeros_like(expected)
        batch(w, m.params, cells, prey, many, got)
        _require(np.array_equal(got, expected) and np.array_equal(one, many),
                 f"batch_place and place differ (prey at {prey}): the batch must make place's draws, in order")
        rows += len(cells)
    return rows


def check_predator(problem: Problem, *, pairs: int = 6, draws: int = 2000, steps: int = 200, seed: int = 0) -> dict[str, Any]:
    """Check a predator model's kernels against each other and against its ``transition``.

    ``spawn`` puts the predator on a spawn cell (``w.spawn_cells``, else a free cell); ``step`` moves it
    at most one cell, to a free neighbour, and returns how many cells it moved (0 or 1); ``moves`` is a
    non-negative count, at most ``transition.reach``; ``place`` puts it on the cell asked; the same
    stream gives the same draws. When the model has a ``transition``, its one-turn distribution is
    compared with ``draws`` turns sampled from the kernels at ``pairs`` (predator, prey) cells: every
    end cell the kernels reach must have positive probability, and the total variation must be within
    sampling error. When it has a ``table`` for the world, ``draws`` turns of ``table_turns`` are
    compared with as many of ``moves`` and ``step`` the same way (two samples: twice the error). Its
    ``batch_place`` kernel, when it gives one, must make exactly ``place``'s states and draws.
    """
    from hexplan.rng import stream
    from hexplan.rules import capture_args, capture_mask

    m, world = problem.predator, problem.world
    w = world.arrays()
    rng = np.random.default_rng(seed)
    _require(isinstance(m.params, np.ndarray) and m.params.dtype == np.float64, "PredatorModel.params must be a float64 array")
    _require(isinstance(m.state_size, int) and m.state_size >= 1, "PredatorModel.state_size must be an int >= 1")
    free = np.zeros(world.size, dtype=bool)
    free[w.free_cells] = True
    spawnable = w.spawn_cells if len(w.spawn_cells) else w.free_cells
    report: dict[str, Any] = {"spawns": 0, "steps": 0, "moves_max": 0, "transition": None, "table": None}

    def walk(seed_words: int) -> list[int]:
        s = stream(np.random.default_rng(seed_words))
        trace = []
        state = np.zeros(m.state_size, dtype=np.int32)
        m.spawn(w, m.params, int(world.start), s, state)
        c = int(state[0])
        _require(c in spawnable, f"spawn put the predator on cell {c}, not a spawn cell")
        report["spawns"] += 1
        prey = int(world.start)
        for _ in range(steps):
            before = int(state[0])
            moved = m.step(w, m.params, state, prey, s)
            after = int(state[0])
            _require(moved in (0, 1), f"step returned {moved!r}: it must return the cells moved, 0 or 1")
            _require((after != before) == (moved == 1), f"step returned {moved} but moved the predator {before} -> {after}")
            _require(after == before or after in w.neighbours[before],
                     f"step moved the predator {before} -> {after}: one sub-step moves at most one cell, to a neighbour")
            _require(free[after], f"step moved the predator onto cell {after}, which is not free")
            k = m.moves(m.params, s)
            _require(isinstance(k, (int, np.integer)) and k >= 0, f"moves returned {k!r}: a count of sub-steps >= 0")
            report["moves_max"] = max(report["moves_max"], int(k))
            report["steps"] += 1
            trace.append(after)
            nb = w.neighbours[prey]
            prey = int(rng.choice(np.concatenate(([prey], nb[nb >= 0]))))
        return trace

    state_rng = int(rng.integers(1 << 31))
    saved = rng.bit_generator.state
    first = walk(state_rng)
    rng.bit_generator.state = saved
    _require(first == walk(state_rng), "the same stream gave different predator walks: kernels must draw from the stream only")
    if m.place is not None:
        s = stream(rng)
        state = np.zeros(m.state_size, dtype=np.int32)
        for cell in rng.choice(w.free_cells, min(20, len(w.free_cells)), replace=False):
            m.place(w, m.params, int(cell), int(world.start), s, state)
            _require(int(state[0]) == int(cell), f"place(cell={cell}) put the predator on {state[0]}")
        batch = m.batch_place(m) if m.batch_place is not None else None
        report["batch_place"] = "declined" if batch is None else _check_batch_place(problem, batch, rng)
    capture = capture_args(problem.capture)
    if m.table is not None and m.table_turns is not None:
        report["table"] = _check_table_turns(problem, pairs, draws, rng)
    if m.transition is None:
        return report
    t = m.transition(m, w, capture)
    if t is None:
        report["transition"] = "declined"
        return report
    _require(report["moves_max"] <= t.reach, f"moves drew {report['moves_max']} sub-steps, more than transition.reach={t.reach}")
    s = stream(rng)
    compared = []
    for _ in range(pairs):
        prey, cell = (int(c) for c in rng.choice(w.free_cells, 2, replace=False))
        onehot = np.zeros(world.size)
        onehot[cell] = 1.0
        exact = np.asarray(t.turn(onehot, prey), dtype=np.float64)
        caught = capture_mask(w, prey, *capture)
        ends = np.zeros(world.size)
        state = np.zeros(m.state_size, dtype=np.int32)
        for _ in range(draws):
            if caught[cell]:
                continue
            end = _kernel_turn(m, w, cell, prey, s, state, caught)
            if end >= 0:
                ends[end] += 1
        sampled = ends / draws
        reached = np.flatnonzero(ends)
        _require(np.all(exact[reached] > 0), f"predator {cell}, prey {prey}: the kernels reach cells "
                                             f"{reached[exact[reached] <= 0].tolist()} that transition gives probability 0")
        tv = 0.5 * np.abs(sampled - exact).sum()
        tolerance = 2.0 * np.sqrt(exact * (1 - exact) / draws).sum() + 2.0 / draws
        _require(tv <= tolerance, f"predator {cell}, prey {prey}: transition and {draws} draws of the kernels differ by "
                                  f"total variation {tv:.4f} (sampling error allows {tolerance:.4f})")
        compared.append({"predator": cell, "prey": prey, "tv": round(float(tv), 4), "tolerance": round(float(tolerance), 4)})
    report["transition"] = compared
    return report


def _kernel_turn(m, w, cell: int, prey: int, s: np.ndarray, state: np.ndarray, caught: np.ndarray,
                 placed: np.ndarray | None = None) -> int:
    """One turn of ``moves`` and ``step`` from a state ``place``d at ``cell`` (a copy of it into ``placed``):
    the cell it ends on, -1 when a sub-step ends on a ``caught`` cell."""
    if m.place is not None:
        m.place(w, m.params, cell, prey, s, state)
    else:
        state[:] = cell
    if placed is not None:
        placed[:] = state
    for _ in range(m.moves(m.params, s)):
        m.step(w, m.params, state, prey, s)
        if caught[state[0]]:
            return -1
    return int(state[0])


def _check_table_turns(problem: Problem, pairs: int, draws: int, rng: np.random.Generator) -> Any:
    """``PredatorModel.table_turns`` against ``moves`` and ``step`` (see :func:`check_predator`)."""
    from hexplan.rng import stream
    from hexplan.rules import capture_args, capture_mask

    m, world = problem.predator, problem.world
    w = world.arrays()
    table = m.table(m, w)
    if table is None:
        return "declined"
    _require(isinstance(table, np.ndarray) and table.dtype == np.int32 and table.ndim == 1,
             "PredatorModel.table must return a 1-D int32 array (or None)")
    table = np.ascontiguousarray(table)
    capture = capture_args(problem.capture)
    free = np.zeros(world.size, dtype=bool)
    free[w.free_cells] = True
    s = stream(rng)
    compared = []
    for _ in range(pairs):
        prey, cell = (int(c) for c in rng.choice(w.free_cells, 2, replace=False))
        caught = capture_mask(w, prey, *capture)
        if caught[cell]:
            continue
        states = np.zeros((draws, m.state_size), dtype=np.int32)
        state = np.zeros(m.state_size, dtype=np.int32)
        by_step = np.zeros(world.size)
        for i in range(draws):
            end = _kernel_turn(m, w, cell, prey, s, state, caught, placed=states[i])
            if end >= 0:
                by_step[end] += 1
        alive = np.ones(draws, dtype=np.bool_)
        m.table_turns(table, m.params, states, prey, s, caught, alive)
        _require(np.all(free[states[:, 0]]), "table_turns moved a predator onto a cell that is not free")
        _require(not np.any(alive & caught[states[:, 0]]), "table_turns left a state on a flagged (stop) cell alive")
        by_table = np.bincount(states[alive, 0], minlength=world.size).astype(float)
        a, b = by_step / draws, by_table / draws
        tv = 0.5 * np.abs(a - b).sum()
        pooled = (a + b) / 2
        tolerance = 2.0 * np.sqrt(2.0 * pooled * (1 - pooled) / draws).sum() + 4.0 / draws
        _require(tv <= tolerance, f"predator {cell}, prey {prey}: table_turns and step differ by total variation "
                                  f"{tv:.4f} over {draws} turns each (sampling error allows {tolerance:.4f})")
        compared.append({"predator": cell, "prey": prey, "tv": round(float(tv), 4), "tolerance": round(float(tolerance), 4)})
    return compared


# -- filters ---------------------------------------------------------------------------------------------

def check_filter(problem: Problem, belief: BeliefFilter, *, episodes: int = 3, seed: int = 0, samples: int = 64) -> dict[str, Any]:
    """Check a belief filter against what the prey sees in the lockstep world.

    The prey walks towards the goal with random detours. After every reset and update the marginal
    ``probabilities()`` is a distribution over free cells; while the predator is unseen it puts no mass
    on a cell the prey sees (or its own); when it is seen, all of it on that cell; ``sample(n)`` gives
    ``(n, state_size)`` int32 states on cells of positive probability; ``summary()`` is JSON.
    """
    from hexplan.agent import without_truth
    from hexplan.simulation import LockstepWorld

    world = LockstepWorld(problem)
    w = problem.world
    rng = np.random.default_rng(seed)
    report = {"observations": 0, "unseen": 0, "seen": 0}

    def check(obs: Observation) -> None:
        where = f"step {obs.step} (prey {obs.prey}, predator {'seen at ' + str(obs.predator) if obs.predator >= 0 else 'unseen'})"
        p = np.asarray(belief.probabilities())
        _require(p.shape == (w.size,) and np.all(np.isfinite(p)) and np.all(p >= 0), f"{where}: probabilities() is not (N,) non-negative")
        _require(abs(p.sum() - 1.0) < 1e-6, f"{where}: probabilities() sums to {p.sum()}, not 1")
        _require(p[~w.free].sum() == 0, f"{where}: mass on obstacle cells {np.flatnonzero(p * ~w.free).tolist()}")
        if obs.predator == NO_CELL:
            seen_cells = w.visible[obs.prey].copy()
            seen_cells[obs.prey] = True
            bad = np.flatnonzero((p > 0) & seen_cells)
            _require(bad.size == 0, f"{where}: mass {p[bad].sum():.3g} on cells the prey sees ({bad.tolist()[:10]}), "
                                    "where the predator would have been seen")
            report["unseen"] += 1
        else:
            _require(p[obs.predator] > 1 - 1e-9, f"{where}: the predator is seen, but only {p[obs.predator]:.3g} of the mass is on its cell")
            report["seen"] += 1
        states = np.asarray(belief.sample(samples, rng))
        _require(states.shape == (samples, problem.predator.state_size) and states.dtype == np.int32,
                 f"{where}: sample({samples}) gave {states.shape} {states.dtype}, not ({samples}, {problem.predator.state_size}) int32")
        _require(np.all(p[states[:, 0]] > 0), f"{where}: sample() drew cells of probability 0")
        json.dumps(belief.summary())
        report["observations"] += 1

    for _ in range(episodes):
        obs = world.reset(rng)
        if obs.done:
            continue
        belief.reset(without_truth(obs), rng)
        check(obs)
        while not obs.done:
            moves = world.legal_moves()
            toward = int(w.next_hop[obs.prey, w.goal])
            cell = toward if rng.random() < 0.6 and toward in moves else int(rng.choice(moves))
            obs = world.step(cell)
            if not obs.done:
                belief.update(without_truth(obs), rng)
                check(obs)
    _require(report["observations"] > 0, "no observation was checked (every episode ended at its spawn)")
    return report


# -- transports ------------------------------------------------------------------------------------------

def check_transport(problem: Problem, transport: Transport, *, episodes: int = 2, seed: int = 0,
                    policy: Callable[[Observation], int] | None = None) -> dict[str, Any]:
    """Check a transport's episode protocol (``start_episode`` / ``act`` / ``deadline_ms`` / ``faults``).

    Each episode starts at step 0 with the prey on a free cell, each ``act`` returns an observation no
    earlier than the last, the predator (when seen) is on a free cell, and the episode ends with one of
    :data:`hexplan.components.OUTCOMES` within the step limit. ``deadline_ms()`` is None (lockstep) or
    a non-negative number; ``faults()`` maps names to non-negative ints. A lockstep transport must also
    apply every move (the prey is where the decision sent it, one step later) and replay an episode
    exactly from the same index and seed. ``policy(observation) -> cell``: default the shortest path
    to the goal. The transport is not closed.
    """
    w = problem.world
    policy = policy or (lambda obs: int(w.next_hop[obs.prey, w.goal]))
    report: dict[str, Any] = {"episodes": 0, "steps": 0, "outcomes": {}, "lockstep": None}

    def episode(index: int) -> list[tuple]:
        obs = transport.start_episode(index, seed + index)
        where = f"episode {index}"
        _require(isinstance(obs, Observation), f"{where}: start_episode returned {type(obs).__name__}, not an Observation")
        _require(obs.step == 0, f"{where}: the first observation is at step {obs.step}, not 0")
        trace = [(obs.step, obs.prey, obs.predator, obs.done, obs.outcome)]
        lockstep = transport.deadline_ms() is None
        report["lockstep"] = lockstep if report["lockstep"] is None else report["lockstep"] and lockstep
        limit = problem.max_steps
        while not obs.done:
            _require(0 <= obs.prey < w.size and w.free[obs.prey], f"{where} step {obs.step}: the prey on cell {obs.prey}, not a free cell")
            _require(obs.predator == NO_CELL or (0 <= obs.predator < w.size and w.free[obs.predator]),
                     f"{where} step {obs.step}: the predator seen on cell {obs.predator}, not a free cell")
            deadline = transport.deadline_ms()
            _require(deadline is None or (isinstance(deadline, (int, float)) and deadline >= 0),
                     f"{where}: deadline_ms() returned {deadline!r}")
            cell = int(policy(obs))
            before = obs
            obs = transport.act(Decision(cell=cell))
            _require(isinstance(obs, Observation), f"{where}: act returned {type(obs).__name__}, not an Observation")
            _require(obs.step >= before.step, f"{where}: act went back from step {before.step} to {obs.step}")
            if lockstep:
                _require(obs.step == before.step + 1, f"{where}: a lockstep act must advance one step ({before.step} -> {obs.step})")
                _require(obs.prey == cell, f"{where} step {obs.step}: the prey is on {obs.prey}, not on {cell} where it was sent")
            _require(obs.step <= limit + 1, f"{where}: step {obs.step} past the step limit {limit} without an end")
            trace.append((obs.step, obs.prey, obs.predator, obs.done, obs.outcome))
            report["steps"] += 1
        _require(obs.outcome in OUTCOMES, f"{where}: the episode ended with outcome {obs.outcome!r}, not one of {', '.join(OUTCOMES)}")
        faults = transport.faults()
        _require(isinstance(faults, dict) and all(isinstance(k, str) and isinstance(v, (int, np.integer)) and v >= 0
                                                  for k, v in faults.items()), f"{where}: faults() returned {faults!r}")
        report["episodes"] += 1
        report["outcomes"][obs.outcome] = report["outcomes"].get(obs.outcome, 0) + 1
        return trace

    traces = [episode(i) for i in range(episodes)]
    if report["lockstep"]:
        _require(episode(0) == traces[0], "a lockstep transport replayed episode 0 with the same seed and moves differently")
    return report


# -- replay ----------------------------------------------------------------------------------------------

def replay(records: Iterable[dict[str, Any]], planner: Planner, belief: BeliefFilter,
           budget: Budget | None = None) -> list[dict[str, Any]]:
    """Feed a run's logged observations (``hexplan run --log``) to ``planner`` and ``belief``: no world.

    Only what the prey saw is used (``step``, ``prey``, ``seen``, ``stale``, ``time``); the logged true
    predator cell is never read. Each episode is replayed with the seeds the run gave it, so fresh
    components must decide exactly as the logged ones did. Returns one dict per logged decision:
    ``episode``, ``step``, ``logged`` and ``replayed`` (cells), ``logged_belief`` and ``replayed_belief``
    (the step record's belief summary and top cells).
    """
    from hexplan.agent import _jsonable, belief_record, component_rng, episode_seed

    records = list(records)
    header = next((r for r in records if r.get("type") == "run"), None)
    if header is None:
        raise ValueError("no run header: not a `hexplan run --log` file")
    if budget is None:
        budget = Budget(branches=header["budget"]["branches"], ms=header["budget"]["ms"])
    by_episode: dict[int, list[dict[str, Any]]] = {}
    for r in records:
        if r.get("type") == "step":
            by_episode.setdefault(int(r["episode"]), []).append(r)
    out = []
    for index, steps in sorted(by_episode.items()):
        ep_seed = episode_seed(int(header["seed"]), index)
        planner_rng, belief_rng = component_rng(ep_seed, 1), component_rng(ep_seed, 2)
        for k, r in enumerate(steps):
            obs = Observation(step=int(r["step"]), prey=int(r["prey"]), predator=int(r["seen"]),
                              stale=bool(r.get("stale", False)), time=float(r.get("time", 0.0)))
            if k == 0:
                belief.reset(obs, belief_rng)
                planner.reset(planner_rng)
            elif not obs.stale:
                belief.update(obs, belief_rng)
            cell = obs.prey if obs.stale else int(planner.decide(obs, belief, budget, planner_rng).cell)
            out.append({"episode": index, "step": obs.step, "logged": int(r["decision"]), "replayed": cell,
                        "logged_belief": r.get("belief"),
                        "replayed_belief": json.loads(json.dumps(belief_record(belief), default=_jsonable))})
    return out
