"""One CLI vocabulary (docs/cli.md, "Conventions"), checked on every command, plugins' commands included.

The walk goes through the click commands typer builds, so a command added tomorrow is checked too.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path
from typing import Any, Iterator

import pytest
import typer
from typer._click import core as click, types as click_types

app_module = importlib.import_module("hexplan.cli.app")

ROOT = Path(__file__).resolve().parents[1]


def _commands() -> dict[str, Any]:
    app_module._load_commands()
    found: dict[str, Any] = {}

    def walk(cmd: Any, path: tuple[str, ...]) -> None:
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                walk(sub, path + (name,))
        else:
            found[" ".join(path)] = cmd

    walk(typer.main.get_command(app_module.app), ())
    return found


COMMANDS = _commands()


def options(cmd: Any, hidden: bool = False) -> Iterator[Any]:
    for p in cmd.params:
        if p.param_type_name == "option" and bool(p.hidden) == hidden:
            yield p


def longs(p: Any) -> list[str]:
    return [o for o in p.opts if o.startswith("--")]


def shorts(p: Any) -> list[str]:
    return [o for o in p.opts if not o.startswith("--")]


def test_the_walk_sees_core_and_plugin_commands():
    assert {"run", "sweep", "rig", "habitat fake", "habitat bench", "bench habitat", "import cellworld",
            "export cellworld", "bench planners", "warmup"} <= set(COMMANDS)


def test_a_short_flag_means_one_option_and_an_option_has_one_short_flag():
    meaning: dict[str, set[str]] = {}
    short_of: dict[str, set[tuple[str, ...]]] = {}
    for name, cmd in COMMANDS.items():
        for p in options(cmd):
            for s in shorts(p):
                meaning.setdefault(s, set()).add(longs(p)[0])
            for long in longs(p):
                short_of.setdefault(long, set()).add(tuple(shorts(p)))
    clashes = {s: sorted(m) for s, m in meaning.items() if len(m) > 1}
    assert not clashes, f"a short flag stands for different options: {clashes}"
    uneven = {long: sorted(s) for long, s in short_of.items() if len(s) > 1}
    assert not uneven, f"an option has different short flags in different commands: {uneven}"


#: Two clashes older than the conventions, kept because scripts use both meanings (docs/cli.md).
KNOWN_KIND_CLASHES = {"--plugins", "--markdown"}


def test_a_long_option_is_a_switch_everywhere_or_takes_a_value_everywhere():
    root = typer.main.get_command(app_module.app)
    kinds: dict[str, set[bool]] = {}
    for cmd in [root, *COMMANDS.values()]:
        for p in options(cmd):
            for long in longs(p) + [o for o in p.secondary_opts if o.startswith("--")]:
                kinds.setdefault(long, set()).add(bool(p.is_flag))
    clashes = {long for long, k in kinds.items() if len(k) > 1}
    assert clashes == KNOWN_KIND_CLASHES, f"an option is a switch in one command and takes a value in another: {clashes}"
    text = (ROOT / "docs" / "cli.md").read_text()
    assert all(f"`{long}`" in text.split("### Old spellings", 1)[1] for long in KNOWN_KIND_CLASHES)


def test_the_shared_spellings():
    expected = {"--out": ["-o"], "--quiet": ["-q"], "--planner": ["-p"], "--budget": ["-b"], "--filter": ["-f"],
                "--episodes": ["-n"], "--workers": ["-w"], "--transport": ["-t"], "--transport-opt": ["-O"]}
    seen = set()
    for name, cmd in COMMANDS.items():
        for p in options(cmd):
            first = longs(p)[0]
            if first in expected:
                seen.add(first)
                assert shorts(p) == expected[first], (name, p.opts)
    assert seen == set(expected)


def test_every_command_with_a_progress_bar_takes_quiet():
    with_progress = []
    for name, cmd in COMMANDS.items():
        source = inspect.getsource(inspect.getmodule(cmd.callback))
        names = {o for p in options(cmd) for o in p.opts}
        if "rich.progress" in source or "from hexplan.cli.progress import Progress" in source:
            with_progress.append(name)
            quiet = next((p for p in options(cmd) if "--quiet" in p.opts), None)
            assert quiet is not None and "-q" in quiet.opts and quiet.is_flag, name
            assert "--no-progress" in quiet.opts, f"{name}: --no-progress is kept as an alias of --quiet"
        assert not any("progress" in o for o in names - {"--no-progress"}), name
        for p in options(cmd):
            assert "--no-progress" not in p.opts or "--quiet" in p.opts, name
    assert {"run", "sweep", "bench arenas"} <= set(with_progress)


def test_the_arena_argument_has_one_name():
    arguments = {}
    for name, cmd in COMMANDS.items():
        for p in cmd.params:
            if p.param_type_name == "argument" and "arena" in p.name:
                arguments[name] = (p.name, p.nargs)
        for p in options(cmd):
            assert all(o in ("--arena", "--arenas-dir") for o in longs(p) if "arena" in o), (name, p.opts)
    assert {"run", "sweep", "rig", "lppo", "export cellworld", "habitat fake", "habitat bench", "validate"} <= set(arguments)
    wrong = {n: a for n, a in arguments.items() if a not in (("arena", 1), ("arenas", -1))}
    assert not wrong, wrong


def _is_key_value(p: Any) -> bool:
    return "=" in (p.metavar or "")


def test_every_list_option_takes_repeats_and_comma_lists():
    checked = []
    for name, cmd in COMMANDS.items():
        ctx = click.Context(cmd, info_name=name)
        for p in options(cmd):
            if p.multiple and not _is_key_value(p):
                got = [str(v) for v in p.process_value(ctx, ("a,b", "c"))]
                assert got == ["a", "b", "c"], f"{name} {p.opts[0]}: 'a,b' and 'c' gave {got}"
                checked.append(f"{name} {p.opts[0]}")
            elif not p.multiple and not p.is_flag:
                # a single value that is a comma list cannot be repeated: make it a list option
                assert not re.search(r"\bcomma(\b|-separated)", (p.help or "").lower()), f"{name} {p.opts[0]} takes a comma list but no repeats"
    assert {"sweep --planner", "sweep --budget", "bench planners --planner", "bench planners --budget",
            "bench filters --filter", "warmup --planner"} <= set(checked)


def test_key_value_options_repeat_and_keep_their_commas():
    for name, cmd in COMMANDS.items():
        for p in options(cmd):
            if "--set" in p.opts or "--transport-opt" in p.opts:
                assert p.multiple and p.metavar == "KEY=VALUE", (name, p.opts)
    run = COMMANDS["run"]
    ctx = run.make_context("run", ["a.yaml", "-p", "x", "--set", "lppo.k=[1, 2]", "-O", "a=1,2"])
    assert list(ctx.params["sets"]) == ["lppo.k=[1, 2]"] and list(ctx.params["transport_opts"]) == ["a=1,2"]


def test_a_file_name_with_a_comma_is_kept_whole(tmp_path):
    odd = tmp_path / "a,b.yaml"
    odd.write_text("")
    cmd = COMMANDS["bench world"]
    ctx = cmd.make_context("world", ["--arena", str(odd), "--arena", "x.yaml,y.yaml"])
    assert [str(a) for a in ctx.params["arena_files"]] == [str(odd), "x.yaml", "y.yaml"]


def test_seeds_are_whole_numbers_from_zero():
    for name, cmd in COMMANDS.items():
        for p in options(cmd):
            if "--seed" in p.opts:
                assert isinstance(p.type, click_types.IntRange) and p.type.min == 0, name


def test_root_plugin_flags_take_repeats_and_comma_lists(monkeypatch):
    import os

    monkeypatch.setenv("HEXPLAN_LOAD_PLUGINS", "")  # restored afterwards: the flags below set it
    rest = app_module._plugin_flags(["--plugins", "a,b", "--plugins=c", "plugins"])
    assert rest == ["plugins"] and os.environ["HEXPLAN_LOAD_PLUGINS"] == "a,b,c"


# docs/cli.md, "Old spellings": | `command`, `command` | `old` ... | `new` ... | note |
def _old_spellings() -> list[tuple[str, str, str]]:
    text = (ROOT / "docs" / "cli.md").read_text()
    section = text.split("### Old spellings", 1)[1].split("\n#", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or not cells[1].startswith("`"):
            continue
        old = re.findall(r"`([^`]+)`", cells[1])[0].split()[0]
        new = re.findall(r"`([^`]+)`", cells[2])[0].split()[0]
        for command in re.findall(r"`([^`]+)`", cells[0]):
            rows.append((command, old, new))
    return rows


OLD = _old_spellings()


def _param(cmd: Any, flag: str) -> Any:
    return next((p for p in cmd.params if flag in p.opts), None)


@pytest.mark.parametrize("command, old, new", OLD, ids=[f"{c} {o}" for c, o, _ in OLD])
def test_every_documented_old_spelling_still_works(command, old, new):
    cmd = COMMANDS[command]
    was, now = _param(cmd, old), _param(cmd, new)
    assert was is not None and now is not None, (command, old, new)
    if was is not now:  # a clashing short flag: a hidden option the command merges into the new one
        assert was.hidden and was.help == f"Old spelling of {longs(now)[0]}.", (command, old)


def test_every_alias_in_the_code_is_documented():
    documented = {(c, o) for c, o, _ in OLD}
    assert len(documented) >= 8
    undocumented = []
    for name, cmd in COMMANDS.items():
        for p in options(cmd, hidden=True):
            undocumented += [(name, o) for o in p.opts if (name, o) not in documented]
        for p in options(cmd):
            undocumented += [(name, o) for o in longs(p)[1:] if (name, o) not in documented]
    assert not undocumented, f"aliases missing from docs/cli.md's old spellings: {undocumented}"


def test_run_dash_o_is_still_a_transport_option(capsys):
    from hexplan.cli import main

    arena = ROOT / "arenas" / "cluttered.yaml"
    for flag in ("-o", "-O", "--transport-opt"):
        assert main(["run", str(arena), "-p", "shortest-path", "-q", "-n", "1", flag, "x=1"]) == 2
        err = capsys.readouterr().err
        assert "not a sim option" in err, err


def test_import_dash_w_is_still_the_world(tmp_path, capsys):
    from hexplan.cli import main

    missing = main(["import", "cellworld", str(tmp_path)])
    assert missing == 2 and "--world" in capsys.readouterr().err
    both = main(["import", "cellworld", str(tmp_path), "-w", "a", "--world", "b"])
    assert both == 2 and "old spelling of --world" in capsys.readouterr().err
    # -w reaches the importer: an empty folder is not a cellworld checkout, whatever the world
    assert main(["import", "cellworld", str(tmp_path), "-w", "21_05"]) == 2
    assert main(["import", "cellworld", str(tmp_path), "--world", "21_05"]) == 2
    errs = capsys.readouterr().err.splitlines()
    assert len(errs) >= 2 and errs[0] == errs[-1]


@pytest.mark.parametrize("argv", [["--help"], ["plugins"], ["bench", "overhead", "--help"], ["validate", "--help"]])
def test_a_reader_that_has_gone_stops_a_command_quietly(argv):
    """``hexplan ... | head``: output into a pipe nobody reads ends with 141 (as SIGPIPE would), no traceback."""
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)  # the reader has gone before the first write
    try:
        done = subprocess.run([sys.executable, "-m", "hexplan", *argv], stdout=write, stderr=subprocess.PIPE, text=True,
                              timeout=120)
    finally:
        os.close(write)
    assert done.returncode == 141 and done.stderr == "", done.stderr
