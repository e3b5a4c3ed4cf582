"""Published figures, stamped and checked: game digests, the registry of the docs' results, reruns.

A documented number is only worth what its command gives on the current code. This module makes
that checkable without playing an episode:

- a **game digest** (:func:`command_digest`) hashes what decides a command's episodes: each point's
  resolved arena and rules (presets and defaults applied, cosmetic keys such as the arena's name left
  out), the world computed from it (cells, paths, visibility, LPPO set, spawn and destination cells),
  every component (planner, belief filter, transport, predator) with its parameters as the plugin
  resolves them (its defaults and profiles included), the budget, the episode seeds, the first draws
  of every random stream of the first episode, and the golden digests the test suite records for the
  planner (tests/test_planners_golden.py: what a change to an algorithm must re-record). A changed
  rule default or parameter default changes it; a renamed arena, another output path, executor or
  worker count does not.
- the **registry** (``docs/results/registry.yaml``, :func:`load_registry`) lists every documented
  figure: its doc file and section, the commands that give it, its results file, the arenas the
  commands read (and how to make them), and the digest recorded when the figure was made.
- :func:`check` recomputes every current figure's digest and names each stale one with the doc
  section that shows it; :func:`rerun` replays one figure's commands (a sweep resumes from its file).

Each run of ``hexplan sweep`` also writes a :func:`stamp` into its ``run`` record: the command, the
hexplan version and commit, and the digest of what it played.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import gzip
import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.errors import HexplanError

#: Bumped when what the digest covers changes: every recorded digest is then stale, as it should be.
GAME_DIGEST_VERSION = 1

#: Arena keys left out of the arena's part of a digest: its name and description decide nothing, and
#: its ``plugins`` sections are in the digest as each component resolves them (defaults applied), so
#: that setting a parameter to its default is the same game.
LEFT_OUT_ARENA_KEYS = ("name", "description", "plugins")

#: The registry, relative to the repository root.
REGISTRY = Path("docs/results/registry.yaml")

#: The largest registry file read.
MAX_REGISTRY_BYTES = 1 << 20

#: The test file whose golden digests anchor each planner's behaviour (relative to the repository root).
GOLDEN_FILE = Path("tests/test_planners_golden.py")

STATUSES = ("current", "history", "pending")


class ReproduceError(HexplanError):
    """A registry or a recorded command that cannot be read or digested (exit 2)."""

    exit_code = 2


# --- what decides a game ----------------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """``value`` as JSON-able plain data, the same in every process (no addresses, no set order)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted(_plain(v) for v in value)
    if isinstance(value, enum.Enum):
        return _plain(value.value)
    if isinstance(value, np.ndarray):
        return _array_digest(value)
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return f"<{type(value).__module__}.{type(value).__qualname__}>"


def _array_digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()[:16]


def _hash(data: Any) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def world_fingerprint(world: Any) -> dict[str, Any]:
    """The arrays of a built world (and its scalar fields), each as a hash: what the world code computed."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(world):
        if f.name == "key":  # a hash of the arena, which the digest covers already
            continue
        value = getattr(world, f.name)
        if isinstance(value, np.ndarray):
            out[f.name] = _array_digest(value)
        elif isinstance(value, (bool, int, float, str)) or value is None:
            out[f.name] = value
    return out


def _component(kind: str, name: str, arena: Any) -> dict[str, Any]:
    from hexplan.arena.params import build_params
    from hexplan.plugins import registry

    component = registry().get(kind, name)
    params = build_params(component.params_type, arena.plugins.get(name), f"plugins.{name}", arena)
    return {"name": name, "params": _plain(params)}


def stream_fingerprint(ep_seed: int, draws: int = 4) -> dict[str, Any]:
    """The first raw draws of an episode's random streams: the world's (the transport seeds it from
    ``SeedSequence(ep_seed)``), the planner's and the belief filter's (:func:`hexplan.agent.component_rng`),
    and the first kernel stream a planner makes (:func:`hexplan.rng.stream`)."""
    from hexplan.agent import component_rng
    from hexplan.rng import stream

    world = np.random.default_rng(np.random.SeedSequence(int(ep_seed)))
    return {
        "world": world.bit_generator.random_raw(draws).tolist(),
        "planner": component_rng(ep_seed, 1).bit_generator.random_raw(draws).tolist(),
        "filter": component_rng(ep_seed, 2).bit_generator.random_raw(draws).tolist(),
        "kernel": stream(component_rng(ep_seed, 1)).tolist(),
    }


@dataclass(frozen=True)
class Point:
    """One planner × budget × variant of a command: what its episodes are played with."""

    arena_path: str
    overrides: tuple[tuple[str, str], ...]
    planner: str
    budget_branches: int | None
    budget_ms: float | None
    filter: str
    transport: str
    episode_seeds: tuple[int, ...]
    transport_options: tuple[tuple[str, Any], ...] = ()


class _Worlds:
    """Resolved arenas and built worlds, once per (file, overrides): a figure's points share them."""

    def __init__(self) -> None:
        self._arenas: dict[tuple, Any] = {}
        self._worlds: dict[str, dict[str, Any]] = {}

    def arena(self, path: str, overrides: tuple[tuple[str, str], ...]) -> Any:
        from hexplan.arena.load import load_arena, parse_overrides

        key = (str(Path(path).resolve()), overrides)
        if key not in self._arenas:
            self._arenas[key] = load_arena(path, parse_overrides(f"{k}={v}" for k, v in overrides))
        return self._arenas[key]

    def world(self, arena: Any) -> dict[str, Any]:
        from hexplan.world import build_world

        key = _hash(_plain(arena.to_dict()))
        if key not in self._worlds:
            self._worlds[key] = world_fingerprint(build_world(arena))
        return self._worlds[key]


