"""The arenas shipped with hexplan: ``arenas/`` in a checkout, package data (``hexplan/arenas``) once installed.

A wheel (``pip install .``) carries the repository's ``arenas/*.yaml`` as ``hexplan/arenas/``; an
editable install or a checkout finds them beside the package. Commands that default to a shipped
arena (``hexplan bench ...``) find it here rather than relative to the source tree.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from hexplan.errors import InputError


def arenas_dir() -> Path | None:
    """The folder of the shipped arena files, or None when this installation has none."""
    packaged = Path(str(resources.files("hexplan") / "arenas"))
    if packaged.is_dir():
        return packaged
    checkout = Path(__file__).resolve().parents[1] / "arenas"  # editable install or source tree
    return checkout if checkout.is_dir() else None


def arena_names() -> list[str]:
    """The names of the shipped arenas (file names without ``.yaml``), sorted."""
    folder = arenas_dir()
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder is not None else []


def shipped_arena(name: str) -> Path:
    """The file of the shipped arena ``name`` (``"cluttered"`` or ``"cluttered.yaml"``).

    Raises
    ------
    InputError
        When no shipped arena has that name (the message lists those that exist).
    """
    stem = name[:-5] if name.endswith(".yaml") else name
    folder = arenas_dir()
    path = folder / f"{stem}.yaml" if folder is not None else None
    if path is None or not path.is_file():
        names = arena_names()
        raise InputError(f"no shipped arena named {name!r} (shipped: {', '.join(names) or 'none in this installation'})")
    return path
