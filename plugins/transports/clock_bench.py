"""Does a clocked world play lockstep's game? The predator's transitions per prey step, measured in each.

Behind ``hexplan bench clock`` and the tests of :mod:`hexplan.clock`'s rule. The same prey walk (a
policy that never looks at the predator: ``shortest-path`` to the goal, a ``random`` walk, or ``hold``)
is played, from the same seeds, in

- ``lockstep``: :class:`hexplan.simulation.LockstepWorld`;
- ``clocked``: :class:`~hexplan_plugins.transports._clock.ClockedWorld`, the world of ``sim-realtime``
  and of the rig emulator (``hexplan rig`` runs this same object behind Zenoh), advanced on a virtual
  clock (no wall time);
- ``habitat``: the fake habitat's world (:class:`hexplan_plugins.habitat.fake.FakeHabitat`), frame by
  frame at its 90 frames per second of habitat time, its prey robot sent one cell per prey step.

For each prey step that the episode outlives, one *transition*: whether the predator saw the prey
when its turn began (``pursuing``, else ``exploring``), whether its cell changed by the next prey step
and how many cells it moved (hops, counted on its ``step`` kernel's returns). Each clocked world is
compared with lockstep by behaviour: change rates by a two-proportion z-test, hop counts by a
chi-square test of homogeneity (two-sided p-values; :func:`compare`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Literal

import numpy as np

from hexplan.components import Problem

WORLDS = ("lockstep", "clocked", "habitat")
POLICIES = ("shortest-path", "random", "hold")
BEHAVIOURS = ("exploring", "pursuing", "all")
Policy = Literal["shortest-path", "random", "hold"]


@dataclass
class Transitions:
    """The predator's transitions in one world: per prey step, pursuing (bool), changed (bool), hops."""

    pursuing: list[bool] = field(default_factory=list)
    changed: list[bool] = field(default_factory=list)
    hops: list[int] = field(default_factory=list)
    episodes: int = 0

    def add(self, pursuing: bool, changed: bool, hops: int) -> None:
        self.pursuing.append(bool(pursuing))
        self.changed.append(bool(changed))
        self.hops.append(int(hops))

    def of(self, behaviour: str) -> tuple[np.ndarray, np.ndarray]:
        """``(changed, hops)`` arrays of the prey steps with ``behaviour`` (``exploring``/``pursuing``/``all``)."""
        p = np.asarray(self.pursuing, dtype=bool)
        mask = np.ones_like(p) if behaviour == "all" else (p if behaviour == "pursuing" else ~p)
        return np.asarray(self.changed, dtype=bool)[mask], np.asarray(self.hops, dtype=np.int64)[mask]


class _Counted:
    """A predator ``step`` kernel that also counts the cells it moved (called from Python by the worlds)
    and, given ``caught(prey, cell)``, notes a capture after a sub-step in ``capture``."""

    def __init__(self, step: Callable[..., int]):
        self.step = step
        self.moved = 0
        self.caught: Callable[[int, int], bool] | None = None
        self.capture = False

    def __call__(self, w, params, state, prey, rng) -> int:
        m = int(self.step(w, params, state, prey, rng))
        self.moved += m
        if self.caught is not None and self.caught(prey, int(state[0])):
            self.capture = True
        return m


def _counted(problem: Problem) -> tuple[Problem, _Counted]:
    counter = _Counted(problem.predator.step)
    return replace(problem, predator=replace(problem.predator, step=counter)), counter


def _policy(problem: Problem, policy: str, seed: int) -> Callable[[int], int]:
    world = problem.world
    goal = int(world.goal)
    if policy == "shortest-path":
        return lambda prey: int(world.next_hop[prey, goal])
    if policy == "hold":
        return lambda prey: prey
    if policy == "random":
        rng = np.random.default_rng([seed, 1])
        neighbours = np.asarray(world.arrays().neighbours)

        def walk(prey: int) -> int:
            row = neighbours[prey]
            options = np.concatenate(([prey], row[row >= 0]))
            return int(options[rng.integers(options.shape[0])])
        return walk
    raise ValueError(f"prey policy {policy!r}: expected one of {', '.join(POLICIES)}")


def lockstep(problem: Problem, episodes: int, seed: int, policy: Policy = "shortest-path") -> Transitions:
    """The transitions of ``episodes`` lockstep episodes (episode ``i`` from seed ``seed + i``)."""
    from hexplan.simulation import LockstepWorld

    counted, counter = _counted(problem)
    visible = problem.world.visible
    out = Transitions()
    for i in range(episodes):
        world = LockstepWorld(counted)
        world.reset(np.random.default_rng(seed + i))
        walk = _policy(problem, policy, seed + i)
        while not world.done:
            if world.move_prey(walk(world.prey)) is not None:
                break
            before, moved = world.predator, counter.moved
            pursuing = bool(visible[before, world.prey])
            if world.move_predator() is not None or world.end_step() is not None:
                break  # the prey step the episode ended in is not counted (nor in the clocked worlds)
            out.add(pursuing, world.predator != before, counter.moved - moved)
        out.episodes += 1
    return out