def point_game(point: Point, worlds: _Worlds | None = None, anchors: dict[str, str] | None = None) -> dict[str, Any]:
    """Plain data of everything that decides ``point``'s episodes (see the module's docstring)."""
    worlds = worlds or _Worlds()
    arena = worlds.arena(point.arena_path, point.overrides)
    resolved = {k: v for k, v in _plain(arena.to_dict()).items() if k not in LEFT_OUT_ARENA_KEYS}
    seeds = point.episode_seeds
    return {
        "arena": resolved,
        "world": worlds.world(arena),
        "planner": _component("planner", point.planner, arena),
        "filter": _component("filter", point.filter, arena),
        "transport": {**_component("transport", point.transport, arena), "options": _plain(dict(point.transport_options))},
        "predator": _component("predator", arena.predator.plugin, arena),
        "budget": {"branches": point.budget_branches, "ms": point.budget_ms},
        "episodes": {"count": len(seeds), "seeds": _hash(list(seeds))},
        "streams": stream_fingerprint(seeds[0]) if seeds else None,
        "golden": anchors or {},
    }


def point_digest(point: Point, worlds: _Worlds | None = None, anchors: dict[str, str] | None = None) -> str:
    return _hash([GAME_DIGEST_VERSION, point_game(point, worlds, anchors)])


# --- golden anchors ---------------------------------------------------------------------------------


def golden_digests(root: Path) -> dict[str, str]:
    """The ``GOLDEN`` digests recorded in the repository's tests (read, never imported or played)."""
    from hexplan.io import read_regular_file

    path = root / GOLDEN_FILE
    try:
        text = read_regular_file(path, MAX_REGISTRY_BYTES, "golden digests").decode("utf-8")
    except (HexplanError, UnicodeDecodeError) as exc:
        raise ReproduceError(f"{path}: cannot read the golden digests the figures' digests include: {exc}") from None
    for node in ast.parse(text).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "GOLDEN" for t in node.targets):
            value = ast.literal_eval(node.value)
            if isinstance(value, dict):
                return {str(k): str(v) for k, v in value.items()}
    raise ReproduceError(f"{path}: no GOLDEN dictionary")


def planner_anchors(golden: dict[str, str], planner: str) -> dict[str, str]:
    """The golden cases of ``planner`` (named ``<planner>-...``); a planner without cases of its own
    (the shortest path, a plugin's) is anchored by all of them: they all play the predator and world."""
    own = {k: v for k, v in golden.items() if k.split("-", 1)[0] == planner}
    return own or dict(golden)


# --- commands ---------------------------------------------------------------------------------------


