"""The ``hexplan`` command line (typer). Data goes to stdout; messages and errors to stderr.

Exit status: 0 success, 1 runtime failure, 2 invalid input (arena, parameters, component names).
"""

from __future__ import annotations


from hexplan.cli.app import app, main

__all__ = ["app", "main"]