def clocked(problem: Problem, episodes: int, seed: int, policy: Policy = "shortest-path") -> Transitions:
    """The transitions in ``sim-realtime``'s and the rig's world, on a virtual clock, decisions on time."""
    from hexplan_plugins.transports._clock import ClockedWorld

    counted, counter = _counted(problem)
    visible = problem.world.visible
    world = ClockedWorld(counted)
    out = Transitions()
    for i in range(episodes):
        world.reset(seed + i)
        walk = _policy(problem, policy, seed + i)
        before_tick = world.period * (1.0 - 1e-6)  # just before a prey step: every earlier event played
        world.advance(before_tick)
        before, moved = world.predator, counter.moved
        k = 0
        while not world.done:
            world.command(walk(world.prey))
            k += 1
            world.advance(k * world.period + before_tick)
            if world.done:
                break
            out.add(bool(visible[before, world.prey]), world.predator != before, counter.moved - moved)
            before, moved = world.predator, counter.moved
        out.episodes += 1
    return out


def habitat(problem: Problem, episodes: int, seed: int, policy: Policy = "shortest-path") -> Transitions:
    """The transitions in the fake habitat's world, driven frame by frame (no sockets, no wall time).

    Its prey robot is sent to the next cell of ``policy`` one step time ahead, so that it reaches the
    cell at the prey step's time; the predator's kernel is given the prey's tracked (nearest) cell,
    which in the second half of a step time is already the next one. An episode ends by the arena's
    capture rule on the kernel's cells, checked as lockstep checks it (after each sub-step, and where
    the prey arrives), not by the fake's report on the tracked positions, whose glide lags the kernel:
    what is measured is the fake's clock, not its tracking. It drives the fake through its own world
    methods (``_reset``, ``_advance``), as its serving loop does, without the loop's sockets and sleeps.
    """
    from hexplan.rules import capture_args, captured
    from hexplan_plugins.habitat.fake import FakeFaults, FakeHabitat

    code, radius, los = capture_args(problem.capture)
    w = problem.world.arrays()
    counted, counter = _counted(problem)
    counter.caught = lambda prey, cell: bool(captured(w, prey, cell, code, radius, los))
    visible = problem.world.visible
    fake = FakeHabitat(counted, seed=seed, faults=FakeFaults(frame_loss=0.0), say=lambda line: None)
    dt = 1.0 / fake.fps
    max_steps = int(problem.max_steps)
    frame = 0
    out = Transitions()
    for i in range(episodes):
        # _reset counts the episode up and seeds it from (seed, episode): the fake's own streams (the
        # lab's protocol carries no seed), so its episodes are not lockstep's draws, only their law
        fake.episode = seed + i - 1
        fake._reset()
        origin = fake.time
        walk = _policy(problem, policy, seed + i)
        goal = int(problem.world.goal)

        def send(cell: int) -> None:
            fake.destination = fake.cells.xy[cell].copy()
            fake.destination_expires = fake.time + 5.0

        # prey step k is the prey's arrival at its k-th cell: each is sent one step time ahead
        prey, arriving = int(problem.world.start), walk(int(problem.world.start))
        send(arriving)
        before, moved = int(fake.state[0]), counter.moved
        k = 0
        counter.capture = False
        while not counter.capture:
            if fake.time + dt >= origin + (k + 1) * fake.period:  # the next frame is at or past prey step k + 1
                if k > 0:  # the predator's turn after prey step k is over
                    out.add(bool(visible[before, prey]), int(fake.state[0]) != before, counter.moved - moved)
                k += 1
                prey = arriving
                if prey == goal or counter.caught(prey, int(fake.state[0])) or k >= max_steps:
                    break  # as lockstep: goal, the prey in the predator's reach, or the last step
                before, moved = int(fake.state[0]), counter.moved
                arriving = walk(prey)
                send(arriving)
            frame += 1
            fake.time = frame * dt
            fake._advance(dt)
        fake.running = False
        out.episodes += 1
    return out


MEASURES = {"lockstep": lockstep, "clocked": clocked, "habitat": habitat}