def _cli_params(argv: Sequence[str]) -> tuple[str, dict[str, Any]]:
    """``(command name, its parsed parameters)`` of a recorded ``hexplan ...`` command, parsed by the
    CLI's own parser (its defaults and callbacks applied), without running it."""
    import typer

    from hexplan.cli.app import _load_commands, app

    _load_commands()
    group = typer.main.get_command(app)
    args = list(argv)
    if args and args[0] == "hexplan":
        args = args[1:]
    if not args:
        raise ReproduceError("an empty command")
    name = args[0]
    command = group.get_command(group.context_class(group), name)
    if command is None or name not in ("run", "sweep"):
        raise ReproduceError(f"{shlex.join(argv)}: only 'hexplan run' and 'hexplan sweep' commands have a game digest")
    try:
        ctx = command.make_context(name, args[1:], resilient_parsing=False)
    except Exception as exc:  # the CLI's usage errors (its click may be typer's own)
        if not hasattr(exc, "format_message"):
            raise
        raise ReproduceError(f"{shlex.join(argv)}: {exc.format_message()}") from None
    # an option this module does not know may decide the episodes (a new seed range, say): refuse to
    # digest a command that sets one rather than give it a digest that ignores it
    defaults = {p.name: p.default for p in command.params}
    unknown = [k for k, v in ctx.params.items() if k not in KNOWN_PARAMS[name] and v != defaults.get(k) and v not in ((), [], None)]
    if unknown:
        raise ReproduceError(f"{shlex.join(argv)}: the game digest does not cover {', '.join(sorted(unknown))} "
                             "(hexplan/reproduce.py, KNOWN_PARAMS): teach it what they change")
    return name, dict(ctx.params)


#: The parameters of ``hexplan run`` and ``hexplan sweep`` the digest knows: those that decide the
#: episodes (read by :func:`command_points`) and those that do not (output, executor, display).
KNOWN_PARAMS = {
    "run": {"arena", "planner", "episodes", "seed", "first", "budget", "budget_ms", "belief", "transport", "connect", "listen",
            "transport_opts", "transport_opts_old", "sets", "as_json", "log", "quiet"},
    "sweep": {"arena", "planners", "budgets", "episodes", "seed", "variants", "sets", "filter_name", "transport", "common_seeds",
              "executor_name", "workers", "scheduler", "out", "chunk_size", "as_json", "quiet"},
}


def command_points(command: str, cwd: Path) -> list[Point]:
    """The points of a recorded ``hexplan run`` or ``hexplan sweep`` command, its paths taken from ``cwd``."""
    from hexplan.agent import episode_seed
    from hexplan.sweep import parse_sets, sweep_spec

    try:
        argv = shlex.split(command)
    except ValueError as exc:
        raise ReproduceError(f"{command}: {exc}") from None
    name, p = _cli_params(argv)

    def at(path: Any) -> str:
        path = Path(path)
        return str(path if path.is_absolute() else cwd / path)

    if name == "run":
        from hexplan.cli.commands.run import parse_options

        branches, ms = p["budget"], p["budget_ms"]
        if branches is None and ms is None:
            branches = 100
        first, n = int(p["first"]), int(p["episodes"])
        seeds = tuple(episode_seed(int(p["seed"]), i) for i in range(first, first + n))
        options = parse_options(list(p["transport_opts"]) + list(p["transport_opts_old"] or ()))
        for key in ("connect", "listen"):
            if p.get(key) is not None:
                options[key] = p[key]
        return [Point(at(p["arena"]), parse_sets(p["sets"]), p["planner"], branches, ms, p["belief"], p["transport"], seeds,
                      tuple(sorted(options.items())))]
    spec = sweep_spec(at(p["arena"]), p["planners"], p["budgets"], p["episodes"], p["seed"], p["variants"], p["sets"],
                      p["filter_name"], p["transport"], p["common_seeds"])
    return spec_points(spec)


def spec_points(spec: Any) -> list[Point]:
    """The points of a :class:`hexplan.sweep.SweepSpec`, with the episode seeds :func:`hexplan.sweep.plan` gives them."""
    from hexplan.agent import episode_seed
    from hexplan.sweep import budget_label, point_seed

    points = []
    for planner, budget, variant in spec.points:
        label = budget_label(budget)
        seed = point_seed(spec.seed, planner, label, "" if spec.common_seeds else variant.name)
        points.append(Point(spec.arena_path, spec.overrides + variant.arena_overrides, planner, budget.branches, budget.ms,
                            variant.filter or spec.filter, variant.transport or spec.transport,
                            tuple(episode_seed(seed, i) for i in range(spec.episodes))))
    return points


def digest_points(points: Sequence[Point], golden: dict[str, str] | None = None, worlds: _Worlds | None = None) -> str:
    """One digest of several points (a command's, a figure's), in their order."""
    worlds = worlds or _Worlds()
    return _hash([GAME_DIGEST_VERSION, [point_digest(pt, worlds, planner_anchors(golden, pt.planner) if golden else None)
                                        for pt in points]])


def command_digest(command: str, cwd: Path, golden: dict[str, str] | None = None, worlds: _Worlds | None = None) -> str:
    """The game digest of a recorded command (see the module's docstring)."""
    return digest_points(command_points(command, cwd), golden, worlds)


