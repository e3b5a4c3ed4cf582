"""The sweep's grid: planners × budgets × variants, budget and variant syntax, unit seeds, tasks and chunks."""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.components import MAX_BUDGET_BRANCHES, Budget, EpisodeTask, budget_problems
from hexplan.errors import HexplanError

ChunkFn = Callable[[list[EpisodeTask]], list[dict[str, Any]]]
UnitKey = tuple[str, str, str, int]


class SweepError(HexplanError):
    """A sweep that cannot start: a bad grid, budget or variant, a results file of another sweep (exit 2)."""

    exit_code = 2


class SweepFailed(SweepError):
    """A chunk of episodes failed while the sweep ran (exit 1); what finished before stays in the file."""

    exit_code = 1


# --- the grid -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """A named set of overrides (``key.path``, YAML value text), applied after the sweep's own.

    Every key is an arena key (``lppo.k``, ``rules``, ``plugins.tlppo.horizon``...), except ``filter``,
    which chooses the belief filter plugin of the variant's episodes, and ``transport``, which chooses
    the world they are played in (``sim-realtime``: on a wall clock, for survival in real time).
    """

    name: str
    overrides: tuple[tuple[str, str], ...] = ()

    @property
    def arena_overrides(self) -> tuple[tuple[str, str], ...]:
        return tuple((k, v) for k, v in self.overrides if k not in COMPONENT_KEYS)

    @property
    def filter(self) -> str | None:
        return self._chosen("filter")

    @property
    def transport(self) -> str | None:
        return self._chosen("transport")

    def _chosen(self, key: str) -> str | None:
        chosen = [v for k, v in self.overrides if k == key]
        return chosen[-1] if chosen else None


#: Variant keys that choose a component instead of overriding an arena key.
COMPONENT_KEYS = ("filter", "transport")


@dataclass(frozen=True)
class SweepSpec:
    """What to run: every planner × budget × variant, ``episodes`` each, seeded by ``seed``.

    ``overrides`` (``--set``) apply to every variant; ``variants`` default to one unnamed variant;
    ``filter`` and ``transport`` are the belief filter and the transport of every variant that does
    not choose its own. ``common_seeds``: every variant of a (planner, budget) plays the same episode
    seeds (common random numbers), so that variants are compared episode by episode, as an ablation
    wants; by default each variant has seeds of its own. ``confirm``: the episodes come from the
    sweep seed's *confirmation stream* (:data:`CONFIRM_STREAM`), disjoint from the tuning stream every
    sweep without ``confirm`` plays: a setting chosen on a sweep's results is then reported on
    episodes it was not chosen on.
    """

    arena_path: str
    planners: tuple[str, ...]
    budgets: tuple[Budget, ...]
    episodes: int
    seed: int = 0
    variants: tuple[Variant, ...] = (Variant(""),)
    overrides: tuple[tuple[str, str], ...] = ()
    filter: str = "particle"
    transport: str = "sim"
    common_seeds: bool = False
    confirm: bool = False

    def __post_init__(self) -> None:
        problems = []
        if not self.planners:
            problems.append("no planner given")
        if len(set(self.planners)) != len(self.planners):
            problems.append(f"a planner is given twice: {', '.join(self.planners)}")
        if not self.budgets:
            problems.append("no budget given")
        labels = [budget_label(b) for b in self.budgets]
        if len(set(labels)) != len(labels):
            problems.append(f"a budget is given twice: {', '.join(labels)}")
        if self.episodes < 1:
            problems.append(f"--episodes must be at least 1, not {self.episodes}")
        if self.seed < 0:
            problems.append(f"--seed must be non-negative, not {self.seed}")
        names = [v.name for v in self.variants]
        if not names or len(set(names)) != len(names):
            problems.append(f"variant names must be unique: {', '.join(names) or '(none)'}")
        if problems:
            raise SweepError("; ".join(problems))

    @property
    def points(self) -> list[tuple[str, Budget, Variant]]:
        """Every (planner, budget, variant), budgets ascending within a planner and variant."""
        order = sorted(self.budgets, key=_budget_cost)
        return [(p, b, v) for p in self.planners for v in self.variants for b in order]


def budget_label(budget: Budget) -> str:
    """The budget as the sweep writes it: ``"100"`` (branches), ``"150ms"``, or ``"1000/150ms"`` (both)."""
    if budget.ms is None:
        return str(budget.branches)
    ms = f"{budget.ms:g}ms"
    return ms if budget.branches is None else f"{budget.branches}/{ms}"


def _budget_cost(budget: Budget) -> float:
    return float(budget.branches) if budget.branches is not None else 1e12 + float(budget.ms or 0)


_SERIES = (1, 2, 5)


def _series_between(lo: int, hi: int) -> list[int]:
    """The 1-2-5 series strictly between ``lo`` and ``hi``."""
    out = []
    decade = 1
    while decade <= hi:
        for m in _SERIES:
            v = m * decade
            if lo < v < hi:
                out.append(v)
        decade *= 10
    return out


_INT = re.compile(r"^(\d+(?:\.\d+)?)([kKmM]?)$")


def _parse_count(text: str) -> int | None:
    m = _INT.match(text)
    if not m:
        return None
    value = float(m.group(1)) * {"": 1, "k": 1_000, "m": 1_000_000}[m.group(2).lower()]
    if not 1 <= value <= MAX_BUDGET_BRANCHES or value != int(value):  # also refuses inf from 400 digits
        return None
    return int(value)


def parse_budgets(text: str) -> tuple[Budget, ...]:
    """Budgets from ``--budgets``: comma-separated items, in any order.

    An item is a branch count (``100``, ``20k``, ``1.5m``), a time (``150ms``), both (``1000/150ms``,
    whichever ends first), ``A..B`` (the 1-2-5 series from A to B: ``5..200`` = 5,10,20,50,100,200), or
    ``...`` between two counts, which fills in the 1-2-5 series between them (``5,10,...,200000``).
    """
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise SweepError("--budgets is empty")
    budgets: list[Budget] = []
    pending_fill = False
    for item in items:
        if item in ("...", "…"):
            if not budgets or budgets[-1].branches is None or budgets[-1].ms is not None:
                raise SweepError(f"--budgets {text!r}: '...' must follow a branch count")
            pending_fill = True
            continue
        if ".." in item:
            a, _, b = item.partition("..")
            lo, hi = _parse_count(a), _parse_count(b)
            if lo is None or hi is None or lo > hi:
                raise SweepError(f"--budgets: {item!r} is not a range A..B of branch counts with 1 <= A <= B <= {MAX_BUDGET_BRANCHES:,}")
            new = [Budget(branches=lo)] + [Budget(branches=v) for v in _series_between(lo, hi)] + ([Budget(branches=hi)] if hi > lo else [])
        else:
            new = [_parse_budget_item(item)]
        if pending_fill:
            prev, nxt = budgets[-1].branches, new[0].branches
            if nxt is None or new[0].ms is not None or nxt <= prev:  # type: ignore[operator]
                raise SweepError(f"--budgets {text!r}: '...' must stand between two increasing branch counts")
            budgets.extend(Budget(branches=v) for v in _series_between(prev, nxt))  # type: ignore[arg-type]
            pending_fill = False
        budgets.extend(new)
    if pending_fill:
        raise SweepError(f"--budgets {text!r}: '...' needs a branch count after it")
    seen: dict[str, Budget] = {}
    for b in budgets:
        seen.setdefault(budget_label(b), b)
    return tuple(seen.values())


def _parse_budget_item(item: str) -> Budget:
    branches_text, sep, ms_text = item.partition("/")
    if not sep and item.lower().endswith("ms"):
        branches_text, ms_text = "", item
    branches = _parse_count(branches_text) if branches_text else None
    ms = None
    if ms_text:
        try:
            ms = float(ms_text[:-2]) if ms_text.lower().endswith("ms") else None
        except ValueError:
            ms = None
        if ms is None or not ms > 0:
            raise SweepError(f"--budgets: {item!r}: a time is written like 150ms")
    if branches_text and branches is None:
        raise SweepError(f"--budgets: {item!r} is not a positive whole number of branches (at most {MAX_BUDGET_BRANCHES:,}; or 150ms, or A..B)")
    problems = budget_problems(branches, ms)
    if problems:
        raise SweepError(f"--budgets: {item!r}: {'; '.join(problems)}")
    return Budget(branches=branches, ms=ms)


_VARIANT_NAME = re.compile(r"^[A-Za-z0-9_.+-]+$")
_OVERRIDE_SPLIT = re.compile(r",(?=\s*[A-Za-z_][\w.\-]*\s*=)")


def parse_variant(text: str) -> Variant:
    """A ``--variant``: ``NAME`` or ``NAME:key=value,key=value`` (values are YAML and may hold commas)."""
    name, _, rest = text.partition(":")
    name = name.strip()
    if not _VARIANT_NAME.match(name):
        raise SweepError(f"--variant {text!r}: a variant needs a name of letters, digits and _.+- (NAME:key=value,...)")
    overrides = []
    for pair in _OVERRIDE_SPLIT.split(rest) if rest.strip() else []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise SweepError(f"--variant {text!r}: {pair!r} is not key=value")
        overrides.append((key.strip(), value.strip()))
    return Variant(name, tuple(overrides))


def parse_sets(pairs: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """``--set key=value`` strings as (key, value text) pairs."""
    out = []
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise SweepError(f"--set {pair!r}: expected key=value")
        out.append((key.strip(), value.strip()))
    return tuple(out)


def _key_int(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def sweep_spec(arena: str | Path, planners: Sequence[str], budgets: Sequence[str], episodes: int, seed: int,
               variants: Sequence[str] = (), sets: Sequence[str] = (), filter: str = "particle", transport: str = "sim",
               common_seeds: bool = False, confirm: bool = False) -> SweepSpec:
    """The :class:`SweepSpec` of ``hexplan sweep``'s options as given on its command line (budgets and
    variants as text, ``--set`` pairs as ``key=value``): one reading for the command and for whatever
    replays a recorded command (:mod:`hexplan.reproduce`)."""
    return SweepSpec(arena_path=str(arena), planners=tuple(planners), budgets=parse_budgets(",".join(budgets)),
                     episodes=int(episodes), seed=int(seed), variants=tuple(parse_variant(v) for v in variants) or (Variant(""),),
                     overrides=parse_sets(sets), filter=filter, transport=transport, common_seeds=bool(common_seeds),
                     confirm=bool(confirm))


#: The stream of confirmation episodes (``sweep --confirm``); tuning episodes are the stream "".
CONFIRM_STREAM = "confirm"


def point_seed(seed: int, planner: str, budget: str, variant: str, stream: str = "") -> int:
    """The run seed of one point ``(planner, budget, variant)``, from the sweep seed (a numpy SeedSequence).

    Episode ``i`` of the point is then episode ``i`` of a run with this seed
    (:func:`hexplan.agent.episode_seed`), so a unit's randomness depends on ``(sweep seed, planner,
    budget, variant, index)`` only, and ``hexplan run ARENA --planner P --budget B --seed <point seed>``
    replays a point's episodes. Strings enter the spawn key through a hash that is the same in every
    process (never Python's salted ``hash``).

    ``stream`` names a stream of seeds other than the tuning one (:data:`CONFIRM_STREAM`): its key
    has one more element, so no point of it shares a seed sequence with a point of the tuning stream
    of any sweep seed.
    """
    key = (_key_int(planner), _key_int(budget), _key_int(variant)) + ((_key_int(stream),) if stream else ())
    ss = np.random.SeedSequence(entropy=seed, spawn_key=key)
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def episode_seed(seed: int, planner: str, budget: str, variant: str, index: int, stream: str = "") -> int:
    """The seed the episode engine gives unit ``(planner, budget, variant, index)`` of a sweep seeded ``seed``."""
    from hexplan.agent import episode_seed as run_episode_seed

    return run_episode_seed(point_seed(seed, planner, budget, variant, stream), index)


def plan(spec: SweepSpec) -> list[EpisodeTask]:
    """Every unit of the sweep as a task, grouped by point, budgets ascending."""
    arena_path = str(Path(spec.arena_path).resolve())
    tasks = []
    for planner, budget, variant in spec.points:
        seed = point_seed(spec.seed, planner, budget_label(budget), "" if spec.common_seeds else variant.name,
                          CONFIRM_STREAM if spec.confirm else "")
        overrides = spec.overrides + variant.arena_overrides
        for i in range(spec.episodes):
            tasks.append(EpisodeTask(arena_path, planner, budget, seed, i, overrides, variant.name, variant.filter or spec.filter,
                                     variant.transport or spec.transport))
    return tasks


def unit_key(task: EpisodeTask) -> UnitKey:
    return (task.planner, budget_label(task.budget), task.variant, task.index)



def chunk_size_for(budget: Budget, chunk_branches: int = 50_000, most: int = 50) -> int:
    """Episodes per chunk so that a chunk costs roughly the same whatever the budget.

    Cheap points go in big chunks (less overhead), costly ones in small chunks (less lost on a crash,
    better balance across workers at the end of a sweep).
    """
    if budget.branches is not None:
        return max(1, min(most, chunk_branches // max(1, budget.branches)))
    return max(1, min(most, int(2_000 // max(1.0, budget.ms or 1.0))))


def make_chunks(tasks: Sequence[EpisodeTask], chunk_size: int | None = None) -> list[list[EpisodeTask]]:
    """Tasks cut into chunks of one point each (``chunk_size`` episodes, or :func:`chunk_size_for`)."""
    by_point: dict[tuple[str, str, str], list[EpisodeTask]] = {}
    for t in tasks:
        by_point.setdefault((t.planner, budget_label(t.budget), t.variant), []).append(t)
    chunks = []
    for group in by_point.values():
        size = chunk_size or chunk_size_for(group[0].budget)
        chunks.extend(group[i : i + size] for i in range(0, len(group), size))
    return chunks
