"""Errors a user can cause, each with the exit status the CLI gives it (see docs/cli.md)."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Iterable


class HexplanError(Exception):
    """Base of errors reported to the user as a message, never as a traceback."""

    exit_code = 1


@dataclass(frozen=True)
class Issue:
    """One problem in an input file: ``file:line:col: key.path: message`` (line and col 1-based, 0 unknown);
    a warning reads ``file:line:col: key.path: warning: message``."""

    file: str
    line: int
    col: int
    path: str
    message: str
    level: str = "error"  # or "warning": the arena is valid, but a run on it will likely go wrong

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}:{self.col}" if self.line else self.file
        message = f"warning: {self.message}" if self.level == "warning" else self.message
        return f"{where}: {self.path}: {message}" if self.path else f"{where}: {message}"


class ConfigError(HexplanError):
    """Invalid arena or parameters: all issues found, reported at once (exit status 2)."""

    exit_code = 2

    def __init__(self, issues: Iterable[Issue]):
        self.issues = list(issues)
        super().__init__("\n".join(str(i) for i in self.issues))


class InputError(HexplanError):
    """An input file that cannot be used: missing, unreadable, or not what it should be (exit status 2)."""

    exit_code = 2


class UnknownComponent(HexplanError):
    """A planner, predator, filter, transport or executor name that no plugin provides (exit status 2)."""

    exit_code = 2

    def __init__(self, kind: str, name: str, available: Iterable[str], hint: str = ""):
        self.kind, self.name, self.available = kind, name, sorted(available)
        super().__init__(f"unknown {kind} {name!r}{did_you_mean(name, self.available)}; available: "
                         f"{', '.join(self.available) or '(none)'}{hint}")


class PluginError(HexplanError):
    """A plugin broke its contract (registered a bad component, returned the wrong thing): the message
    names the plugin and the package that ships it (exit status 1)."""

    exit_code = 1


class HexplanWarning(UserWarning):
    """Something the user should know that does not stop the run (the CLI prints it as one stderr line)."""


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice, or an empty string."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