# --- stamps -----------------------------------------------------------------------------------------


def source_commit(where: Path | None = None) -> str | None:
    """The git commit of the hexplan source in use (``+dirty`` with uncommitted changes), or None
    outside a git checkout (an installed wheel)."""
    where = where or Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def source_golden() -> dict[str, str] | None:
    """The golden digests of the hexplan checkout in use, or None when it has no tests (an installed wheel)."""
    root = Path(__file__).resolve().parent.parent
    return golden_digests(root) if (root / GOLDEN_FILE).is_file() else None


def stamp(spec: Any, command: Sequence[str] | None = None) -> dict[str, Any]:
    """What a results file records of the code that wrote it: the command line, the sweep seed, the
    hexplan version and commit, and the game digest of ``spec`` (a :class:`hexplan.sweep.SweepSpec`).

    The digest is the one ``hexplan reproduce --check`` computes for the same command (golden anchors
    included) when hexplan runs from a checkout with its tests; ``golden`` says whether it did.
    """
    from hexplan import __version__

    argv = list(sys.argv if command is None else command)
    if argv and Path(argv[0]).name in ("hexplan", "__main__.py"):
        argv[0] = "hexplan"
    golden = source_golden()
    out = {"command": shlex.join(argv), "seed": spec.seed, "hexplan": __version__, "commit": source_commit(),
           "digest_version": GAME_DIGEST_VERSION, "digest": None, "golden": golden is not None}
    try:
        out["digest"] = digest_points(spec_points(spec), golden)
    except HexplanError as exc:  # a planner the registry does not know (a stand-in runner's): no digest, said why
        out["digest_error"] = str(exc).splitlines()[0]
    return out


# --- the registry -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Figure:
    """A documented figure or table: where it is shown, the commands that give it, its digest.

    ``status``: ``current`` (its digest must match the code's), ``history`` (kept as history of
    ``commit``: not checked against the code, its doc section must say so), ``pending`` (being
    regenerated elsewhere; listed, not checked, until stamped).
    """

    name: str
    doc: str
    section: str
    commands: tuple[str, ...]
    results: tuple[str, ...] = ()
    digest: str | None = None
    status: str = "current"
    commit: str | None = None
    seeds: str = ""
    note: str = ""
    digestible: bool = True


@dataclass(frozen=True)
class ArenaRecipe:
    """How a figure's arena file is made: a file in the repository, or a ``hexplan`` command that writes
    it (``{reference}`` stands for the lab's reference data folder, ``{out}`` for the file)."""

    name: str
    path: str | None = None
    command: str | None = None


@dataclass
class Registry:
    root: Path
    path: Path
    arenas: dict[str, ArenaRecipe]
    figures: list[Figure]

    def get(self, name: str) -> Figure:
        for f in self.figures:
            if f.name == name:
                return f
        from hexplan.errors import did_you_mean

        raise ReproduceError(f"no figure {name!r} in {self.path}{did_you_mean(name, [f.name for f in self.figures])}")


def repository_root(start: Path | None = None) -> Path:
    """The nearest folder at or above ``start`` (default: the current one) that holds the registry, else
    the checkout hexplan runs from (an editable install)."""
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents, Path(__file__).resolve().parent.parent):
        if (folder / REGISTRY).is_file():
            return folder
    raise ReproduceError(f"no {REGISTRY} here or in any folder above {here}: run from a hexplan checkout, or give --registry")


