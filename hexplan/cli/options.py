"""The command line's one vocabulary: shared option spellings, comma lists, and old spellings kept for scripts.

docs/cli.md ("Conventions") states the rules; tests/test_cli_conventions.py walks every command,
plugins' included, and fails when one breaks them. This module imports nothing heavy: ``--help`` loads it.
"""

from __future__ import annotations

import os
from typing import Any

import typer

#: Metavar of options whose values are ``key=value`` pairs: repeated, never split at commas
#: (a value may hold a comma: ``--set 'rules.x=[1, 2]'``).
KEY_VALUE = "KEY=VALUE"


def split_commas(values: list[Any] | None) -> list[Any]:
    """Every repetition of a list option may itself be a comma list: ``-p a,b -p c`` is ``[a, b, c]``.

    A value that names an existing file is kept whole (a file name may hold a comma). Items are
    stripped of spaces; an empty item stays, for the command to reject with its own message.
    """
    out: list[Any] = []
    for value in values or []:
        text = str(value)
        if "," not in text or os.path.exists(text):
            out.append(value)
            continue
        kind = type(value)
        out.extend(kind(part.strip()) for part in text.split(","))
    return out


def old_spelling(flag: str, of: str, default: Any = None) -> Any:
    """A hidden option ``flag``: an old spelling of ``of`` that clashes with the shared vocabulary.

    It is parsed as before (scripts keep working) but left out of ``--help``; docs/cli.md lists it
    under "Old spellings". The command merges its value into ``of``'s.
    """
    return typer.Option(default, flag, hidden=True, help=f"Old spelling of {of}.")


def merge_old(new: Any, old: Any, flag: str, of: str) -> Any:
    """``of``'s value, or the old spelling's when only it was given (both at once: a usage error)."""
    if old is None or old == []:
        return new
    if isinstance(old, list):
        return list(old) + list(new or [])
    if new is not None:
        raise typer.BadParameter(f"{flag} is an old spelling of {of}: give one of them", param_hint=of)
    return old
