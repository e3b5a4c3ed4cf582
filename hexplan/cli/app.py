"""The entry point: loads the commands (the core's and the plugins') and is the error boundary that
keeps tracebacks away. The typer apps themselves live in :mod:`hexplan.cli.groups`."""

from __future__ import annotations

import os
import sys

import typer
from rich.console import Console

from hexplan.cli.groups import CommandGroups, app, bench_app, export_app, import_app, plain_console, say, stderr
from hexplan.errors import HexplanError, InputError

# re-exported: plugins and older code import the apps and consoles from here
__all__ = ["CommandGroups", "app", "bench_app", "export_app", "import_app", "main", "plain_console", "say", "stderr"]


def _load_commands() -> None:
    from hexplan.cli import commands  # noqa: F401  (core commands register themselves on import)
    from hexplan.plugins import load_commands, load_listeners

    if _report_plugin_failures not in load_listeners:
        load_listeners.append(_report_plugin_failures)
    # main() may run many times in one process (tests); a plugin's commands are added once.
    if not _commands_added:
        for p in load_commands(CommandGroups(app, import_app, export_app)):
            _warn_failed(p)
        _commands_added.append(True)


_commands_added: list[bool] = []


def _print_version(value: bool) -> None:
    if value:
        from hexplan import __version__

        typer.echo(f"hexplan {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    plugins: str = typer.Option(None, "--plugins", metavar="NAMES", help="Load only these plugins (entry-point names: repeat, or a comma list; '' for none). Same as HEXPLAN_LOAD_PLUGINS."),
    no_plugins: str = typer.Option(None, "--disable-plugins", metavar="NAMES", help="Do not load these plugins. Same as HEXPLAN_DISABLE_PLUGINS."),
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_print_version, help="Print hexplan's version and exit."),
    extends_from: list[str] = typer.Option([], "--extends-from", metavar="DIR", help="Let arena files extend files under DIR too, besides their own folder (repeatable). Same as HEXPLAN_EXTENDS_FROM."),
) -> None:
    """Real-time strategic planning in hexagonal predator-prey arenas."""


def _plugin_flags(argv: list[str]) -> list[str]:
    """Apply the root ``--plugins``/``--disable-plugins`` (and ``--extends-from``) flags before any plugin loads.

    Plugins add commands, so which plugins load must be known before the command line is parsed.
    """
    flags = {"--plugins": "HEXPLAN_LOAD_PLUGINS", "--disable-plugins": "HEXPLAN_DISABLE_PLUGINS",
             "--extends-from": "HEXPLAN_EXTENDS_FROM"}
    given: dict[str, list[str]] = {}
    rest: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        name, eq, value = arg.partition("=")
        if name in flags and not rest:
            if not eq:
                if i + 1 >= len(argv):
                    raise InputError(f"{name} needs a value")
                value, i = argv[i + 1], i + 1
            # repeated, each a comma list, like every list option (docs/cli.md, "Conventions")
            given.setdefault(name, []).append(value)
            # folders may hold commas: --extends-from joins its folders as PATH does
            os.environ[flags[name]] = (os.pathsep if name == "--extends-from" else ",").join(given[name])
        else:
            rest.append(arg)
        i += 1
    return rest


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one literal line on stderr (no source line, no markup)."""
    stderr.print(f"warning: {message}", markup=False, highlight=False, soft_wrap=True)


def _report_plugin_failures(reg) -> None:
    """One stderr line per plugin that failed to load, once the registry has loaded (the others still work)."""
    from hexplan.plugins import _command_failures

    for p in reg.failures:
        if p not in _command_failures:  # those were reported at start-up
            _warn_failed(p)
    for kind, name in reg.conflicts:
        stderr.print(f"warning: {reg.conflict_message(kind, name)}", markup=False, highlight=False, soft_wrap=True)


def _warn_failed(p) -> None:
    stderr.print(f"warning: plugin {p.name!r} from {p.distribution} failed to load: {p.error}",
                 markup=False, highlight=False, soft_wrap=True)


#: Exit status when standard output is a pipe whose reader has gone (128 + SIGPIPE, the shells' convention).
BROKEN_PIPE = 141


def _silence_stdout() -> None:
    try:
        sys.stdout.flush()
    except (BrokenPipeError, ValueError):
        pass
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # no file descriptor (a test's captured stdout): nothing will be flushed there
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI; user errors print one message per line and exit with their status."""
    import warnings

    from hexplan.errors import HexplanWarning

    with warnings.catch_warnings():
        warnings.simplefilter("default", HexplanWarning)
        warnings.showwarning = _show_warning
        return _main(argv)


def _broken_pipe(console: Console) -> None:
    """``Console.on_broken_pipe`` for every console, typer's help included: rich's own exits with status 1
    (hexplan's "runtime failure"); this hands the broken pipe to :func:`_main`, which stops with 141."""
    console.quiet = True
    raise BrokenPipeError


class _CtrlC:
    """Ctrl-C, noted as it arrives and then raised as Python's own handler does.

    Code that catches the ``KeyboardInterrupt`` and raises something else (numba, interrupted while it
    compiles, gave a ``RuntimeError``) still ends the command as a Ctrl-C: "interrupted", status 130.
    """

    def __init__(self) -> None:
        self.pressed = False
        self._previous = None

    def _handler(self, signum, frame) -> None:
        self.pressed = True
        raise KeyboardInterrupt

    def __enter__(self) -> "_CtrlC":
        import signal
        import threading

        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


def _main(argv: list[str] | None) -> int:
    Console.on_broken_pipe = _broken_pipe  # rich documents this method as the hook to override
    with _CtrlC() as ctrl_c:
        try:
            return _run(argv)
        except Exception:
            if ctrl_c.pressed:  # the Ctrl-C became another exception on its way out
                stderr.print("interrupted")
                return 130
            raise


def _run(argv: list[str] | None) -> int:
    try:
        argv = _plugin_flags(list(sys.argv[1:] if argv is None else argv))
        from hexplan.plugins import reset_registry

        reset_registry()
        _load_commands()
        # invoked here rather than through typer's main(), which turns Ctrl-C into a silent exit 130:
        # a command interrupted without saying so gets the one "interrupted" line below
        command = typer.main.get_command(app)
        with command.make_context("hexplan", argv) as ctx:
            status = command.invoke(ctx)
        if isinstance(status, int) and not isinstance(status, bool) and status != 0:
            return status
    except HexplanError as exc:
        for line in str(exc).splitlines():
            say("error", line, "red")
        return exc.exit_code
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        stderr.print("aborted")
        return 130
    except KeyboardInterrupt:
        stderr.print("interrupted")
        return 130
    except BrokenPipeError:
        # the reader of our output has gone (``hexplan ... | head``): stop quietly, as a command killed by
        # SIGPIPE would, and let nothing try to flush into the closed pipe at exit
        _silence_stdout()
        return BROKEN_PIPE
    except typer.TyperException as exc:  # usage errors: unknown command or option, bad value
        show = getattr(exc, "show", None)
        if show is not None:
            show()
        else:
            stderr.print(f"error: {exc}")
        return int(getattr(exc, "exit_code", 2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