def load_registry(path: Path | None = None) -> Registry:
    """The registry at ``path`` (default: the repository's), checked: every problem named at once."""
    import yaml

    from hexplan.io import read_regular_file

    path = Path(path) if path else repository_root() / REGISTRY
    root = path.resolve().parent.parent.parent if path.resolve().parent.parent.name == "docs" else path.resolve().parent
    try:
        data = yaml.safe_load(read_regular_file(path, MAX_REGISTRY_BYTES, "registry").decode("utf-8"))
    except HexplanError as exc:
        raise ReproduceError(str(exc)) from None
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ReproduceError(f"{path}: not a YAML registry: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("figures"), dict):
        raise ReproduceError(f"{path}: a registry is a mapping with 'figures' (name: entry)")
    problems: list[str] = []
    arenas = {}
    for name, entry in (data.get("arenas") or {}).items():
        if not isinstance(entry, dict) or not (entry.get("path") or entry.get("command")):
            problems.append(f"arenas.{name}: give 'path' (a file in the repository) or 'command' (how to make it)")
            continue
        arenas[str(name)] = ArenaRecipe(str(name), entry.get("path"), entry.get("command"))
    known = {f.name for f in dataclasses.fields(Figure)} - {"name"}
    figures = []
    for name, entry in data["figures"].items():
        where = f"figures.{name}"
        if not isinstance(entry, dict):
            problems.append(f"{where}: an entry is a mapping")
            continue
        unknown = sorted(set(entry) - known)
        if unknown:
            problems.append(f"{where}: unknown key(s) {', '.join(unknown)}")
        for key in ("doc", "section", "commands"):
            if not entry.get(key):
                problems.append(f"{where}: '{key}' is required")
        status = entry.get("status", "current")
        if status not in STATUSES:
            problems.append(f"{where}: status must be one of {', '.join(STATUSES)}, not {status!r}")
        if status == "history" and not entry.get("commit"):
            problems.append(f"{where}: a history figure names the commit it was made at ('commit')")
        commands = entry.get("commands") or ()
        commands = (commands,) if isinstance(commands, str) else tuple(str(c) for c in commands)
        results = entry.get("results") or ()
        results = (results,) if isinstance(results, str) else tuple(str(r) for r in results)
        try:
            figures.append(Figure(str(name), str(entry.get("doc", "")), str(entry.get("section", "")), commands, results,
                                  None if entry.get("digest") is None else str(entry["digest"]), status,
                                  None if entry.get("commit") is None else str(entry["commit"]), str(entry.get("seeds", "")),
                                  str(entry.get("note", "")), bool(entry.get("digestible", True))))
        except TypeError as exc:
            problems.append(f"{where}: {exc}")
    if problems:
        raise ReproduceError("\n".join(f"{path}: {p}" for p in problems))
    return Registry(root, path, arenas, figures)


# --- arenas the commands read ----------------------------------------------------------------------


def reference_folder(root: Path) -> Path | None:
    """The lab's reference data (``HEXPLAN_REFERENCE``, else ``shared/reference`` in a folder above the repository)."""
    env = os.environ.get("HEXPLAN_REFERENCE")
    if env:
        return Path(env) if Path(env).is_dir() else None
    for folder in (root, *root.parents):
        candidate = folder / "shared" / "reference"
        if candidate.is_dir():
            return candidate
    return None


def _run_cli(argv: list[str]) -> int:
    from hexplan.cli.app import main

    return main(argv)


def prepare_arenas(registry: Registry, names: set[str], into: Path) -> dict[str, Path]:
    """Each arena of ``names`` as a file: a repository file where it is, an import command's output in ``into``
    when ``into`` lacks it."""
    out = {}
    for name in sorted(names):
        recipe = registry.arenas.get(name)
        if recipe is None:
            continue  # a path the commands give themselves (arenas/paper.yaml): read from the repository
        if recipe.path:
            out[name] = registry.root / recipe.path
            continue
        target = into / name
        if not target.is_file():
            reference = reference_folder(registry.root)
            if "{reference}" in recipe.command and reference is None:
                raise ReproduceError(f"arena {name}: its command needs the lab's reference data ({recipe.command}); "
                                     "set HEXPLAN_REFERENCE to the folder holding cellworld_data")
            argv = shlex.split(recipe.command.format(reference=reference, out=target))
            status = _run_cli(argv[1:] if argv[0] == "hexplan" else argv)
            if status != 0 or not target.is_file():
                raise ReproduceError(f"arena {name}: {recipe.command} failed (exit {status})")
        out[name] = target
    return out


def _arena_of(command: str) -> str | None:
    try:
        argv = shlex.split(command)
    except ValueError:
        return None
    if argv and argv[0] == "hexplan":
        argv = argv[1:]
    return argv[1] if len(argv) > 1 and argv[0] in ("run", "sweep") else None


# --- check ------------------------------------------------------------------------------------------


@dataclass
class Checked:
    figure: Figure
    state: str  # ok, stale, unstamped, history, pending, undigested, problem
    digest: str | None = None
    problems: list[str] = field(default_factory=list)


def command_digests(figure: Figure, workdir: Path, golden: dict[str, str], worlds: _Worlds | None = None) -> list[str]:
    """The digest of each of ``figure``'s commands under the current code (their arenas read from ``workdir``)."""
    worlds = worlds or _Worlds()
    return [command_digest(c, workdir, golden, worlds) for c in figure.commands]


def combine(digests: Sequence[str]) -> str:
    """A figure's digest: of its commands' digests, in order."""
    return _hash([GAME_DIGEST_VERSION, list(digests)])


def figure_digest(registry: Registry, figure: Figure, workdir: Path, golden: dict[str, str], worlds: _Worlds | None = None) -> str:
    """The digest of ``figure`` under the current code: of its commands' digests (:func:`combine`)."""
    return combine(command_digests(figure, workdir, golden, worlds))


def _section_text(root: Path, doc: str, section: str) -> str | None:
    """The text of the Markdown section titled ``section`` in ``doc`` (up to the next heading of its level)."""
    path = root / doc
    if not path.is_file():
        return None
    lines = path.read_text(encoding="utf-8").splitlines()
    headings, fenced = [], False
    for i, line in enumerate(lines):
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced  # a '#' inside a code block is a shell comment, not a heading
        elif not fenced and line.startswith("#"):
            stripped = line.lstrip("#")
            headings.append((i, len(line) - len(stripped), stripped.strip()))
    for n, (i, level, title) in enumerate(headings):
        if title == section:
            end = next((j for j, lv, _ in headings[n + 1:] if lv <= level), len(lines))
            return "\n".join(lines[i:end])
    return None


def check(registry: Registry) -> list[Checked]:
    """Every figure of ``registry`` against the current code: digests recomputed, no episode played.

    A current figure is stale when its digest differs from the one recorded; its doc section must also
    show that digest (the stamp line under the table). A history figure's section must say it is history.
    """
    golden = golden_digests(registry.root)
    worlds = _Worlds()
    out = []
    with tempfile.TemporaryDirectory(prefix="hexplan-reproduce-") as tmp:
        work = Path(tmp)
        prepare_workdir(registry, [f for f in registry.figures if f.status == "current" and f.digestible], work)
        for figure in registry.figures:
            out.append(_check_one(registry, figure, work, golden, worlds))
    return out


def prepare_workdir(registry: Registry, figures: Sequence[Figure], work: Path) -> None:
    """Every arena the commands of ``figures`` read, as a file in ``work`` (where the commands' relative
    paths are then taken from): made by the registry's recipe, or copied from the repository."""
    needed = {a for f in figures for c in f.commands if (a := _arena_of(c))}
    made = prepare_arenas(registry, needed & set(registry.arenas), work)
    for name in needed:
        source = made.get(name, registry.root / name)
        target = work / name
        if source.is_file() and source.resolve() != target.resolve():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)


