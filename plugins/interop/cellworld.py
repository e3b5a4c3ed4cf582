"""Interop with the MacIver lab's ``cellworld`` data store: ``hexplan import cellworld`` and ``export cellworld``.

A cellworld_data checkout holds, for its 331-cell hexagonal layout (configuration ``hexagonal``), one
occlusion set per world (``cell_group/hexagonal.<W>.occlusions``) and, for some worlds, what the lab
precomputed from it: visibility and TLPPO options graphs, shortest paths, LPPO cells, predator
destinations and spawn cells. All files are compact JSON without a file extension.

Importing writes an arena file carrying the lab's rules (its tile geometry, its tie rule for shortest
paths, depth-1 truncated centrality with absolute derivative products, the top 33 plus start and goal,
its options and spawn rules, and ``rules: cellworld-2022``), so that exporting the arena again
reproduces the lab's files. Exporting writes the same files, under the same names, for any arena.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.errors import HexplanError, InputError, did_you_mean
from hexplan.grid import NEIGHBOUR_OFFSETS, HexGrid
from hexplan.io import open_for_writing, read_regular_file
from hexplan.world.model import World

#: The lab's configuration name for the radius-10 layout; other radii get ``hexplan_r<R>``.
LAB_CONFIGURATION = "hexagonal"
#: The lab's metric arena: 2.34 m across its canonical space of 2R + 4/3 = 21.333 spacings.
LAB_SPACING_M = 2.34 * 0.046875
#: What the lab's precomputed files were made with (see the reference README): the importer's rules.
LAB_RULES: dict[str, dict[str, Any]] = {
    "visibility": {"tiles": "lab", "touch": "blocks", "tile_scale": 1.0},
    "paths": {"tie": "euclidean"},
    "lppo": {"centrality": "truncated", "depth": 1, "product": "absolute", "select": "top-k", "k": 33,
             "endpoints": True, "options": "unblocked", "zero_products": "keep"},
    "predator": {"spawn": {"rule": "cellworld", "min_distance": 0.5}},
}


class CellworldError(HexplanError):
    """A cellworld_data folder or world that cannot be read (exit status 2)."""

    exit_code = 2


#: The largest cellworld file read (docs/cli.md, "Input limits"): the lab's biggest, a world's
#: ``paths/*.astar``, is a few MB; a file linked to ``/dev/zero`` or grown without bound is refused.
MAX_CELLWORLD_FILE_BYTES = 64 * 1024 * 1024

#: A world name as the lab writes them (``21_05``): it becomes part of file names and of the arena's name.
WORLD_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")


def _read_json(path: Path) -> Any:
    try:
        data = read_regular_file(path, MAX_CELLWORLD_FILE_BYTES, "cellworld file")
    except InputError as exc:
        if not path.exists() and not path.is_symlink():
            raise CellworldError(f"{path}: no such file") from None
        raise CellworldError(str(exc)) from None
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise CellworldError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise CellworldError(f"{path}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
    except RecursionError:
        raise CellworldError(f"{path}: not a cellworld file: nested too deeply") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise CellworldError(f"{path}: not a cellworld file: {exc}") from None


def _shape_error(path: Path, where: str, expected: str) -> CellworldError:
    return CellworldError(f"{path}: {where}: expected {expected}")


def _cell_ids(path: Path, data: Any, size: int) -> list[int]:
    """``data`` as a list of cell ids ``0..size-1``, else a :class:`CellworldError` naming the first bad item."""
    if not isinstance(data, list):
        raise _shape_error(path, "(the whole file)", f"a list of cell ids 0..{size - 1}")
    for i, v in enumerate(data):
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < size:
            raise _shape_error(path, f"[{i}]", f"a cell id 0..{size - 1}, got {_short(v)}")
    return data


def _point(path: Path, data: Any, where: str) -> tuple[float, float]:
    """``{"x": number, "y": number}`` with finite numbers, else a :class:`CellworldError` at ``where``."""
    if not isinstance(data, dict):
        raise _shape_error(path, where, f'{{"x": number, "y": number}}, got {_short(data)}')
    out = []
    for axis in ("x", "y"):
        v = data.get(axis)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _shape_error(path, f"{where}.{axis}", f"a finite number, got {_short(v)}")
        out.append(float(v))
    return out[0], out[1]


def _short(value: Any) -> str:
    text = repr(value) if isinstance(value, float) else json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_world_name(name: str, flag: str) -> str:
    """``name`` if it is a world name (letters, digits, ``_ . -``, no ``..``): it is used in file names."""
    if not WORLD_NAME.fullmatch(name) or ".." in name:
        raise CellworldError(f"{flag} {name!r}: a world name is 1-100 letters, digits, '_', '.' or '-' "
                             "(no path separators, no '..')")
    return name


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open_for_writing(path) as f:
        f.write(json.dumps(data, separators=(",", ":")) + "\n")


def configuration_name(radius: int) -> str:
    """The cellworld configuration name of a layout of hex-radius ``radius``."""
    return LAB_CONFIGURATION if radius == 10 else f"hexplan_r{radius}"


def available_worlds(folder: Path, configuration: str = LAB_CONFIGURATION) -> list[str]:
    """World names that have an occlusion set in the cellworld_data checkout ``folder``."""
    prefix = f"{configuration}."
    return sorted(p.name[len(prefix):-len(".occlusions")] for p in (folder / "cell_group").glob(f"{prefix}*.occlusions"))


def check_layout(folder: Path) -> HexGrid:
    """The grid of the checkout's ``hexagonal`` configuration, checked cell by cell against hexplan's."""
    config = _read_json(folder / "world_configuration" / LAB_CONFIGURATION)
    grid = HexGrid(10)
    try:
        coords = [(int(c["x"]), int(c["y"])) for c in config["cell_coordinates"]]
        pattern = [(int(c["x"]), int(c["y"])) for c in config["connection_pattern"]]
    except (KeyError, TypeError, ValueError, OverflowError):
        raise CellworldError(f"{folder / 'world_configuration' / LAB_CONFIGURATION}: not a cellworld world configuration") from None
    if coords != [tuple(map(int, c)) for c in grid.coordinates] or pattern != list(NEIGHBOUR_OFFSETS):
        raise CellworldError(f"{folder}: its '{LAB_CONFIGURATION}' configuration is not the 331-cell layout hexplan knows")
    return grid


def read_occlusions(folder: Path, world: str, size: int = 331) -> list[int]:
    """The occluded cell ids of ``world`` in the checkout ``folder`` (sorted, checked to be cell ids)."""
    path = folder / "cell_group" / f"{LAB_CONFIGURATION}.{world}.occlusions"
    if not path.exists():
        names = available_worlds(folder)
        if not names:
            raise CellworldError(f"{folder}: not a cellworld_data checkout (no cell_group/{LAB_CONFIGURATION}.*.occlusions)")
        raise CellworldError(f"--world {world!r}: no such world in {folder}{did_you_mean(world, names)}; {len(names)} worlds, e.g. {', '.join(names[:5])}")
    return sorted(set(_cell_ids(path, _read_json(path), size)))


def lab_spacing(folder: Path) -> float:
    """Neighbour spacing in metres of the checkout's metric layout (``hexagonal.mice``), else the lab's."""
    path = folder / "world_implementation" / f"{LAB_CONFIGURATION}.mice"
    if not path.exists():
        return LAB_SPACING_M
    data = _read_json(path)
    locs = data.get("cell_locations") if isinstance(data, dict) else None
    if not isinstance(locs, list) or len(locs) < 5:
        raise _shape_error(path, "cell_locations", "a list of the 331 cells' {x, y} locations")
    # cells 0 (-20, 0) and 4 (-18, 0) are east-west neighbours
    (x0, y0), (x4, y4) = _point(path, locs[0], "cell_locations[0]"), _point(path, locs[4], "cell_locations[4]")
    spacing = float(round(math.hypot(x4 - x0, y4 - y0), 10))
    if not (math.isfinite(spacing) and 0 < spacing <= MAX_SPACING_M):
        raise CellworldError(f"{path}: cell_locations[0], [4]: neighbours {spacing:g} m apart; expected a spacing "
                             f"in (0, {MAX_SPACING_M:g}] m")
    return spacing


#: The widest cell spacing an imported layout may have: a hundred metres between neighbours is no lab arena.
MAX_SPACING_M = 100.0


def arena_yaml(world: str, obstacles: list[int], spacing: float, source: str, lppo: dict[str, Any] | None = None,
               notes: list[str] = ()) -> str:
    """The text of an arena file for the lab's world ``world``, with the lab's rules spelled out.

    ``lppo`` replaces the lab's LPPO rule (see :func:`imported_world`); ``notes`` become header comments:
    they say what the import checked, and nothing it did not.
    """
    def flow(mapping: dict[str, Any]) -> str:
        parts = []
        for key, value in mapping.items():
            if isinstance(value, dict):
                parts.append(f"{key}: {flow(value)}")
            elif isinstance(value, bool):
                parts.append(f"{key}: {'true' if value else 'false'}")
            else:
                parts.append(f"{key}: {value}")
        return "{" + ", ".join(parts) + "}"

    lines = [
        f"# The MacIver lab's cellworld world {world}, imported by `hexplan import cellworld` from {_one_line(source)}.",
        "# The rules below are the lab's 2022 rules as its code states them (the reference README).",
        *(f"# {note}" for note in notes),
        f"name: cellworld-{world}",
        f"description: cellworld world {world} ({len(obstacles)} occluded cells), with the lab's 2022 rules",
        "rules: cellworld-2022",
        f"layout: {{radius: 10, spacing: {spacing!r}}}",
        "start: 0",
        "goal: 330",
        f"obstacles: [{', '.join(str(i) for i in obstacles)}]",
        "# tiles rotated by 0.5236 degrees, as the lab's C++ draws them (30 degrees converted to radians twice)",
        f"visibility: {flow(LAB_RULES['visibility'])}",
        "# ties between equally short next hops: the neighbour nearest the destination in straight line",
        f"paths: {flow(LAB_RULES['paths'])}",
        "# centrality: one step of the lab's power iteration (free-neighbour counts), |derivatives|,",
        "# distinct product values downward until 33 cells, plus start and goal",
        f"lppo: {flow(lppo or LAB_RULES['lppo'])}",
        "# spawn: free cells with 6 free neighbours (the lab's predator_destinations) farther than 0.5",
        "# canonical units from the start and hidden from it (the lab's spawn_locations_old)",
        f"predator: {flow(LAB_RULES['predator'])}",
    ]
    return "\n".join(lines) + "\n"


def _one_line(text: str) -> str:
    """``text`` with control characters (a newline in a folder name) escaped: it goes into a comment."""
    return re.sub(r"[\x00-\x1f\x7f]", lambda m: f"\\x{ord(m.group()):02x}", text)


def import_world(folder: Path, world: str) -> str:
    """The arena file text of ``world`` from the cellworld_data checkout ``folder``."""
    return imported_world(folder, world)[0]


def imported_world(folder: Path, world: str) -> tuple[str, list[str]]:
    """The arena file text of ``world``, and warnings about what it does not reproduce.

    The LPPO rule is checked against the world's stored ``lppo`` file when there is one: a world the
    lab's rule does not reproduce (20_05, 10_10, 00_00 among them) gets a warning and a header note
    saying so. When the lab's rule keeps ties at a product of 0 until every free cell is an LPPO (an
    open world: 00_00), the import writes ``zero_products: skip`` instead, and says so.
    """
    import tempfile

    from hexplan.arena import load_arena
    from hexplan.world import build_world

    folder = Path(folder)
    check_world_name(world, "--world")
    if not folder.is_dir():
        raise CellworldError(f"{folder}: no such folder")
    grid = check_layout(folder)
    obstacles = read_occlusions(folder, world, grid.size)
    for endpoint, label in ((grid.start, "start"), (grid.goal, "goal")):
        if endpoint in obstacles:
            raise CellworldError(f"world {world}: its {label} cell {endpoint} is occluded")
    spacing = lab_spacing(folder)
    lppo = dict(LAB_RULES["lppo"])
    warnings: list[str] = []
    notes: list[str] = []

    def lppo_of(rule: dict[str, Any]) -> np.ndarray:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "world.yaml"
            path.write_text(arena_yaml(world, obstacles, spacing, str(folder), rule))
            return build_world(load_arena(path, components=False), cache=False).lppo

    cells = lppo_of(lppo)
    free = grid.size - len(obstacles)
    if len(cells) >= free:
        lppo["zero_products"] = "skip"
        cells = lppo_of(lppo)
        message = (f"the lab's LPPO rule selects all {free} free cells of {world} (most products tie at 0); "
                   f"the arena skips the zero products instead (lppo.zero_products: skip): {len(cells)} LPPOs")
        warnings.append(message)
        notes.append(message)
    stored_path = folder / "cell_group" / f"{LAB_CONFIGURATION}.{world}.lppo"
    if stored_path.is_file():
        stored = sorted(_cell_ids(stored_path, _read_json(stored_path), grid.size))
        ours = cells.tolist()
        if ours == stored:
            notes.append(f"Checked at import: these rules give the stored {stored_path.name} ({len(stored)} cells).")
        else:
            common = len(set(ours) & set(stored))
            message = (f"the LPPO rule written does not reproduce the stored {stored_path.name}: {len(ours)} cells against "
                       f"{len(stored)}, {common} in common")
            warnings.append(message)
            notes.append(f"Checked at import: {message}.")
    else:
        notes.append(f"The lab stores no LPPO file for {world}: nothing was checked against one.")
    notes.append("The lab's 2022 simulations computed their LPPO set in memory with depth 3 (rules: cellworld-2022);"
                 " this file keeps the stored files' rule so that export reproduces them: --set lppo.depth=3 plays as"
                 " those simulations did.")
    return arena_yaml(world, obstacles, spacing, str(folder), lppo, notes), warnings


# -- export ---------------------------------------------------------------------------------------------


def astar_table(world: World) -> dict[str, list]:
    """The lab's ``paths/<config>.<W>.astar``: ``moves`` (offset of the next hop) and ``steps`` (hops),
    indexed ``src * N + dst``; an unreachable destination has move (0, 0) and steps -1."""
    coords = world.grid.coordinates
    hop = world.next_hop.astype(np.int64)
    n = world.size
    src = np.repeat(np.arange(n), n)
    nxt = hop.reshape(-1)
    ok = nxt >= 0
    delta = np.zeros((n * n, 2), dtype=np.int64)
    delta[ok] = coords[nxt[ok]] - coords[src[ok]]
    moves = [{"x": int(x), "y": int(y)} for x, y in delta.tolist()]
    return {"moves": moves, "steps": world.distance.astype(np.int64).reshape(-1).tolist()}


def _rows(ptr: np.ndarray, idx: np.ndarray) -> list[list[int]]:
    return [idx[ptr[i]:ptr[i + 1]].tolist() for i in range(len(ptr) - 1)]


def world_implementation(grid: HexGrid, metric: bool) -> dict[str, Any]:
    """The lab's ``world_implementation`` of the layout: canonical units or metres (``metric``)."""
    spacing = 3.0 / (6 * grid.radius + 4)
    locs = grid.canonical_positions
    size, centre = 1.0, (0.5, 0.5)
    if metric:
        size = grid.spacing / spacing  # the canonical space is 2R + 4/3 spacings across
        locs = (locs - 0.5) * size
        centre = (0.0, 0.0)
    return {
        "cell_locations": [{"x": float(x), "y": float(y)} for x, y in locs.tolist()],
        "space": {"center": {"x": centre[0], "y": centre[1]}, "shape": {"sides": 6},
                  "transformation": {"size": size if metric else 1, "rotation": 270.0}},
        "cell_transformation": {"size": 2 * spacing / math.sqrt(3) * size, "rotation": 30.0},
    }


