"""``hexplan bench transport``: the Zenoh link's overhead per decision, and deadlines kept in real time.

What it measures, and how, is :mod:`hexplan.bench.transport` (callable from Python, returning plain data);
this module parses the command line and prints.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.groups import bench_app, stderr


@bench_app.command("transport")
def bench_transport(
    arena: Optional[Path] = typer.Option(None, "--arena", help="Arena file (default: the shipped cluttered arena)."),
    decisions: int = typer.Option(1000, "--decisions", min=1, help="Decisions per measurement."),
    branches: int = typer.Option(1000, "--branches", min=1, help="TLPPO branches per decision."),
    only: Optional[str] = typer.Option(None, "--only", help="overhead, sim-realtime or zenoh (default: all three)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Transport overhead per decision over Zenoh (p50/p99), and TLPPO deadline misses in real time."""
    from hexplan.bench.transport import deadlines, overhead
    from hexplan.errors import HexplanError, InputError
    from hexplan.shipped import shipped_arena

    if arena is None:
        arena = shipped_arena("cluttered")
    if not arena.is_file():
        raise InputError(f"{arena}: no such arena file")
    parts = ("overhead", "sim-realtime", "zenoh")
    if only is not None and only not in parts:
        raise HexplanError(f"--only {only!r}: expected one of {', '.join(parts)}")
    report: dict[str, Any] = {"arena": str(arena)}
    if only in (None, "overhead"):
        stderr.print(f"overhead: {decisions} decisions against a lockstep rig over Zenoh...")
        report["overhead"] = overhead(arena, decisions)
    if only in (None, "sim-realtime"):
        stderr.print(f"sim-realtime: TLPPO {branches} branches, {decisions} decisions at real speed...")
        report["sim_realtime"] = deadlines(arena, "sim-realtime", branches, decisions, {})
    if only in (None, "zenoh"):
        stderr.print(f"zenoh: TLPPO {branches} branches, {decisions} decisions against the rig emulator...")
        from hexplan_plugins.transports._rig_process import RigProcess  # the zenoh plugin's rig

        rig = RigProcess(arena)
        try:
            report["zenoh"] = deadlines(arena, "zenoh", branches, decisions, {"connect": rig.endpoint})
        finally:
            report["zenoh_rig_faults"] = rig.stop().get("faults", {})
    if as_json:
        typer.echo(json.dumps(report))
        return
    lines = [f"arena {arena}"]
    if "overhead" in report:
        o = report["overhead"]
        lines.append(f"zenoh transport overhead per decision: p50 {o['p50_ms']:.3f} ms  p99 {o['p99_ms']:.3f} ms  max {o['max_ms']:.3f} ms"
                     f"  ({o['decisions']} decisions; target p99 <= 5 ms)")
    for key in ("sim_realtime", "zenoh"):
        if key in report:
            d = report[key]
            lines.append(f"{d['transport']}: TLPPO {d['branches']} branches, {d['decisions']} decisions in {d['episodes']} episodes: "
                         f"{d['deadline_misses']} missed {d['period_ms']:.0f} ms deadlines (target 0), {d['late_decisions']} late decisions; "
                         f"decision p50 {d['decision_p50_ms']:.2f} ms p99 {d['decision_p99_ms']:.2f} ms max {d['decision_max_ms']:.2f} ms")
    typer.echo("\n".join(lines))
