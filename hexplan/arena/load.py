"""Loading an arena file: sources merged (:mod:`.sources`), then checked and built (:mod:`.checks`).

:func:`load_arena` reads a YAML arena file (see docs/arena-dsl.md), merges the files it extends,
applies ``--set`` overrides and the rule preset, expands obstacle primitives to cell ids and checks
everything, collecting **all** problems before raising one :class:`~hexplan.errors.ConfigError`
whose issues read ``file:line:col: key.path: message``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from hexplan.arena import model
from hexplan.arena.checks import ArenaBuilder
from hexplan.arena.sources import apply_overrides, merge, parse_overrides, resolve
from hexplan.errors import ConfigError, Issue

__all__ = ["load_arena", "merge", "parse_overrides"]


def load_arena(path: str | Path, overrides: Iterable[tuple[str, Any]] = (), *, components: bool = True) -> model.Arena:
    """Read, resolve and validate an arena file.

    Parameters
    ----------
    path : the arena file (YAML).
    overrides : ``(key.path, value)`` pairs applied over the file (see :func:`parse_overrides`);
        their problems are reported with ``--set`` as their source.
    components : check component names (``predator.plugin``, the keys of ``plugins:``) and their
        parameters against the loaded plugins (:func:`hexplan.plugins.registry`).

    Returns
    -------
    The validated :class:`~hexplan.arena.model.Arena`.

    Raises
    ------
    ConfigError
        With every problem found, each located ``file:line:col`` (or ``--set``).
    """
    label = str(path)
    issues: list[Issue] = []
    doc = resolve(Path(path), label, [], issues, None)
    if doc is None:
        raise ConfigError(issues)
    apply_overrides(doc, overrides, issues)
    arena = ArenaBuilder(doc, label, issues, components).build()
    if issues or arena is None:
        raise ConfigError(_sorted(issues))
    return arena


def _sorted(issues: list[Issue]) -> list[Issue]:
    # Files in the order met, then by position; --set last. Stable, so ties keep discovery order.
    order: dict[str, int] = {}
    for i in issues:
        order.setdefault(i.file, len(order) + (1000 if i.file == "--set" else 0))
    seen: set[Issue] = set()
    unique = [i for i in issues if not (i in seen or seen.add(i))]
    return sorted(unique, key=lambda i: (order[i.file], i.line, i.col))
