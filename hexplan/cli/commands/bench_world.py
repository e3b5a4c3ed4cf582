"""``hexplan bench world``: world precomputation time, cold and cached, for 331 and 2,791 cells.

What it measures, and how, is :mod:`hexplan.bench.world` (callable from Python, returning plain data);
this module parses the command line and prints.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import typer

from hexplan.cli.groups import bench_app, plain_console, stderr
from hexplan.cli.options import split_commas
from hexplan.errors import InputError


@bench_app.command("world")
def bench_world(
    arena_files: list[Path] = typer.Option([], "--arena", callback=split_commas, help="Also time these arena files (repeatable)."),
    repeats: int = typer.Option(5, "--repeats", min=1, help="Repeats per timing (the median is printed)."),
    density: float = typer.Option(0.11, "--density", min=0.0, max=0.9, help="Obstacle density of the random arenas (21_05 has 0.11)."),
    first_ever: bool = typer.Option(True, "--first-ever/--no-first-ever", help="Also time a build with an empty numba cache (compiles every kernel)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
    large: bool = typer.Option(False, "--large/--no-large", help="Also time large arenas' fresh builds: wall and CPU seconds, peak RSS, cache size."),
    large_radius: list[str] = typer.Option(["60", "100"], "--large-radius", callback=split_commas, help="Radii of the large arenas, 1 to 100 (repeatable, or a comma list)."),
    large_repeats: int = typer.Option(1, "--large-repeats", min=1, help="Fresh builds per large arena (the median is printed)."),
    baseline: Path | None = typer.Option(None, "--baseline", help="A hexplan source tree to time too, alternating with this one (large arenas)."),
    only_large: bool = typer.Option(False, "--only-large", help="Time the large arenas alone (implies --large)."),
) -> None:
    """Time world precomputation, cold and cached, for radius 10 (331 cells) and radius 30 (2,791 cells);
    with ``--large``, a fresh process's build of radius 60 and 100 (time, peak memory, cache size)."""
    from hexplan.bench.world import large_worlds, measure

    if not 0.0 <= density <= 0.9:  # click's range lets nan through
        from hexplan.errors import ConfigError, Issue

        raise ConfigError([Issue("--density", 0, 0, "", f"must be within [0, 0.9], got {density}")])
    if baseline is not None and not (baseline / "hexplan" / "__init__.py").is_file():
        from hexplan.errors import InputError

        raise InputError(f"{baseline}: not a hexplan source tree (no hexplan/__init__.py)")
    radii = []
    for text in large_radius:
        if not text.isdigit() or not 1 <= int(text) <= 100:
            raise InputError(f"--large-radius {text}: not a whole number from 1 to 100")
        radii.append(int(text))
    large_rows = large_worlds(radii, density, large_repeats, baseline, lambda text: stderr.print(text)) if (large or only_large) else []
    if only_large:
        _print_large(large_rows, as_json)
        return
    cases = [("radius 10", {"radius": 10, "density": density, "seed": 1}),
             ("radius 30", {"radius": 30, "density": density, "seed": 1})]
    for f in arena_files:
        if not f.is_file():
            from hexplan.errors import InputError

            raise InputError(f"{f}: no such arena file")
        cases.append((str(f), {"file": str(f.resolve())}))
    rows = []
    for label, spec in cases:
        stderr.print(f"timing {label} ...")
        rows.append({"case": label, **measure(spec, repeats, first_ever)})
    targets = {"radius 10": {"cold_s": 0.2, "cached_s": 0.02}, "radius 30": {"cold_s": 10.0}}
    if as_json:
        out = {"cases": rows, "targets": targets, "cpu_count": os.cpu_count()}
        if large_rows:
            out["large"] = large_rows
            out["load_average"] = os.getloadavg()
        typer.echo(json.dumps(out, indent=2))
        return
    from rich.table import Table

    def ms(v: float | None) -> str:
        return "-" if v is None else f"{v * 1000:.1f}"

    table = Table("case", "cells", "obst.", "first ever ms", "numba start ms", "fresh proc. ms", "warm proc. ms", "cached (memory) ms", "cached (disk) ms",
                  title="world precomputation (median of repeats; the machine is shared, so timings are noisy)")
    for r in rows:
        table.add_row(r["case"], str(r["cells"]), str(r["obstacles"]), ms(r.get("first_ever_s")), ms(r["numba_start_s"]), ms(r["fresh_process_s"]),
                      ms(r["warm_process_s"]), ms(r["cached_memory_s"]), ms(r["cached_disk_s"]))
    plain_console().print(table)
    typer.echo("targets: radius 10 <= 200 ms cold and <= 20 ms cached; radius 30 <= 10,000 ms cold. "
               "'first ever' compiles every kernel (numba's start-up included); 'fresh proc.' is a new process "
               "with compiled kernels cached, after numba's start-up; 'warm proc.' the computation alone. "
               "Imports (not counted): " + ", ".join(f"{r['case']}: {r['import_s'] * 1000:.0f} ms" for r in rows) + ".")
    if large_rows:
        _print_large(large_rows, False)


def _print_large(rows: list[dict], as_json: bool) -> None:
    load = os.getloadavg()
    if as_json:
        typer.echo(json.dumps({"large": rows, "load_average": load, "cpu_count": os.cpu_count()}, indent=2))
        return
    from rich.table import Table

    table = Table("case", "version", "cells", "fresh build s", "CPU s", "peak RSS MB", "cache MB",
                  title="large arenas: a fresh process's first world (computed, cached, kernel view made)")
    for r in rows:
        table.add_row(r["case"], r["version"], str(r["cells"]), f"{r['build_s']:.2f}", f"{r['cpu_s']:.2f}",
                      f"{r['peak_rss_bytes'] / 1e6:.0f}", f"{r['cache_bytes'] / 1e6:.1f}")
    plain_console().print(table)
    typer.echo(f"targets: radius 60 <= 8 s fresh and <= 600 MB peak RSS; radius 100 builds. "
               f"Load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores "
               "(CPU s counts every thread; the machine is shared, so wall times are noisy).")
