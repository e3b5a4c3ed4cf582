"""The worlds the benchmarks run on: the lab's 21_05 (when its data is beside the repository) and cluttered."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any, Callable

from hexplan.errors import InputError
from hexplan.io import read_regular_file

#: The largest occlusions file read when the cellworld importer is unavailable (a lab world's is ~1 KB).
MAX_OCCLUSIONS_BYTES = 1 << 20

_REPO = Path(__file__).resolve().parents[2]

#: ``note(label, text)``: how a benchmark says what it skipped or replaced (the CLI prints it on stderr).
Note = Callable[[str, str], None]


def _silent(label: str, text: str) -> None:
    pass


def reference_dir() -> Path:
    """Where the lab's cellworld_data checkout is expected (beside the repository, in ``shared``)."""
    return (_REPO / ".." / "shared" / "reference" / "cellworld_data").resolve()


def lab_arena(folder: Path, world: str, overrides: list[tuple[str, Any]], note: Note = _silent):
    """The lab's world ``world`` imported with the lab's settings, or None when the data is absent."""
    from hexplan.arena import load_arena

    occlusions = folder / "cell_group" / f"hexagonal.{world}.occlusions"
    if not occlusions.exists():
        return None
    try:
        from hexplan_plugins.interop.cellworld import import_world

        text = import_world(folder, world)
    except Exception as exc:  # the interop plugin may be absent or broken: the occlusions with lab rules
        note("note", f"cellworld import unavailable ({type(exc).__name__}: {exc}); using the occlusions with lab settings")
        text = (f"name: cellworld-{world}\nrules: cellworld-2022\nstart: 0\ngoal: 330\n"
                f"obstacles: {list(json.loads(read_regular_file(occlusions, MAX_OCCLUSIONS_BYTES, 'occlusions file')))}\nvisibility: {{tiles: lab}}\n"
                "predator: {candidates: open, spawn: {rule: cellworld, min_distance: 0.5}}\n")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"cellworld-{world}.yaml"
        path.write_text(text)
        return load_arena(path, overrides)


def cluttered_path() -> Path:
    """The shipped cluttered arena (the installed copy, or the repository's)."""
    from hexplan.shipped import arenas_dir

    return (arenas_dir() or _REPO / "arenas") / "cluttered.yaml"


def bench_worlds(arenas: list[Path], overrides: list[tuple[str, Any]], note: Note = _silent) -> list[tuple[str, Any]]:
    """``(label, arena)`` pairs: ``arenas`` if given, else 21_05 (when its data is present) and cluttered;
    ``note`` hears what was skipped."""
    from hexplan.arena import load_arena

    if arenas:
        for p in arenas:
            if not p.is_file():
                raise InputError(f"{p}: no such arena file")
        return [(str(p), load_arena(p, overrides)) for p in arenas]
    out = []
    lab = lab_arena(reference_dir(), "21_05", overrides, note)
    if lab is None:
        note("skipped", f"the lab's 21_05 world (no reference data at {reference_dir()})")
    else:
        out.append(("21_05", lab))
    cluttered = cluttered_path()
    if cluttered.exists():
        out.append(("cluttered", load_arena(cluttered, overrides)))
    else:
        note("skipped", "the shipped cluttered arena (not in this installation)")
    return out
