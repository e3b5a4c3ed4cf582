"""YAML read with the file position of every key and value, duplicate keys rejected.

PyYAML's compose step keeps a start mark on every node; :func:`read_yaml` turns that node tree into
plain ``dict``/``list`` subclasses (:class:`YMap`, :class:`YSeq`) that remember where each key and
each value came from, so that validation can say ``file:line:col`` about any of them, even after
``extends`` has merged values from several files.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from hexplan.errors import ConfigError, InputError, Issue
# the load budget (docs/arena-dsl.md, "What a file may cost"), re-exported under the names it had here
from hexplan.limits import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES, MAX_VALUES  # noqa: F401

_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MERGE_TAG = "tag:yaml.org,2002:merge"


@dataclass(frozen=True)
class Where:
    """A position in an input: ``file`` with 1-based ``line`` and ``col`` (0 when not a file position)."""

    file: str
    line: int = 0
    col: int = 0

    def issue(self, path: str, message: str) -> Issue:
        return make_issue(self.file, self.line, self.col, path, message)


def printable(text: str) -> str:
    """``text`` with characters that are not printable (line breaks included) escaped.

    Keys come from user files: one holding a line break (``\\x85`` counts as one) would split its
    message over two lines, one of them with no position.
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


def make_issue(file: str, line: int, col: int, path: str, message: str, level: str = "error") -> Issue:
    """An :class:`Issue` whose path and message are safe to print on one line."""
    return Issue(printable(str(file)), line, col, printable(path), printable(message), level)


class YMap(dict):
    """A mapping that knows where it, each of its keys and each of its values are."""

    def __init__(self, where: Where):
        super().__init__()
        self.where = where
        self.key_at: dict[str, Where] = {}
        self.value_at: dict[str, Where] = {}

    def put(self, key: str, value: Any, key_at: Where, value_at: Where) -> None:
        self[key] = value
        self.key_at[key] = key_at
        self.value_at[key] = value_at

    def drop(self, key: str) -> None:
        self.pop(key, None)
        self.key_at.pop(key, None)
        self.value_at.pop(key, None)


class YSeq(list):
    """A sequence that knows where it and each of its items are."""

    def __init__(self, where: Where):
        super().__init__()
        self.where = where
        self.item_at: list[Where] = []

    def add(self, value: Any, at: Where) -> None:
        self.append(value)
        self.item_at.append(at)


def _at(file: str, node: Node) -> Where:
    m = node.start_mark
    return Where(file, m.line + 1, m.column + 1)