def stamp_figure(registry: Registry, name: str) -> str:
    """Record figure ``name``'s digest under today's code, without rerunning it (after its numbers were
    regenerated some other way, or when a change is known not to touch them); returns the digest."""
    figure = registry.get(name)
    with tempfile.TemporaryDirectory(prefix="hexplan-reproduce-") as tmp:
        prepare_workdir(registry, [figure], Path(tmp))
        digest = figure_digest(registry, figure, Path(tmp), golden_digests(registry.root))
    write_digest(registry, name, digest)
    return digest


def _check_one(registry: Registry, figure: Figure, work: Path, golden: dict[str, str], worlds: _Worlds) -> Checked:
    text = _section_text(registry.root, figure.doc, figure.section)
    problems = []
    if text is None:
        problems.append(f"{figure.doc} has no section titled {figure.section!r}")
    for r in figure.results:
        if not (registry.root / r).is_file():
            problems.append(f"results file {r} is missing")
    if figure.status == "history":
        if text is not None and not ("history" in text.lower() and str(figure.commit) in text):
            problems.append(f"the section does not mark its numbers as history of commit {figure.commit}")
        return Checked(figure, "problem" if problems else "history", None, problems)
    if figure.status == "pending":
        return Checked(figure, "problem" if problems else "pending", None, problems)
    if not figure.digestible:
        return Checked(figure, "problem" if problems else "undigested", None, problems)
    try:
        commands = command_digests(figure, work, golden, worlds)
    except HexplanError as exc:
        return Checked(figure, "problem", None, problems + [str(exc).splitlines()[0]])
    digest = combine(commands)
    if figure.digest is None:
        return Checked(figure, "unstamped", digest, problems)
    if digest != figure.digest:
        return Checked(figure, "stale", digest, problems)
    if text is not None and figure.digest not in text:
        problems.append(f"the section does not show the figure's digest {figure.digest} (its stamp line)")
    stamped = results_stamps(registry.root, figure)
    for command, d in zip(figure.commands, commands):
        if d not in stamped:
            problems.append(f"no results file of the figure is stamped with its command's digest {d}: {command}")
    return Checked(figure, "problem" if problems else "ok", digest, problems)


