"""``hexplan bench arenas``: a generated suite of arenas, and how TLPPO, POMCP and the shortest path fare on each.

What it computes lives in :mod:`hexplan.bench.arenas` (the suite, the episodes, the paired tests and
Holm's correction); this command parses, shows progress and prints.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.groups import bench_app, plain_console, stderr
from hexplan.errors import InputError


@bench_app.command("arenas")
def bench_arenas(
    out: Path = typer.Option(Path("bench-arenas.jsonl"), "--out", "-o", help="Results file (JSON lines; a rerun resumes it)."),
    arenas_dir: Optional[Path] = typer.Option(None, "--arenas-dir", help="Where the suite's arena files go (default: beside --out)."),
    count: int = typer.Option(60, "--count", min=1, help="Arenas in the suite."),
    suite_seed: int = typer.Option(0, "--suite-seed", min=0, help="Seed of the suite's arenas."),
    episodes: int = typer.Option(100, "--episodes", "-n", min=1, help="Episodes per planner and arena."),
    pomcp_episodes: Optional[int] = typer.Option(None, "--pomcp-episodes", min=1, help="Episodes of POMCP per arena (default: --episodes); it is the slowest."),
    sets: list[str] = typer.Option([], "--set", metavar="KEY=VALUE", help="Override a key of every arena (repeatable), e.g. plugins.particle.particles=250."),
    seed: int = typer.Option(0, "--seed", min=0, help="Run seed of the episodes."),
    budget: int = typer.Option(100, "--budget", "-b", min=1, help="Branches per decision of TLPPO and POMCP."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w", help="Worker processes (default: one per core; 0: this process)."),
    stall_steps: int = typer.Option(30, "--stall-steps", min=1, help="A wait this long, unseen and without progress, is a stall."),
    markdown_out: Optional[Path] = typer.Option(None, "--markdown", help="Also write the table as Markdown."),
    plot_out: Optional[Path] = typer.Option(None, "--plot", help="Also write the gain-against-density figure (PNG, PDF or SVG)."),
    as_json: bool = typer.Option(False, "--json", help="The report as one JSON object on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", "--no-progress", help="No progress bar on stderr."),
) -> None:
    """Survival of TLPPO, POMCP and the shortest path on a generated suite of arenas (resumable).

    Each planner is compared with the shortest path on the same episodes: McNemar's exact test per
    arena, and Holm's correction over the suite beside the raw p-values.
    """
    from hexplan.arena import parse_overrides
    from hexplan.bench import arenas as bench
    from hexplan.sweep import make_executor

    plain = out.with_suffix("") if out.suffix == ".gz" else out  # the stored records are kept gzipped
    folder = arenas_dir or plain.with_name(plain.stem + "-arenas")
    parse_overrides(sets)  # bad pairs are reported before anything runs
    settings = bench.settings_of(count, suite_seed, episodes, pomcp_episodes, seed, budget, sets)
    header, done = bench.read_results(out)
    bench.check_settings(out, header, settings)
    stderr.print(f"writing {count} arenas to {folder}", soft_wrap=True)
    rows = bench.prepare_suite(count, suite_seed, folder)
    chunks = bench.chunks_to_play(rows, settings, done)
    total = sum(len(c) for c in chunks)
    stderr.print(f"{len(done)} episodes already in {out}; {total} to play", soft_wrap=True)
    if chunks:
        if out.suffix == ".gz":
            raise InputError(f"--out {out} is a compressed archive: gunzip it to play the {total} missing episodes into it")
        from hexplan.cli.progress import Progress

        executor = make_executor("local", {} if workers is None else {"workers": workers})
        progress = Progress(stderr, "episodes", total)
        try:
            if not quiet:
                progress.start()
            bench.play(out, chunks, header, settings, executor, done, lambda results: progress.update(advance=len(results)))
        except KeyboardInterrupt:
            stderr.print(f"interrupted: {out} keeps every finished chunk; rerun the same command to resume", soft_wrap=True)
            raise typer.Exit(130) from None
        finally:
            progress.stop()
            executor.close()
    report = bench.analyse(rows, done, stall_steps)
    command = bench.command_line(count, suite_seed, episodes, pomcp_episodes, sets, seed, budget, out)
    if markdown_out is not None:
        markdown_out.write_text(bench.markdown(report, command), encoding="utf-8")
        stderr.print(f"wrote {markdown_out}", soft_wrap=True)
    if plot_out is not None:
        bench.plot(report, plot_out)
        stderr.print(f"wrote {plot_out}", soft_wrap=True)
    if as_json:
        typer.echo(json.dumps(report, default=float))
        return
    _print(report)


def _print(report: dict[str, Any]) -> None:
    from rich.table import Table

    from hexplan.bench.arenas import BASELINE, survival_text

    table = Table("arena", "density", "rules", "speed", "lppo", "SP", "TLPPO", "POMCP", "SP/T only", "p(T<SP)", "Holm", "stalls T/P")
    for e in report["arenas"]:
        t, p = e["tlppo"], e["pomcp"]
        table.add_row(e["arena"], f"{e['density']:.2f}", e["rules"], f"{e['speed']:.1f}",
                      f"{e['centrality'][:3]} {e['select']} {e['options'][:3]}", survival_text(e[BASELINE]), survival_text(t), survival_text(p),
                      f"{t['only_base']}/{t['only_mine']}", f"{t['p_worse']:.3f}", f"{t['p_worse_holm']:.3f}", f"{t['stalls']}/{p['stalls']}")
    plain_console(width=180).print(table)
    typer.echo(f"tests: {report['test']}")
    for planner, s in report["suite"].items():
        lo, hi = s["interval"]
        typer.echo(f"{planner}: mean gain over shortest path {s['mean_gain']:+.3f} [{lo:+.3f}, {hi:+.3f}] over {s['arenas']} arenas; "
                   f"significantly worse (p < {report['alpha']:g}) on {len(s['significantly_worse'])}: {', '.join(s['significantly_worse']) or 'none'}; "
                   f"after Holm over {s['tests']} arenas on {len(s['significantly_worse_holm'])}: {', '.join(s['significantly_worse_holm']) or 'none'}")