def world_configuration(grid: HexGrid) -> dict[str, Any]:
    """The lab's ``world_configuration`` of the layout: cell coordinates and neighbour pattern."""
    return {
        "cell_shape": {"sides": 6},
        "cell_coordinates": [{"x": int(x), "y": int(y)} for x, y in grid.coordinates.tolist()],
        "connection_pattern": [{"x": dx, "y": dy} for dx, dy in NEIGHBOUR_OFFSETS],
    }


def export_world(world: World, out: Path, name: str) -> list[Path]:
    """Write ``world`` in the lab's formats and file names under ``out``; returns the files written.

    ``cell_group/<C>.<name>.{occlusions,lppo,spawn_locations_old,predator_destinations}``,
    ``graph/<C>.<name>.{cell_visibility,options}``, ``paths/<C>.<name>.astar``, and the layout itself,
    ``world_configuration/<C>`` and ``world_implementation/<C>.{canonical,mice}``, where ``C`` is
    ``hexagonal`` for radius 10 (the lab's own layout) and ``hexplan_r<R>`` otherwise.
    """
    from hexplan.world.build import destination_candidates  # numba: only when a world is exported, not at start-up

    out = Path(out)
    config = configuration_name(world.grid.radius)
    visible = world.visible
    files: dict[Path, Any] = {
        out / "cell_group" / f"{config}.{name}.occlusions": world.obstacles.tolist(),
        out / "cell_group" / f"{config}.{name}.lppo": world.lppo.tolist(),
        # the lab's name for the spawn set of its 2022 simulations (its `spawn_locations` is a later, other set)
        out / "cell_group" / f"{config}.{name}.spawn_locations_old": world.spawn_cells.tolist(),
        # the lab's file is the open cells, whatever pool the arena's predator draws its destinations from
        out / "cell_group" / f"{config}.{name}.predator_destinations": destination_candidates(
            world.grid, world.free, "open").tolist(),
        out / "graph" / f"{config}.{name}.cell_visibility": [np.flatnonzero(visible[i]).tolist() for i in range(world.size)],
        out / "graph" / f"{config}.{name}.options": _rows(world.options_ptr, world.options_idx),
        out / "paths" / f"{config}.{name}.astar": astar_table(world),
        out / "world_configuration" / config: world_configuration(world.grid),
        out / "world_implementation" / f"{config}.canonical": world_implementation(world.grid, metric=False),
        out / "world_implementation" / f"{config}.mice": world_implementation(world.grid, metric=True),
    }
    for path, data in files.items():
        _write_json(path, data)
    return list(files)


def default_world_name(arena_name: str) -> str:
    """``21_05`` for an arena imported as ``cellworld-21_05``; otherwise the arena's name, made file-safe."""
    m = re.fullmatch(r"cellworld-(.+)", arena_name)
    name = m.group(1) if m else arena_name
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name) or "arena"