def results_stamps(root: Path, figure: Figure) -> set[str]:
    """The game digests the figure's results files were stamped with: a sweep's ``run`` records, the
    ``runs`` of a results file that :func:`rerun` writes for ``hexplan run`` commands."""
    from hexplan.io import read_regular_file
    from hexplan.sweep import read_results

    out: set[str] = set()
    for r in figure.results:
        path = root / r
        if not path.is_file():
            continue
        if r.endswith((".jsonl", ".jsonl.gz")):
            try:
                runs = read_results(path)[1]
            except HexplanError:
                continue
            out.update(str(run["stamp"]["digest"]) for run in runs if isinstance(run.get("stamp"), dict) and run["stamp"].get("digest"))
        elif r.endswith(".json"):
            try:
                data = json.loads(read_regular_file(path, MAX_REGISTRY_BYTES * 64, "results file"))
            except (HexplanError, ValueError):
                continue
            if isinstance(data, dict):
                out.update(str(run["stamp"]["digest"]) for run in data.get("runs") or () if isinstance(run, dict)
                           and isinstance(run.get("stamp"), dict) and run["stamp"].get("digest"))
    return out


#: The states :func:`check` counts as failures.
FAILING = ("stale", "unstamped", "problem")


# --- rerun and stamp --------------------------------------------------------------------------------


def write_digest(registry: Registry, name: str, digest: str) -> None:
    """Record ``digest`` as figure ``name``'s (status current) in the registry file, leaving the rest of
    the file as it was (comments included)."""
    text = registry.path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if line.rstrip() == f"  {name}:"), None)
    if start is None:
        raise ReproduceError(f"{registry.path}: cannot find the entry '  {name}:' to stamp")
    end = next((j for j in range(start + 1, len(lines)) if lines[j].startswith("  ") and not lines[j].startswith("    ")
                or (lines[j].strip() and not lines[j].startswith(" "))), len(lines))
    body = lines[start + 1:end]
    body = [line for line in body if not line.lstrip().startswith(("digest:", "status:"))]
    body.insert(0, f"    status: current\n")
    body.insert(1, f"    digest: {digest}\n")
    registry.path.write_text("".join(lines[:start + 1] + body + lines[end:]), encoding="utf-8")


def _out_of(command: str) -> Path | None:
    argv = shlex.split(command)
    for i, a in enumerate(argv):
        if a in ("-o", "--out") and i + 1 < len(argv):
            return Path(argv[i + 1])
        if a.startswith("--out="):
            return Path(a.split("=", 1)[1])
    return None


def rerun(registry: Registry, name: str, workdir: Path, executor: str | None = None, workers: int | None = None,
          echo: Any = print) -> str:
    """Replay figure ``name``'s commands in ``workdir`` (its arenas made there first), then record its digest.

    A sweep resumes from its results file (a gzipped one is unpacked first and packed again after); a
    results file that holds another game (stamped with a digest none of today's commands has, or
    unstamped while the figure is stale or not current: history, pending) is moved aside to
    ``FILE.stale``, since resuming it would mix two games. A current figure never stamped (just
    registered) resumes its file as it is. ``hexplan run`` commands are played whole, their ``--json`` summaries written, stamped, to
    the figure's ``.json`` results file. ``executor`` and ``workers`` replace the sweeps' own.
    Returns the figure's new digest.
    """
    figure = registry.get(name)
    if not figure.digestible:
        raise ReproduceError(f"{name}: its commands are not hexplan run/sweep commands; run them by hand: "
                             + "; ".join(figure.commands))
    golden = golden_digests(registry.root)
    prepare_workdir(registry, [figure], workdir)
    digests = command_digests(figure, workdir, golden)
    digest = combine(digests)
    outs = list(dict.fromkeys(o for c in figure.commands if (o := _out_of(c)) is not None))
    for out in outs:
        _unpack_results(workdir / out, _packed(registry, figure, out), set(digests),
                        stale=figure.status != "current" or (figure.digest is not None and figure.digest != digest), echo=echo)
    summaries = []
    for command, command_digest_ in zip(figure.commands, digests):
        argv = shlex.split(command)
        argv = argv[1:] if argv[0] == "hexplan" else argv
        if argv[0] == "sweep":
            argv = _with_option(argv, ("-x", "--executor"), executor)
            argv = _with_option(argv, ("-w", "--workers"), None if workers is None else str(workers))
        elif "--json" not in argv:
            argv = argv + ["--json"]
        echo(f"$ hexplan {shlex.join(argv)}")
        status, printed = _run_in(workdir, argv, capture=argv[0] == "run")
        if status != 0:
            raise ReproduceError(f"{name}: 'hexplan {shlex.join(argv)}' exited with {status}; rerun to resume")
        if argv[0] == "run":
            summaries.append({"stamp": {**_code_stamp(), "command": command, "digest": command_digest_, "golden": True},
                              "result": json.loads(printed)})
    for out in outs:  # the results as the repository keeps them (packed)
        packed = _packed(registry, figure, out)
        if packed is not None and (workdir / out).is_file():
            with open(workdir / out, "rb") as src, gzip.open(packed, "wb") as dst:
                shutil.copyfileobj(src, dst)
    if summaries:
        target = next((r for r in figure.results if r.endswith(".json")), None)
        if target is None:
            raise ReproduceError(f"{name}: its hexplan run commands need a .json results file in the registry ('results')")
        (registry.root / target).write_text(json.dumps({"figure": name, "runs": summaries}, indent=1) + "\n", encoding="utf-8")
    write_digest(registry, name, digest)
    return digest