def _two_proportions(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p of the pooled two-proportion z-test that ``a`` and ``b`` (bool arrays) share a rate."""
    from scipy.stats import norm

    na, nb = a.shape[0], b.shape[0]
    if na == 0 or nb == 0:
        return float("nan")
    pooled = (a.sum() + b.sum()) / (na + nb)
    if pooled in (0.0, 1.0):
        return 1.0
    z = (a.mean() - b.mean()) / np.sqrt(pooled * (1 - pooled) * (1 / na + 1 / nb))
    return float(2 * norm.sf(abs(z)))


def _homogeneity(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p of the chi-square test that hop counts ``a`` and ``b`` follow one distribution."""
    from scipy.stats import chi2_contingency

    if a.shape[0] == 0 or b.shape[0] == 0:
        return float("nan")
    top = int(max(a.max(), b.max()))
    table = np.array([np.bincount(a, minlength=top + 1), np.bincount(b, minlength=top + 1)])
    table = table[:, table.sum(axis=0) > 0]
    if table.shape[1] < 2:
        return 1.0
    return float(chi2_contingency(table, correction=False).pvalue)


@dataclass(frozen=True)
class Row:
    """One world and behaviour of one condition, beside lockstep's (``p_*``: None for lockstep itself)."""

    condition: str
    world: str
    behaviour: str
    steps: int
    change_rate: float
    mean_hops: float
    hops: tuple[float, ...]  # fraction of prey steps with 0, 1, 2, 3+ hops
    p_change: float | None
    p_hops: float | None


def compare(condition: str, measured: dict[str, Transitions]) -> list[Row]:
    """Rows for every world in ``measured`` (which holds ``lockstep``) and behaviour (``exploring``,
    ``pursuing``, and ``all`` prey steps together), with the tests."""
    rows = []
    for behaviour in BEHAVIOURS:
        ref_changed, ref_hops = measured["lockstep"].of(behaviour)
        for name, t in measured.items():
            changed, hops = t.of(behaviour)
            n = changed.shape[0]
            shares = tuple(float(np.mean(np.minimum(hops, 3) == h)) if n else float("nan") for h in range(4))
            own = name == "lockstep"
            rows.append(Row(condition, name, behaviour, n, float(changed.mean()) if n else float("nan"),
                            float(hops.mean()) if n else float("nan"), shares,
                            None if own else _two_proportions(changed, ref_changed),
                            None if own else _homogeneity(hops, ref_hops)))
    return rows


@dataclass(frozen=True)
class Condition:
    """One rule set and predator speed setting: ``sets`` are ``--set`` overrides on the arena."""

    name: str
    sets: tuple[tuple[str, object], ...]


def conditions(speeds: tuple[float, ...] = (0.4, 1.0, 1.5), split: tuple[float, float] | None = (0.4, 1.5),
               rules: tuple[str, ...] = ("paper", "cellworld-2022")) -> list[Condition]:
    """Each rule set at each speed, and with separate exploration/pursuit speeds ``split``."""
    out = []
    for r in rules:
        for s in speeds:
            out.append(Condition(f"{r} speed={s:g}", (("rules", r), ("predator.speed", s))))
        if split is not None:
            e, p = split
            out.append(Condition(f"{r} explore={e:g} pursue={p:g}", (("rules", r), ("predator.speed", e),
                                 ("predator.exploration_speed", e), ("predator.pursuit_speed", p))))
    return out


def measure(arena_path, condition: Condition, episodes: int, seed: int, policy: Policy = "shortest-path",
            worlds: tuple[str, ...] = WORLDS, extra_sets: tuple[tuple[str, object], ...] = (),
            same_seeds: bool = False) -> list[Row]:
    """Play ``condition`` on the arena file in each of ``worlds`` (lockstep always) and compare them.

    Each world plays its own seeds (the ``j``-th world: ``seed + j * episodes`` on), so that the tests
    compare independent samples; ``same_seeds``: all play ``seed`` on (a clocked world with decisions
    on time then replays lockstep's episodes draw for draw, which says nothing statistical)."""
    from hexplan.arena import load_arena
    from hexplan.assemble import make_problem

    problem = make_problem(load_arena(arena_path, tuple(extra_sets) + condition.sets))
    names = ("lockstep",) + tuple(w for w in worlds if w != "lockstep")
    measured = {name: MEASURES[name](problem, episodes, seed + (0 if same_seeds else j * episodes), policy)
                for j, name in enumerate(names)}
    return compare(condition.name, measured)


def holm(pvalues: list[float], alpha: float) -> list[bool]:
    """Which of ``pvalues`` Holm's step-down procedure rejects at family-wise level ``alpha``."""
    from hexplan.stats import holm as adjusted

    return [p <= alpha for p in adjusted(pvalues)]


def _p(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.3g}" if value >= 1e-4 else f"{value:.1e}"


def format_rows(rows: list[Row], markdown: bool = False) -> str:
    """The comparison as a table (plain text, or markdown for the docs)."""
    head = ["condition", "world", "behaviour", "prey steps", "change rate", "mean hops", "hops 0/1/2/3+",
            "p change", "p hops"]
    body = [[r.condition, r.world, r.behaviour, str(r.steps), f"{r.change_rate:.3f}", f"{r.mean_hops:.3f}",
             "/".join(f"{h:.2f}" for h in r.hops), _p(r.p_change), _p(r.p_hops)] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" if i < 3 else "---:" for i in range(len(head))) + "|"]
        return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in body])
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    return "\n".join("  ".join(x.ljust(w) for x, w in zip(row, widths)).rstrip() for row in [head] + body)
