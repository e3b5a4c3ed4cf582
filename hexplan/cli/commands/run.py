"""``hexplan run ARENA --planner NAME``: play episodes and report survival and decision times."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.groups import app, say, stderr
from hexplan.cli.options import KEY_VALUE, merge_old, old_spelling
from hexplan.errors import ConfigError, Issue, did_you_mean


def parse_options(pairs: list[str], flag: str = "--transport-opt") -> dict[str, Any]:
    """``key=value`` pairs -> a dict; every malformed pair reported at once.

    Values are read as ``--set`` values are (YAML 1.2 numbers, bounded depth and aliases), except that
    what looks like a world name (``21_05``: digits joined by underscores) stays text.
    """
    import re

    from hexplan.arena.yaml_positions import parse_yaml, plain

    out: dict[str, Any] = {}
    issues = []
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            issues.append(Issue(flag, 0, 0, pair, "expected key=value"))
            continue
        if re.fullmatch(r"\d+(?:_\d+)+", text.strip()):
            out[key] = text.strip()
            continue
        try:
            out[key] = plain(parse_yaml(text, flag)) if text.strip() else None
        except ConfigError as exc:
            problem = exc.issues[0].message if exc.issues else "not valid YAML"
            issues.append(Issue(flag, 0, 0, key, f"the value {text!r}: {problem}"))
    if issues:
        raise ConfigError(issues)
    return out


def check_transport_options(transport: str, options: dict[str, Any], flags: dict[str, str]) -> None:
    """Every option must be a parameter of the transport (its params dataclass), of the right type.

    ``flags`` names where each key came from (``--connect``, ``--listen``; others ``--transport-opt``).
    Options override ``plugins.<transport>`` and are checked as that section is, one key at a time.
    """
    import dataclasses
    from types import SimpleNamespace

    from hexplan.arena.params import build_params
    from hexplan.plugins import registry

    params_type = registry().get("transport", transport).params_type
    if params_type is None or not dataclasses.is_dataclass(params_type):
        return  # a transport without declared parameters takes its options as it likes
    fields = [f.name for f in dataclasses.fields(params_type) if f.init]
    issues = []
    for key, value in options.items():
        flag = flags.get(key, "--transport-opt")
        if key not in fields:
            issues.append(Issue(flag, 0, 0, key, f"not a {transport} option{did_you_mean(key, fields)}; "
                                                f"it takes: {', '.join(fields) or '(none)'}"))
            continue
        try:
            build_params(params_type, {key: value}, transport, SimpleNamespace(source=flag, locations={}))
        except ConfigError as exc:
            issues.extend(Issue(flag, 0, 0, key, i.message.removeprefix(f"{key}: ")) for i in exc.issues)
    if issues:
        raise ConfigError(issues)


def make_budget(branches: int | None, ms: float | None):
    """A :class:`Budget` from ``--budget`` and ``--budget-ms`` (100 branches when neither is given)."""
    from hexplan.components import Budget, budget_problems

    issues = [Issue("--budget", 0, 0, "", m) for m in budget_problems(branches, None)]
    issues += [Issue("--budget-ms", 0, 0, "", m) for m in budget_problems(None, ms)]
    if issues:
        raise ConfigError(issues)
    if branches is None and ms is None:
        branches = 100
    return Budget(branches=branches, ms=ms)


#: Exit status of a run that finished with interrupted episodes (docs/cli.md).
INTERRUPTED_EPISODES = 3


@app.command("run")
def run_command(
    arena: Path = typer.Argument(..., help="Arena file (YAML).", show_default=False),
    planner: str = typer.Option("tlppo", "--planner", "-p", metavar="NAME", help="Planner name (see `hexplan plugins`)."),
    episodes: int = typer.Option(10, "--episodes", "-n", min=1, metavar="N", help="Number of episodes."),
    seed: int = typer.Option(0, "--seed", min=0, metavar="N", help="Run seed: episode i is seeded from (seed, i) alone."),
    first: int = typer.Option(0, "--first-episode", min=0, metavar="K", help="Index of the first episode (replay episode k alone with --first-episode k -n 1)."),
    budget: Optional[int] = typer.Option(None, "--budget", "-b", metavar="N", help="Branches per decision (default 100 when --budget-ms is not given)."),
    budget_ms: Optional[float] = typer.Option(None, "--budget-ms", metavar="MS", help="Milliseconds per decision (with --budget: whichever ends first)."),
    belief: str = typer.Option("particle", "--filter", "-f", metavar="NAME", help="Belief filter name."),
    transport: str = typer.Option("sim", "--transport", "-t", metavar="NAME", help="Transport name (sim: lockstep simulation)."),
    connect: Optional[str] = typer.Option(None, "--connect", metavar="ENDPOINT", help="Endpoint for the transport to connect to (e.g. tcp/127.0.0.1:7447)."),
    listen: Optional[str] = typer.Option(None, "--listen", metavar="ENDPOINT", help="Endpoint for the transport to listen on."),
    transport_opts: list[str] = typer.Option([], "--transport-opt", "-O", metavar=KEY_VALUE, help="Option for the transport (repeatable; value parsed as YAML)."),
    transport_opts_old: list[str] = old_spelling("-o", "--transport-opt", []),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter (repeatable), e.g. rules=cellworld-2022 or plugins.tlppo.horizon=50."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout instead of the text summary."),
    log: Optional[Path] = typer.Option(None, "--log", metavar="FILE", help="JSON-lines episode log, one record per step, flushed as it goes."),
    quiet: bool = typer.Option(False, "--quiet", "-q", "--no-progress", help="No progress bar."),
    view: bool = typer.Option(False, "--view", help="Serve a live view of the run (the `hexplan view` page, updated as it plays) on --view-host:--view-port."),
    view_port: int = typer.Option(8765, "--view-port", min=0, max=65535, help="Port of the live view (0: any free port; the URL is printed)."),
    view_host: str = typer.Option("127.0.0.1", "--view-host", help="Interface of the live view: another than 127.0.0.1 exposes the run to the network, with no authentication."),
) -> None:
    """Play episodes of a planner on an arena; print survival (95% Wilson interval), outcomes and decision times."""
    from hexplan.agent import EpisodeLog, LogWriteError, Session, model_record, summarize
    from hexplan.arena import load_arena, parse_overrides

    overrides = parse_overrides(sets)
    options = parse_options(merge_old(transport_opts, transport_opts_old, "-o", "--transport-opt"))
    if connect is not None:
        options["connect"] = connect
    if listen is not None:
        options["listen"] = listen
    check_transport_options(transport, options, {k: f"--{k}" for k, v in (("connect", connect), ("listen", listen)) if v is not None})
    the_budget = make_budget(budget, budget_ms)
    loaded = load_arena(arena, overrides)
    from hexplan.warmup import CompileNotice

    notice = CompileNotice(f"the kernels of {planner}, {belief} and {loaded.predator.plugin}",
                           lambda text: stderr.print(text, markup=False, highlight=False, soft_wrap=True))
    with notice:  # building the world and the first decision compile (or load) the kernels, before any clock starts
        session = Session(loaded, planner, the_budget, filter=belief, transport=transport, transport_options=options, overrides=overrides)
        try:
            session.warm_up()
        except BaseException:
            session.close()
            raise
    _print_warnings(session)
    episode_log = live = None
    try:
        if view:
            from hexplan.view import LiveView

            live = LiveView(view_host, view_port, source=str(log or arena))
            stderr.print(f"live view: {live.url}", soft_wrap=True)
        if log is not None or live is not None:
            episode_log = EpisodeLog(log, [live.publish] if live is not None else [])
    except BaseException as exc:
        session.close()
        if live is not None:
            live.close()
        if isinstance(exc, OSError):
            raise LogWriteError(f"{log}: cannot write the log: {exc.strerror or exc}") from None
        raise

    results: list[dict[str, Any]] = []
    progress = None
    if not quiet:
        from hexplan.cli.progress import Progress

        progress = Progress(stderr, f"{planner} on {loaded.name}", episodes)
    outcomes = {"goal": 0, "capture": 0, "timeout": 0, "interrupted": 0}

    def on_step(index: int, step: int) -> None:
        if progress is not None:
            progress.update(status=f"episode {index} step {step}")

    def on_episode(result: dict[str, Any]) -> None:
        results.append(result)
        outcomes[result["outcome"]] = outcomes.get(result["outcome"], 0) + 1
        if progress is not None:
            progress.update(advance=1, status=f"goal {outcomes['goal']} capture {outcomes['capture']} timeout {outcomes['timeout']}")

    interrupted = False
    log_failed: LogWriteError | None = None
    try:
        if progress is not None:
            progress.start()
        session.play(seed, range(first, first + episodes), episode_log, on_step, on_episode)
    except KeyboardInterrupt:
        interrupted = True
    except LogWriteError as exc:  # the summary of the finished episodes is still printed
        log_failed = exc
    finally:
        if progress is not None:
            progress.stop()
        if episode_log is not None:
            episode_log.close()
        if live is not None:
            live.close()
            if live.error:
                say("warning", f"the live view stopped during the run: {live.error}")
        session.close()

    summary = summarize(results)
    report = {
        "arena": loaded.name, "source": str(arena), "rules": loaded.rules, "planner": planner,
        "budget": {"branches": the_budget.branches, "ms": the_budget.ms}, "filter": belief, "transport": transport,
        "seed": seed, "first_episode": first, "requested": episodes, **summary,
        "not_played": episodes - len(results), "stopped_by_ctrl_c": interrupted,
        "faults": _total_faults(results), "log": str(log) if log is not None else None,
        **({"model": model_record(loaded)} if loaded.model_differs else {}),
        "results": [{**{k: r[k] for k in ("episode", "seed", "outcome", "steps", "longest_wait", "ms_p50", "ms_p99")},
                     **{k: r[k] for k in ("reason", "health", "belief") if k in r}} for r in results],
    }
    learned = [r["belief"]["learned"] for r in results if isinstance(r.get("belief"), dict) and "learned" in r["belief"]]
    if learned:  # a belief that learns the predator's parameters (BeliefFilter.end_episode): where it ended
        report["learned"] = learned[-1]
    if as_json:
        typer.echo(json.dumps(report, default=str))
    else:
        _print_summary(report)
    if log_failed is not None:
        raise log_failed
    if interrupted:
        stderr.print(f"interrupted after {len(results)} of {episodes} episodes" + (f"; the log {log} is complete up to here" if log else ""),
                     highlight=False, soft_wrap=True)
        raise typer.Exit(130)
    cut = [r["episode"] for r in results if r["outcome"] == "interrupted"]
    if cut:
        # the link was lost or the rig stopped the episode: the run is not the experiment asked for
        stderr.print(f"{len(cut)} of {len(results)} episodes were interrupted (episodes {', '.join(map(str, cut[:10]))}"
                     f"{', ...' if len(cut) > 10 else ''}): see their fault counters" + (f" in {log}" if log else ""),
                     highlight=False, markup=False, soft_wrap=True)
        reasons = [f"episode {r['episode']}: {r['reason']}" for r in results if r["outcome"] == "interrupted" and r.get("reason")]
        for line in reasons[:10]:
            stderr.print(f"  {line}", highlight=False, markup=False, soft_wrap=True)
        raise typer.Exit(INTERRUPTED_EPISODES)


def _print_warnings(session: Any) -> None:
    """The arena's warnings (as ``hexplan validate`` gives them) and what the planner added, once, on stderr."""
    from hexplan.agent import planner_setup
    from hexplan.lint import arena_warnings, cell_list

    problem = session.problem
    warnings = arena_warnings(problem.arena, problem.world)
    for w in warnings:
        stderr.print(str(w), soft_wrap=True)
    added = planner_setup(session.planner).get("forward_options")
    if added and not any("lppo.forward added" in w.message for w in warnings):
        cells = sorted({int(c) for c, _ in added})
        stderr.print(f"note: {session.names['planner']} added a way forward to the goal at {len(cells)} cells "
                     f"({cell_list(cells)}); the log's header lists them (planner_setup.forward_options)", soft_wrap=True)