def type_name(value: Any) -> str:
    """How a YAML value's type is called in messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return f"a {type(value).__name__}"


class _Converter:
    def __init__(self, file: str):
        self.file = file
        self.issues: list[Issue] = []
        self.constructor = SafeConstructor()
        self.count = 0
        self.active: set[int] = set()
        self.duplicates: list[Issue] = []  # duplicate keys: the first definition is kept, the file read on

    def value(self, node: Node, path: str, depth: int) -> Any:
        self.count += 1
        if self.count > MAX_VALUES:
            raise _TooBig()
        if depth > MAX_DEPTH:
            self.issues.append(_at(self.file, node).issue(path, f"nested more than {MAX_DEPTH} levels deep"))
            return None
        if id(node) in self.active:
            self.issues.append(_at(self.file, node).issue(path, "an alias refers to a value that contains it"))
            return None
        if isinstance(node, ScalarNode):
            try:
                return self.constructor.construct_object(node, deep=True)
            except ConstructorError as exc:
                self.issues.append(_at(self.file, node).issue(path, f"cannot read value: {exc.problem}"))
                return None
            except (ValueError, OverflowError) as exc:  # e.g. an integer of more digits than Python converts
                digits = sum(ch.isdigit() for ch in str(node.value))
                why = f"an integer of {digits} digits is too long" if "digits" in str(exc) else str(exc)[:120]
                self.issues.append(_at(self.file, node).issue(path, f"cannot read value: {why}"))
                return None
            except (KeyError, IndexError, AttributeError, TypeError):
                # PyYAML's constructors index the text without checking it: `!!bool maybe` (KeyError),
                # `!!int ''` (IndexError), `!!timestamp x` (AttributeError on a failed match)
                kind = str(node.tag).rsplit(":", 1)[-1]
                text = str(node.value)
                shown_text = repr(text) if len(text) <= 40 else repr(text[:37]) + "..."
                self.issues.append(_at(self.file, node).issue(path, f"cannot read value: {shown_text} is not a valid !!{kind}"))
                return None
        self.active.add(id(node))
        try:
            if isinstance(node, MappingNode):
                if node.tag != _MAP_TAG:
                    self.issues.append(_at(self.file, node).issue(path, f"unsupported YAML tag {node.tag!r}"))
                return self.mapping(node, path, depth)
            if isinstance(node, SequenceNode):
                if node.tag != _SEQ_TAG:
                    self.issues.append(_at(self.file, node).issue(path, f"unsupported YAML tag {node.tag!r}"))
                out = YSeq(_at(self.file, node))
                for i, item in enumerate(node.value):
                    out.add(self.value(item, f"{path}[{i}]", depth + 1), _at(self.file, item))
                return out
        finally:
            self.active.discard(id(node))
        return None  # pragma: no cover - compose yields only the three node kinds

    def mapping(self, node: MappingNode, path: str, depth: int) -> YMap:
        out = YMap(_at(self.file, node))
        merged: list[tuple[MappingNode, Where]] = []
        for key_node, value_node in node.value:
            key_at = _at(self.file, key_node)
            if key_node.tag == _MERGE_TAG:
                sources = value_node.value if isinstance(value_node, SequenceNode) else [value_node]
                for src in sources:
                    if isinstance(src, MappingNode):
                        merged.append((src, key_at))
                    else:
                        self.issues.append(_at(self.file, src).issue(path, "'<<' merges only mappings"))
                continue
            if not isinstance(key_node, ScalarNode):
                self.issues.append(key_at.issue(path, "a key must be a plain word, not a list or mapping"))
                continue
            # The key's text, not its YAML 1.1 meaning: `on:` or `1:` name keys, they are not true or 1.
            key = key_node.value
            sub = f"{path}.{key}" if path else key
            if key in out:
                first = out.key_at[key]
                self.duplicates.append(key_at.issue(sub, f"duplicate key {key!r} (first defined at line {first.line}, column {first.col})"))
                continue
            out.put(key, self.value(value_node, sub, depth + 1), key_at, _at(self.file, value_node))
        # Merged keys (`<<: *defaults`) count only where the mapping does not define them itself.
        for src, key_at in merged:
            if id(src) in self.active or src is node:
                self.issues.append(key_at.issue(path, "'<<' merges a mapping that contains this one"))
                continue
            if depth + 1 > MAX_DEPTH:
                self.issues.append(key_at.issue(path, f"merges nested more than {MAX_DEPTH} levels deep"))
                continue
            self.active.add(id(src))
            try:
                extra = self.mapping(src, path, depth + 1)
            finally:
                self.active.discard(id(src))
            for k, v in extra.items():
                if k not in out:
                    out.put(k, v, extra.key_at[k], extra.value_at[k])
        return out


class _TooBig(Exception):
    pass


# YAML 1.2 numbers: PyYAML resolves plain scalars by YAML 1.1, where a float needs a dot, so `5e-7` and
# `1e0` would be strings. The 1.2 core schema's float pattern (plus 1.1's forms, for old files).
_FLOAT_12 = re.compile(r"""^(?:[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)


class ArenaLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats, remembering where each alias is used."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self.alias_uses: list[tuple[Node, Any]] = []  # (the anchored node, the alias's mark)

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            node = super().compose_node(parent, index)
            self.alias_uses.append((node, event.start_mark))
            return node
        # PyYAML composes recursively (a few frames a level): stop at the first node too deep, with its
        # position, before Python's recursion limit does without one
        if self.depth >= MAX_DEPTH + 1 and not self.check_event(yaml.ScalarEvent):
            raise _TooDeep(self.peek_event().start_mark, f"nested more than {MAX_DEPTH} levels deep")
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise _TooDeep(self.peek_event().start_mark, f"more than {MAX_NODES:,} YAML values (keys, values and list "
                                                         f"items) in one file, the load budget of an arena file")
        self.depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    depth = 0
    nodes = 0


class _TooDeep(Exception):
    """The composer stopped at ``mark``: the text is past the load budget (depth or size)."""

    def __init__(self, mark: Any, message: str):
        super().__init__(message)
        self.mark = mark


ArenaLoader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
ArenaLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def _expanded_size(root: Node) -> tuple[int, dict[int, int]]:
    """Values ``root`` holds once aliases are expanded, and each node's own count, without expanding.

    Aliases share their anchor's node, so a count kept per node makes this linear in the document's
    text, however many times an alias bomb multiplies it. A node that contains itself counts once.
    """
    sizes: dict[int, int] = {}
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in sizes and not done:
            continue
        children = [] if isinstance(node, ScalarNode) else (
            [n for pair in node.value for n in pair] if isinstance(node, MappingNode) else list(node.value))
        if not done:
            sizes[id(node)] = 1  # provisional: a cycle back here counts 1
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
        else:
            sizes[id(node)] = min(1 + sum(sizes.get(id(c), 1) for c in children), MAX_VALUES + 1)
    return sizes[id(root)], sizes


def _line_col(text: str, index: int) -> tuple[int, int]:
    before = text[:index]
    return before.count("\n") + 1, index - (before.rfind("\n") + 1) + 1


def _code(character: Any) -> int:
    return ord(character) if isinstance(character, str) and len(character) == 1 else int(character or 0)


def parse_yaml(text: str, file: str) -> Any:
    """The value of YAML ``text`` with positions (:class:`YMap`/:class:`YSeq`); ``None`` when empty.

    Raises :class:`ConfigError` for text that is not YAML, duplicate keys and unsupported constructs.
    """
    loader = None
    try:
        loader = ArenaLoader(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (0, 0)
        problem = exc.problem or exc.context or "invalid YAML"
        raise ConfigError([make_issue(file, line, col, "", f"not valid YAML: {problem}")]) from None
    except yaml.reader.ReaderError as exc:
        line, col = _line_col(text, exc.position) if isinstance(exc.position, int) else (0, 0)
        raise ConfigError([make_issue(file, line, col, "", f"not valid YAML: character U+{_code(exc.character):04X} is not allowed")]) from None
    except yaml.YAMLError as exc:
        raise ConfigError([make_issue(file, 0, 0, "", f"not valid YAML: {exc}")]) from None
    except _TooDeep as exc:
        raise ConfigError([make_issue(file, exc.mark.line + 1, exc.mark.column + 1, "", str(exc))]) from None
    except RecursionError:  # pragma: no cover - the composer stops at MAX_DEPTH first
        raise ConfigError([make_issue(file, 0, 0, "", "not valid YAML: nested too deeply")]) from None
    if node is None:
        return None
    total, sizes = _expanded_size(node)
    if total > MAX_VALUES:
        # name the alias that multiplies most: the document's own text is small, an alias made it big
        assert loader is not None
        target, mark = max(loader.alias_uses, key=lambda use: sizes.get(id(use[0]), 0), default=(node, node.start_mark))
        raise ConfigError([make_issue(file, mark.line + 1, mark.column + 1, "",
                                      f"more than {MAX_VALUES} values once aliases are expanded (this alias stands for "
                                      f"{min(sizes.get(id(target), 0), MAX_VALUES):,}{'+' if sizes.get(id(target), 0) > MAX_VALUES else ''} values)")]) from None
    conv = _Converter(file)
    try:
        value = conv.value(node, "", 0)
    except _TooBig:
        raise ConfigError([make_issue(file, 0, 0, "", f"more than {MAX_VALUES} values once aliases are expanded")]) from None
    if conv.issues:
        raise ConfigError(conv.issues + conv.duplicates)
    if conv.duplicates:
        raise DuplicateKeys(conv.duplicates, value)
    return value


class DuplicateKeys(ConfigError):
    """Only duplicate keys were wrong: ``value`` is the document with each key's first definition, so a
    caller can check the rest of the file too instead of hiding its other errors behind this one."""

    def __init__(self, issues: list[Issue], value: Any):
        super().__init__(issues)
        self.value = value


def read_yaml(path: str | Path, label: str | None = None) -> Any:
    """:func:`parse_yaml` of the file at ``path``, named ``label`` (default: the path) in messages."""
    from hexplan.io import read_regular_file

    file = label or str(path)
    p = Path(path)
    try:
        if not p.exists():
            raise ConfigError([make_issue(file, 0, 0, "", "no such file")])
        if p.is_dir():
            raise ConfigError([make_issue(file, 0, 0, "", "is a directory, not an arena file")])
        data = read_regular_file(p, MAX_FILE_BYTES, "an arena file")
    except (OSError, ValueError) as exc:
        raise ConfigError([make_issue(file, 0, 0, "", f"cannot read: {getattr(exc, 'strerror', None) or exc}")]) from None
    except InputError as exc:
        # the reader names the path itself; the issue names it once, as the user gave it
        reason = str(exc).split(": ", 1)[-1]
        raise ConfigError([make_issue(file, 0, 0, "", reason)]) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start].decode("utf-8", "replace")
        line, col = _line_col(before, len(before))
        raise ConfigError([make_issue(file, line, col, "", "not valid YAML: the file is not UTF-8 text")]) from None
    return parse_yaml(text, file)


def wrap(value: Any, where: Where) -> Any:
    """Plain data as :class:`YMap`/:class:`YSeq`, every position ``where`` (for presets and ``--set``)."""
    if isinstance(value, dict):
        out = YMap(where)
        for k, v in value.items():
            out.put(str(k), wrap(v, where), where, where)
        return out
    if isinstance(value, (list, tuple)):
        seq = YSeq(where)
        for v in value:
            seq.add(wrap(v, where), where)
        return seq
    return value


def plain(value: Any) -> Any:
    """Plain ``dict``/``list`` copies of :class:`YMap`/:class:`YSeq` values."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


#: A value that failed validation (its issue is already recorded).
BAD = object()


def shown(value: Any) -> str:
    if isinstance(value, (YMap, YSeq, dict, list)) or value is None:
        return type_name(value)
    text = repr(value)
    return f"{type_name(value)} {text if len(text) <= 40 else text[:37] + '...'}"
