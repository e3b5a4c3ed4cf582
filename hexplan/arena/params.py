"""Component parameters: a plugin's frozen dataclass filled from the arena's ``plugins.<name>`` section.

A plugin registers its parameters as a dataclass (``register(name, factory, params=MyParams)``);
:func:`build_params` fills it from what the arena file (and ``--set plugins.<name>.<key>=value``)
says, checking each value against the field's annotation and naming the file position of every
offending key. Supported annotations: ``bool``, ``int``, ``float`` (an integer is accepted), ``str``,
``Literal[...]``, ``X | None``, ``tuple[X, ...]``/``list[X]``, nested dataclasses and ``Any``.

A dataclass with a ``PROFILES`` class attribute (``{name: {key: value}}``) and a ``profile`` field takes
named parameter sets: ``profile: lab-2022`` fills the keys the profile names, and every key the section
sets itself still wins over the profile's.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal, get_args, get_origin

from hexplan.arena.yaml_positions import make_issue
from hexplan.errors import ConfigError, Issue, did_you_mean


class _Invalid(Exception):
    """A value that does not fit its annotation; ``message`` says why."""


def _where(arena: Any, path: str) -> tuple[str, int, int]:
    locations = getattr(arena, "locations", None) or {}
    probe = path
    while probe:
        if probe in locations:
            return tuple(locations[probe])  # type: ignore[return-value]
        cut = max(probe.rfind("."), probe.rfind("["))
        probe = probe[:cut] if cut > 0 else ""
    return (getattr(arena, "source", None) or "<arena>", 0, 0)


def _shown(value: Any) -> str:
    from hexplan.arena.yaml_positions import type_name

    if isinstance(value, (dict, list, tuple)) or value is None:
        return type_name(value)
    text = repr(value)
    return f"{type_name(value)} {text if len(text) <= 40 else text[:37] + '...'}"


def _coerce(tp: Any, value: Any, path: str, arena: Any, issues: list[Issue]) -> Any:
    """``value`` as annotation ``tp`` describes it; raises :class:`_Invalid` with the reason."""
    if tp is Any or tp is object:
        return value
    origin = get_origin(tp)
    if origin is Literal:
        choices = get_args(tp)
        if value in choices and type(value) in {type(c) for c in choices}:
            return value
        hint = did_you_mean(value, [str(c) for c in choices]) if isinstance(value, str) else ""
        raise _Invalid(f"expected one of {', '.join(map(str, choices))}; got {_shown(value)}{hint}")
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        reasons = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(a, value, path, arena, issues)
            except _Invalid as exc:
                reasons.append(str(exc))
        raise _Invalid(" or ".join(dict.fromkeys(reasons)) or f"unexpected {_shown(value)}")
    if origin in (tuple, list, set, frozenset):
        if not isinstance(value, (list, tuple)):
            raise _Invalid(f"expected a list, got {_shown(value)}")
        args = [a for a in get_args(tp) if a is not Ellipsis]
        if origin is tuple and len(get_args(tp)) >= 1 and Ellipsis not in get_args(tp):
            if len(value) != len(args):
                raise _Invalid(f"expected a list of {len(args)} values, got {len(value)}")
            items = [_coerce(a, v, f"{path}[{i}]", arena, issues) for i, (a, v) in enumerate(zip(args, value))]
        else:
            item_tp = args[0] if args else Any
            items = [_coerce(item_tp, v, f"{path}[{i}]", arena, issues) for i, v in enumerate(value)]
        return list(items) if origin is list else origin(items)
    if origin is dict:
        if not isinstance(value, dict):
            raise _Invalid(f"expected a mapping, got {_shown(value)}")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise _Invalid(f"expected true or false, got {_shown(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Invalid(f"expected an integer, got {_shown(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Invalid(f"expected a number, got {_shown(value)}")
        if not math.isfinite(value):
            raise _Invalid(f"expected a finite number, got {value}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise _Invalid(f"expected a string, got {_shown(value)}")
        return value
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, dict):
            raise _Invalid(f"expected a mapping of {tp.__name__} keys, got {_shown(value)}")
        return _fill(tp, value, path, arena, issues)
    if isinstance(tp, type):
        if isinstance(value, tp):
            return value
        raise _Invalid(f"expected {tp.__name__}, got {_shown(value)}")
    return value  # an annotation we cannot check (a TypeVar, a string that did not resolve)


def _fill(cls: type, raw: dict[str, Any], path: str, arena: Any, issues: list[Issue]) -> Any:
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # annotations that do not resolve: values are passed as given
        hints = {}
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs: dict[str, Any] = {}
    before = len(issues)
    profiles = getattr(cls, "PROFILES", None)
    if isinstance(profiles, dict) and "profile" in fields and "profile" in raw:
        name = raw["profile"]
        if not isinstance(name, str) or name not in profiles:
            sub = f"{path}.profile"
            hint = did_you_mean(name, list(profiles)) if isinstance(name, str) else ""
            issues.append(make_issue(*_where(arena, sub), sub, f"expected one of {', '.join(profiles)}; got {_shown(name)}{hint}"))
            return None
        raw = {**profiles[name], **raw}  # the section's own keys override the profile's
    for key, value in raw.items():
        sub = f"{path}.{key}"
        if key not in fields:
            known = ", ".join(fields) or "(none)"
            issues.append(make_issue(*_where(arena, sub), sub, f"unknown parameter {key!r}{did_you_mean(str(key), fields)}; {cls.__name__} takes: {known}"))
            continue
        try:
            kwargs[key] = _coerce(hints.get(key, Any), value, sub, arena, issues)
        except _Invalid as exc:
            issues.append(make_issue(*_where(arena, sub), sub, str(exc)))
    for name, f in fields.items():
        if name not in raw and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:  # type: ignore[misc]
            issues.append(make_issue(*_where(arena, path), f"{path}.{name}", f"missing required parameter {name!r}"))
    if len(issues) > before:
        return None
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:  # the dataclass's own checks (__post_init__)
        issues.append(make_issue(*_where(arena, path), path, str(exc)))
        return None


def build_params(cls: type | None, raw: dict[str, Any] | None, path: str, arena: Any = None) -> Any:
    """An instance of the parameter dataclass ``cls`` from the arena's ``raw`` section.

    Parameters
    ----------
    cls : the component's parameter dataclass, or ``None`` for a component without parameters.
    raw : the section (``arena.plugins[name]``), plain data; ``None`` or ``{}`` gives the defaults.
    path : its key path in the arena file, such as ``"plugins.tlppo"`` (used in messages).
    arena : the :class:`~hexplan.arena.model.Arena` (or anything with ``source`` and ``locations``),
        whose positions locate each offending key as ``file:line:col``.

    Raises
    ------
    ConfigError
        Listing every unknown key (with "did you mean"), wrong type and missing required parameter;
        a ``ValueError``/``TypeError`` from the dataclass's own ``__post_init__`` becomes an issue too.
    """
    if raw is not None and not isinstance(raw, dict):
        raise ConfigError([make_issue(*_where(arena, path), path, f"expected a mapping of parameters, got {_shown(raw)}")])
    if cls is None:
        if raw:
            key = next(iter(raw))
            raise ConfigError([make_issue(*_where(arena, f"{path}.{key}"), f"{path}.{key}", "this component takes no parameters")])
        return None
    issues: list[Issue] = []
    params = _fill(cls, raw or {}, path, arena, issues)
    if issues:
        raise ConfigError(issues)
    return params