def _total_faults(results: list[dict[str, Any]]) -> dict[str, int]:
    total: dict[str, int] = {}
    for r in results:
        for k, v in (r.get("faults") or {}).items():
            total[k] = total.get(k, 0) + int(v)
    return total


def _fmt_ms(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f} ms" if x < 10 else f"{x:.1f} ms"


def _print_summary(r: dict[str, Any]) -> None:
    b = r["budget"]
    budget = " + ".join(s for s in (f"{b['branches']} branches" if b["branches"] else "", f"{b['ms']} ms" if b["ms"] else "") if s)
    lo, hi = r["interval"]
    lines = [
        f"arena {r['arena']} (rules {r['rules']}), planner {r['planner']}, budget {budget}, filter {r['filter']}, "
        f"transport {r['transport']}, seed {r['seed']}",
        *([f"model  the planners' predator is not the world's: " + ", ".join(
            f"{k} {w} (world) / {m} (model)" for k, (w, m) in r["model"]["differs"].items())] if r.get("model") else []),
        f"survival  {r['survival']:.3f}  ({r['survived']}/{r['episodes']})  95% Wilson interval [{lo:.3f}, {hi:.3f}]"
        if r["episodes"] else "survival  n/a (no episode finished)",
        f"captures  {r['captures']}   timeouts  {r['timeouts']}" + (f"   interrupted  {r['interrupted']}" if r["interrupted"] else ""),
        f"decision time  p50 {_fmt_ms(r['ms_p50'])}   p99 {_fmt_ms(r['ms_p99'])}   ({r['decisions']} decisions)",
    ]
    if r.get("learned"):
        lines.append("learned  " + "   ".join(
            f"{k} {v['mean']:.3g} [{v['interval'][0]:g}, {v['interval'][1]:g}]" for k, v in r["learned"].items()
            if isinstance(v, dict)) + "   (the belief's posterior mean and 95% interval at the last episode's end)")
    faults = {k: v for k, v in r["faults"].items() if v}  # counters that stayed at zero say nothing
    if faults:
        lines.append("faults  " + "   ".join(f"{k} {v}" for k, v in sorted(faults.items())))
    if r["log"]:
        lines.append(f"log  {r['log']}")
    typer.echo("\n".join(lines))
