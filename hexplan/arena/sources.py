"""Arena sources: YAML files, the files they ``extends``, and ``--set`` overrides, merged into one document.

Positions travel with every value (:mod:`hexplan.arena.yaml_positions`), so the checks downstream
can say ``file:line:col`` of whatever they refuse.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

from hexplan.arena.schema import TOP_KEYS
from hexplan.arena.yaml_positions import DuplicateKeys, Where, YMap, make_issue, parse_yaml, plain, read_yaml, type_name, wrap
from hexplan.errors import ConfigError, Issue, did_you_mean

#: Where values given on the command line come from, in messages.
OVERRIDE = Where("--set")


def parse_overrides(pairs: Iterable[str]) -> list[tuple[str, Any]]:
    """``key.path=value`` strings (``--set``) -> (key path, value parsed as YAML).

    ``--set lppo.k=20`` gives ``("lppo.k", 20)``; ``--set obstacles=[1,2]`` a list;
    ``--set rules=cellworld-2022`` a string. Raises :class:`ConfigError` listing every malformed pair.
    """
    out: list[tuple[str, Any]] = []
    issues: list[Issue] = []
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            issues.append(make_issue("--set", 0, 0, pair, "expected key.path=value"))
            continue
        if any(not part for part in key.split(".")):
            issues.append(make_issue("--set", 0, 0, key, "a key path is names joined by dots, such as lppo.k"))
            continue
        try:
            # the files' reader: YAML 1.2 numbers, bounded depth and alias expansion
            value = plain(parse_yaml(text, "--set")) if text.strip() else None
        except ConfigError as exc:
            problem = exc.issues[0].message if exc.issues else "not valid YAML"
            if problem.startswith("not valid YAML: "):
                problem = f"is not YAML: {problem[len('not valid YAML: '):]}"
            issues.append(make_issue("--set", 0, 0, key, f"the value {text!r} {problem}"))
            continue
        out.append((key, value))
    if issues:
        raise ConfigError(issues)
    return out




#: Folders ``extends:`` may reach besides the top arena file's own folder tree (``os.pathsep``-separated);
#: set by ``hexplan --extends-from DIR``.
EXTENDS_ENV = "HEXPLAN_EXTENDS_FROM"
#: What an ``extends:`` target's name (once links are followed) must end with.
ARENA_SUFFIXES = (".yaml", ".yml")


def extends_roots(top: Path) -> list[Path]:
    """The folders an arena file at ``top`` may extend files from: its own, and those of :data:`EXTENDS_ENV`."""
    roots = [_resolved(top).parent]
    for folder in os.environ.get(EXTENDS_ENV, "").split(os.pathsep):
        if folder.strip():
            roots.append(_resolved(Path(folder)))
    return roots


def _resolved(path: Path) -> Path:
    try:
        return path.resolve()
    except (OSError, RuntimeError, ValueError):  # a link loop (RuntimeError up to Python 3.12), a NUL
        return Path(os.path.abspath(path))


def resolve(path: Path, label: str, stack: list[Path], issues: list[Issue], via: tuple[Where, str] | None,
            roots: list[Path] | None = None) -> YMap | None:
    """The document at ``path`` with the files it extends merged under it (``None`` after an issue).

    ``roots``: the folders whose trees ``extends:`` may read (default :func:`extends_roots` of ``path``).
    A file reached through ``extends:`` (``via``: where and how it was named) must be a regular
    ``.yaml``/``.yml`` file inside them with an arena's keys; its content is never echoed otherwise.
    """
    if roots is None:
        roots = extends_roots(path)
    if via is not None:
        where, text = via
        problem = _extends_problem(path, text, roots)
        if problem is not None:
            issues.append(where.issue("extends", problem))
            return None
    try:
        doc = read_yaml(path, label)
    except DuplicateKeys as exc:  # reported, and the rest of the file still checked
        issues.extend(exc.issues)
        doc = exc.value
    except ConfigError as exc:
        if via is not None and all(i.line == 0 for i in exc.issues):
            # the target could not be read at all: say so where the child names it
            issues.extend(via[0].issue("extends", f"cannot extend {_quoted(via[1])}: {i.message}") for i in exc.issues)
        else:
            issues.extend(exc.issues)
        return None
    if doc is None:
        if via is not None:
            issues.append(via[0].issue("extends", f"cannot extend {_quoted(via[1])}: the file is empty"))
            return None
        issues.append(make_issue(label, 0, 0, "", "the file is empty: an arena file is a mapping of keys such as name, layout and obstacles (see docs/arena-dsl.md)"))
        return None
    if not isinstance(doc, YMap):
        if via is not None:
            issues.append(via[0].issue("extends", f"cannot extend {_quoted(via[1])}: it is {type_name(doc)}, not an arena file's mapping of keys"))
            return None
        issues.append(make_issue(label, 1, 1, "", f"an arena file is a mapping of keys such as name, layout and obstacles, not {type_name(doc)}"))
        return None
    if via is not None and doc and not any(k in TOP_KEYS for k in doc):
        # a file of key: value lines that is no arena (a credentials file, say): its keys are not shown
        issues.append(via[0].issue("extends", f"cannot extend {_quoted(via[1])}: not an arena file (none of its "
                                              f"{len(doc)} keys is an arena key such as layout or obstacles)"))
        return None
    if "extends" not in doc:
        return doc
    text = doc["extends"]
    where = doc.value_at["extends"]
    if not isinstance(text, str) or not text.strip():
        issues.append(where.issue("extends", f"expected the path of another arena file, got {type_name(text)}"))
        doc.drop("extends")
        return doc
    if len(stack) >= MAX_EXTENDS_DEPTH:
        issues.append(where.issue("extends", f"more than {MAX_EXTENDS_DEPTH} files extend one another"))
        doc.drop("extends")
        return doc
    try:
        base_path = (path.parent / text).resolve()
    except RuntimeError:  # Python up to 3.12: a symbolic link loop
        issues.append(where.issue("extends", f"cannot use {_quoted(text)}: a loop of symbolic links"))
        doc.drop("extends")
        return doc
    except (OSError, ValueError) as exc:  # a NUL in the name, a name too long, a link loop (3.13)
        issues.append(where.issue("extends", f"cannot use {_quoted(text)} as a file name: {getattr(exc, 'strerror', None) or exc}"))
        doc.drop("extends")
        return doc
    here = _resolved(path)
    chain = stack + [here]
    if base_path in chain:
        loop = " -> ".join(_show(p) for p in chain[chain.index(base_path):] + [base_path])
        issues.append(where.issue("extends", f"extends itself: {loop}"))
        doc.drop("extends")
        return doc
    base_label = os.path.normpath(os.path.join(os.path.dirname(label), text))
    base = resolve(base_path, base_label, chain, issues, (where, text), roots)
    doc.drop("extends")
    if base is None:
        return doc
    # What describes a file is not inherited: the child is its own arena.
    for key in ("name", "description"):
        base.drop(key)
    return merge(base, doc)


#: Files extending one another beyond this are refused (each is read and merged in turn).
MAX_EXTENDS_DEPTH = 32


def _quoted(text: str) -> str:
    return repr(text) if len(text) <= 120 else repr(text[:100]) + f"... ({len(text)} characters)"


def _extends_problem(path: Path, text: str, roots: list[Path]) -> str | None:
    """Why the file ``path`` (named ``text`` by ``extends:``, links followed) cannot be extended, or ``None``."""
    if not _is_file(path):
        hint = ""
        if _is_dir(path.parent):
            try:
                hint = did_you_mean(path.name, sorted(p.name for p in path.parent.glob("*.yaml")))
            except OSError:
                hint = ""
        if _is_dir(path):
            return f"{_quoted(text)} is a folder, not an arena file"
        return f"no arena file {_quoted(text)} (looked for {_show(path)[:160]}){hint}"
    if path.suffix.lower() not in ARENA_SUFFIXES:
        return f"{_quoted(text)} is not an arena file: extends reads only .yaml and .yml files (this one is {_show(path)[:160]})"
    if not any(path.is_relative_to(root) for root in roots):
        return (f"{_quoted(text)} lies outside the arena's folder {_show(roots[0])[:160]}: extends reads only files "
                f"under it unless `hexplan --extends-from DIR` (or {EXTENDS_ENV}) allows another folder")
    return None


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long for the system, a NUL in it
        return False


def _is_dir(path: Path) -> bool:
    try:
        return path.is_dir()
    except (OSError, ValueError):
        return False


def _show(p: Path) -> str:
    try:
        return os.path.relpath(p)
    except ValueError:
        return str(p)


def merge(base: YMap, top: YMap) -> YMap:
    """``top`` over ``base``: mappings merge key by key, anything else in ``top`` replaces (positions kept)."""
    out = YMap(top.where)
    for k, v in base.items():
        out.put(k, v, base.key_at[k], base.value_at[k])
    for k, v in top.items():
        if v is None and isinstance(out.get(k), YMap):
            continue  # an empty section (`predator:`) changes nothing
        if isinstance(v, YMap) and isinstance(out.get(k), YMap):
            v = merge(out[k], v)
        out.put(k, v, top.key_at[k], top.value_at[k])
    return out


def apply_overrides(doc: YMap, overrides: Iterable[tuple[str, Any]], issues: list[Issue]) -> None:
    for key, value in overrides:
        parts = key.split(".")
        node = doc
        for i, part in enumerate(parts[:-1]):
            nxt = node.get(part)
            if nxt is None:
                nxt = YMap(OVERRIDE)
                node.put(part, nxt, OVERRIDE, OVERRIDE)
            elif not isinstance(nxt, YMap):
                issues.append(OVERRIDE.issue(key, f"{'.'.join(parts[:i + 1])} is {type_name(nxt)}, not a mapping of keys"))
                break
            node = nxt
        else:
            node.put(parts[-1], wrap(value, OVERRIDE), OVERRIDE, OVERRIDE)