def _code_stamp() -> dict[str, Any]:
    from hexplan import __version__

    return {"hexplan": __version__, "commit": source_commit(), "digest_version": GAME_DIGEST_VERSION}


def _run_in(workdir: Path, argv: list[str], capture: bool) -> tuple[int, str]:
    """``hexplan ARGV`` in this process, in ``workdir`` (``sys.argv`` set to it: a sweep stamps its own
    command), its standard output captured when asked."""
    import contextlib
    import io

    cwd, saved_argv = Path.cwd(), sys.argv
    buffer = io.StringIO()
    try:
        os.chdir(workdir)
        sys.argv = ["hexplan", *argv]
        with contextlib.redirect_stdout(buffer) if capture else contextlib.nullcontext():
            status = _run_cli(argv)
    finally:
        os.chdir(cwd)
        sys.argv = saved_argv
    return status, buffer.getvalue()


def _packed(registry: Registry, figure: Figure, out: Path) -> Path | None:
    return next((registry.root / r for r in figure.results if r.endswith(".gz") and Path(r[:-3]).name == out.name), None)


def _unpack_results(out: Path, packed: Path | None, current: set[str], stale: bool, echo: Any) -> None:
    from hexplan.sweep import read_results

    if not out.is_file() and packed is not None and packed.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        with gzip.open(packed, "rb") as src, open(out, "wb") as dst:
            shutil.copyfileobj(src, dst)
    if not out.is_file():
        return
    _, runs, episodes = read_results(out)
    stamps = [r.get("stamp") for r in runs]
    foreign = {s.get("digest") for s in stamps if isinstance(s, dict)} - current
    unstamped = any(not isinstance(s, dict) for s in stamps)
    if episodes and (foreign or (unstamped and stale)):
        aside = out.with_name(out.name + ".stale")
        out.replace(aside)
        echo(f"{out} holds another game ({', '.join(sorted(map(str, foreign))) or 'unstamped'}): moved to {aside}")


def _with_option(argv: list[str], names: tuple[str, ...], value: str | None) -> list[str]:
    if value is None:
        return argv
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in names:
            skip = True
            continue
        if any(a.startswith(n + "=") for n in names if n.startswith("--")):
            continue
        out.append(a)
    return out + [names[-1], value]


def iter_report(results: Sequence[Checked]) -> Iterator[str]:
    """The check's lines: every figure not ok, with its doc section, then a count."""
    for c in results:
        f = c.figure
        where = f"{f.doc} § {f.section}"
        if c.state == "stale":
            yield f"STALE      {f.name}: {where}: digest {c.digest}, recorded {f.digest} (rerun: hexplan reproduce {f.name})"
        elif c.state == "unstamped":
            yield f"UNSTAMPED  {f.name}: {where}: no digest recorded (today's {c.digest}; hexplan reproduce {f.name} --stamp once regenerated)"
        elif c.state == "problem":
            for p in c.problems:
                yield f"PROBLEM    {f.name}: {where}: {p}"
        elif c.state == "pending":
            yield f"pending    {f.name}: {where}: {f.note or 'being regenerated'}"
        elif c.state == "history":
            yield f"history    {f.name}: {where}: numbers of commit {f.commit}"
        elif c.state == "undigested":
            yield f"undigested {f.name}: {where}: {f.note or 'not a run/sweep command'}"
        elif c.state == "ok":
            yield f"ok         {f.name}: {where}"
    bad = sum(c.state in FAILING for c in results)
    yield (f"{len(results)} figures: {sum(c.state == 'ok' for c in results)} current, {bad} failing, "
           f"{sum(c.state == 'history' for c in results)} history, {sum(c.state == 'pending' for c in results)} pending, "
           f"{sum(c.state == 'undigested' for c in results)} without a digest")
