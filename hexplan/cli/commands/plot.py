"""``hexplan plot``: the paper's figures from sweep results (Fig. 3a, 3b and 4).

- survival against branches per move, log axis, 95% Wilson intervals and the mice's 0.86 (Fig. 3a);
  a planner swept at one budget only (a baseline such as ``shortest-path``) is drawn as a level;
- decision time against branches, median and p99, with the 150 ms real-time limit (Fig. 3b);
- survival in real time (Fig. 4): the points played on a clock (``--transport sim-realtime``, or a
  variant's ``transport=...``: a late decision costs the prey its move), with the share of decisions
  that came late. A sweep with no such point gets, in that panel's place, the lockstep estimate: per
  planner the largest budget whose p99 decision time fits the limit, and any time-budgeted lockstep
  point (``150ms``), titled as what it is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence

import typer

from hexplan.cli.groups import app, stderr
from hexplan.cli.options import split_commas
from hexplan.paper import DEADLINE_MS, MICE_SURVIVAL, PAPER_BRANCHES

SUFFIXES = ("survival", "time", "realtime")


def _name(planner: str, variant: str) -> str:
    return planner + (f" ({variant})" if variant else "")


def draw_survival(ax: Any, summary: dict[str, Any], paper: bool = False) -> None:
    from hexplan.sweep import curves

    level = summary["level"]
    for (planner, variant), curve in curves(summary["rows"]).items():
        if len(curve) == 1:  # one budget only (a baseline such as shortest-path): a reference level
            r = curve[0]
            ax.axhline(r["survival"], ls=":", lw=1.2, color="0.45")
            ax.text(0.0, r["survival"], f" {_name(planner, variant)} {r['survival']:.2f}", transform=ax.get_yaxis_transform(),
                    va="bottom", ha="left", color="0.35", fontsize=7)
            continue
        x = [r["branches"] for r in curve]
        y = [r["survival"] for r in curve]
        err = [[r["survival"] - r["ci_low"] for r in curve], [r["ci_high"] - r["survival"] for r in curve]]
        ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=2, lw=1.5, label=_name(planner, variant))
        most = max(r["episodes"] for r in curve)
        for r in curve:
            if r["episodes"] < most:  # a point the sweep did not finish
                ax.annotate(f"n={r['episodes']}", (r["branches"], r["ci_low"]), textcoords="offset points", xytext=(0, -10),
                            ha="center", fontsize=7)
    ax.axhline(level, color="0.3", ls="--", lw=1)
    ax.text(1.0, level, f" mice {level:.2f}", transform=ax.get_yaxis_transform(), va="bottom", ha="right", color="0.3", fontsize=8)
    if paper:
        for planner, b in PAPER_BRANCHES.items():
            ax.axvline(b, color="0.6", ls=":", lw=1)
            ax.text(b, 0.02, f" paper {planner}", rotation=90, va="bottom", ha="right", color="0.5", fontsize=7)
    ax.set_xscale("log")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("branches per move")
    ax.set_ylabel("survival (95% Wilson interval)")
    ax.set_title("survival vs branches (Fig. 3a)", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")


def draw_time(ax: Any, summary: dict[str, Any]) -> None:
    from hexplan.sweep import curves

    deadline = summary["deadline_ms"]
    for (planner, variant), curve in curves(summary["rows"]).items():
        pts = [r for r in curve if r["decision_p50_ms"] is not None]
        if len(curve) == 1:  # a baseline: its time says nothing about branches
            continue
        x = [r["branches"] for r in pts]
        line = ax.plot(x, [r["decision_p50_ms"] for r in pts], marker="o", ms=4, lw=1.5, label=f"{_name(planner, variant)} p50")[0]
        ax.plot(x, [r["decision_p99_ms"] for r in pts], ls="--", lw=1, color=line.get_color(), label=f"{_name(planner, variant)} p99")
    ax.axhline(deadline, color="firebrick", ls="--", lw=1)
    ax.text(1.0, deadline, f"{deadline:g} ms real-time limit ", transform=ax.get_yaxis_transform(), va="bottom", ha="right", color="firebrick", fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("branches per move")
    ax.set_ylabel("decision time (ms)")
    ax.set_title("decision time vs branches (Fig. 3b)", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")


def realtime_bars(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The bars of Fig. 4: label, survival, interval, what budget it was and, in real time, the late share.

    Real-time points when the summary has any (``summary["real_time"]``); otherwise the lockstep
    estimate (:func:`lockstep_bars`).
    """
    real = summary.get("real_time") or []
    if not real:
        return lockstep_bars(summary)
    return [{"label": f"{_name(r['planner'], r['variant'])}\n{r['budget']} br", "note": f"{100 * r['late_share']:.0f}% late", **r} for r in real]


def lockstep_bars(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Per lockstep curve the largest budget whose p99 fits the limit, and any time-budgeted lockstep point."""
    from hexplan.sweep import is_real_time

    bars = []
    for c in summary["curves"]:
        fit = c["fits_deadline"]
        if fit is not None:
            bars.append({"label": _name(c["planner"], c["variant"]), "note": f"{fit['branches']} br", **fit})
    for r in summary["rows"]:
        if r["ms"] is not None and not is_real_time(r):
            bars.append({"label": _name(r["planner"], r["variant"]), "note": r["budget"], **r})
    return bars


def draw_realtime(ax: Any, summary: dict[str, Any]) -> None:
    real = bool(summary.get("real_time"))
    bars = realtime_bars(summary)
    x = range(len(bars))
    y = [b["survival"] for b in bars]
    err = [[b["survival"] - b["ci_low"] for b in bars], [b["ci_high"] - b["survival"] for b in bars]]
    ax.bar(x, y, width=0.6, yerr=err, capsize=3, color=[f"C{i % 10}" for i in x], alpha=0.85)
    ax.set_xlim(-0.6, max(len(bars), 3) - 0.4)
    crowded = len(bars) > 5  # notes side by side would overlap: write them upright
    for i, b in enumerate(bars):
        ax.text(i, min(1.0, b["ci_high"]) + 0.02, b["note"], ha="center", va="bottom", fontsize=7, rotation=90 if crowded else 0)
    ax.axhline(summary["level"], color="0.3", ls="--", lw=1)
    ax.set_xticks(list(x), [b["label"] for b in bars], rotation=30 if crowded else 20, ha="right", fontsize=7 if crowded else 8)
    ax.set_ylim(0, 1.25 if crowded else 1.1)
    ax.set_ylabel("survival")
    if real:
        ax.set_title("survival in real time (Fig. 4)", fontsize=10)
    else:  # no point was played on a clock: say that this is an estimate from lockstep episodes
        ax.set_title(f"lockstep estimate: budget with p99 <= {summary['deadline_ms']:g} ms (no real-time runs)", fontsize=9)
    if not bars:
        ax.text(0.5, 0.5, "no budget fits the limit", transform=ax.transAxes, ha="center")


def plot_summary(summary: dict[str, Any], out: Path, separate: bool = False, title: str | None = None, paper: bool = False) -> list[Path]:
    """Write the figures; one file of three panels, or ``<stem>-survival``, ``-time`` and ``-realtime``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawers = (lambda ax: draw_survival(ax, summary, paper), lambda ax: draw_time(ax, summary), lambda ax: draw_realtime(ax, summary))
    out.parent.mkdir(parents=True, exist_ok=True)
    written = []
    if separate:
        for suffix, draw in zip(SUFFIXES, drawers):
            fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
            draw(ax)
            if title:
                fig.suptitle(title, fontsize=10)
            path = out.with_name(f"{out.stem}-{suffix}{out.suffix or '.png'}")
            fig.savefig(path, dpi=130)
            plt.close(fig)
            written.append(path)
        return written
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), constrained_layout=True)
    for ax, draw in zip(axes, drawers):
        draw(ax)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return [out]


def summary_of(records: Sequence[dict[str, Any]], level: float, deadline_ms: float) -> dict[str, Any]:
    """The summary of episode ``records``, planners in the order they first appear."""
    from hexplan.sweep import report, summarize

    planners = list(dict.fromkeys(r["planner"] for r in records))
    return report(summarize(records, planners=planners), level, deadline_ms)


def load_records(results: Sequence[Path], variants: Sequence[str] = (), planners: Sequence[str] = ()) -> list[dict[str, Any]]:
    """The episode records of ``results``; only those of ``variants`` ("-": none) and ``planners`` when given."""
    from hexplan.sweep import SweepError, iter_records

    records = list(iter_records(results))
    if planners:
        present_planners = sorted({r["planner"] for r in records})
        records = [r for r in records if r["planner"] in planners]
        if not records:
            raise SweepError(f"no episodes of planner(s) {', '.join(planners)}; the results have: {', '.join(present_planners)}")
    if variants:
        wanted = {"" if v == "-" else v for v in variants}
        present = sorted({r.get("variant", "") or "-" for r in records})
        records = [r for r in records if r.get("variant", "") in wanted]
        if not records:
            raise SweepError(f"no episodes of variant(s) {', '.join(variants)}; the results have: {', '.join(present)}")
    if not records:
        raise SweepError(f"no episodes in {', '.join(str(r) for r in results)}")
    streams: dict[tuple[str, str, str], set[str]] = {}
    for r in records:
        streams.setdefault((r["planner"], r.get("variant", ""), str(r["budget"])), set()).add(r.get("seeds", ""))
    mixed = sorted(k for k, v in streams.items() if len(v) > 1)
    if mixed:  # a point of tuning and confirmation episodes would report a tuned setting on the episodes it was chosen on
        names = ", ".join(f"{p}{' (' + v + ')' if v else ''} at {b}" for p, v, b in mixed[:5])
        raise SweepError(f"the results mix tuning and confirmation (sweep --confirm) episodes of the same point(s): {names}; "
                         "plot the confirmation file on its own")
    return records


#: What the Δ of a by-budget table is, printed under it (the doc tables copy it).
PAIRED_NOTE = ("Δ: survival minus the row above's, over the episodes both played from the same seeds (`--common-seeds`), "
               "with its 95% interval for paired proportions (Newcombe 1998, method 10); p: McNemar's exact test, two-sided, "
               "on the episodes only one of the two survived; Holm: p adjusted by Holm's step-down correction over the {m} "
               "comparisons of this table.")


def budget_grid(summary: dict[str, Any], budgets: Sequence[str], variants: Sequence[str] = (),
                records: Sequence[dict[str, Any]] = ()) -> str:
    """A Markdown table: one row per (planner, variant), in ``variants`` order when given, one column
    per budget, each cell survival with its 95% interval and episodes (an ablation's table).

    Given the episode ``records``, a cell whose episodes share seeds with the row above's (a sweep
    with ``--common-seeds``) adds the paired difference from that row, its paired interval, McNemar's
    exact p and that p after Holm's correction over every comparison of the table:
    ``Δ +0.030 [+0.004, +0.058], p 0.03, Holm 0.4`` (:data:`PAIRED_NOTE` under the table says so).
    """
    from hexplan.stats import holm
    from hexplan.sweep import paired_difference, record_transport

    episodes: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for r in records:
        episodes.setdefault((r["planner"], r.get("variant", ""), record_transport(r), str(r["budget"])), []).append(r)
    rows = summary["rows"]
    order = {("" if v == "-" else v): i for i, v in enumerate(variants)}
    keys = sorted(dict.fromkeys((r["planner"], r["variant"], r.get("transport", "sim")) for r in rows),
                  key=lambda k: (order.get(k[1], len(order)), k[0], k[2]))
    cell = {(r["planner"], r["variant"], r.get("transport", "sim"), r["budget"]): r for r in rows}
    above: dict[str, tuple[str, str, str]] = {}
    grid: list[tuple[tuple[str, str, str], list[tuple[dict[str, Any] | None, dict[str, Any] | None]]]] = []
    for planner, variant, transport in keys:
        cells = []
        for b in budgets:
            r = cell.get((planner, variant, transport, b))
            prev = above.get(planner)
            d = None
            if r is not None and prev is not None:
                d = paired_difference(episodes.get((*prev, b), ()), episodes.get((planner, variant, transport, b), ()))
                if d is not None and d["pairs"] != r["episodes"]:
                    d = None  # not every episode pairs up: not a paired comparison of the point
            cells.append((r, d))
        above[planner] = (planner, variant, transport)
        grid.append(((planner, variant, transport), cells))
    tests = [d for _, cells in grid for _, d in cells if d is not None]
    for d, adjusted in zip(tests, holm([d["p"] for d in tests])):
        d["p_holm"] = adjusted
    lines = ["| planner | variant | " + " | ".join(f"{b} branches" for b in budgets) + " |",
             "|---|---|" + "---|" * len(budgets)]
    for (planner, variant, transport), cells in grid:
        texts = []
        for r, d in cells:
            text = "-" if r is None else f"{r['survival']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}] (n={r['episodes']})"
            if d is not None:
                text += f"; Δ {d['difference']:+.3f} [{d['low']:+.3f}, {d['high']:+.3f}], p {_p(d['p'])}, Holm {_p(d['p_holm'])}"
            texts.append(text)
        if any(t != "-" for t in texts):
            name = (variant or "-") + ("" if transport == "sim" else f" ({transport})")
            lines.append(f"| {planner} | {name} | " + " | ".join(texts) + " |")
    if tests:
        lines += ["", PAIRED_NOTE.format(m=len(tests))]
    return "\n".join(lines)


def _p(p: float) -> str:
    """A p-value to two significant digits (1 as 1)."""
    return "1" if p >= 0.9995 else f"{p:.2g}" if p >= 0.001 else f"{p:.1e}"


@app.command("plot")
def plot_command(
    results: list[Path] = typer.Argument(..., help="Sweep results file(s); points of several files are merged."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Figure file (.png, .svg, .pdf): three panels in one figure."),
    separate: bool = typer.Option(False, "--separate", help="Three files instead: <stem>-survival, <stem>-time, <stem>-realtime."),
    level: float = typer.Option(MICE_SURVIVAL, "--level", help="Survival to compare with (the mice's, in the paper)."),
    deadline_ms: float = typer.Option(DEADLINE_MS, "--deadline-ms", help="Real-time limit per decision."),
    title: Optional[str] = typer.Option(None, "--title", help="Figure title."),
    paper: bool = typer.Option(False, "--paper", help="Mark the paper's branches for 0.86 (TLPPO ~100, POMCP ~175,000)."),
    table: bool = typer.Option(False, "--table", help="Also print the summary table on stdout."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as one JSON object on stdout."),
    markdown: bool = typer.Option(False, "--markdown", help="Print the summary as a Markdown table on stdout."),
    variant: list[str] = typer.Option([], "--variant", callback=split_commas, help="Only these variants' points (repeatable or a comma list; '-' for the unnamed one)."),
    planner: list[str] = typer.Option([], "--planner", "-p", callback=split_commas, help="Only these planners' points (repeatable or a comma list)."),
    by_budget: list[str] = typer.Option([], "--by-budget", callback=split_commas,
                                        help="Print a Markdown table with a column per budget (repeat, or a comma list) and a row per variant, "
                                        "in --variant order; with --common-seeds episodes, each cell's paired difference from the row above "
                                        "(Newcombe's interval, McNemar's exact p, Holm over the table)."),
) -> None:
    """Plot survival and decision time against branches, and survival in real time, from sweep results."""
    from hexplan.cli.commands.sweep import markdown_table, print_summary
    from hexplan.sweep import SweepError

    if out is None and not (table or as_json or markdown or by_budget):
        raise SweepError("nothing to do: give --out FILE (and/or --table, --json, --markdown, --by-budget)")
    if not 0 < level <= 1:
        raise SweepError(f"--level must be in (0, 1], not {level}")
    if not 0 < deadline_ms <= 3_600_000:  # also refuses nan
        raise SweepError(f"--deadline-ms must be in (0, 3600000], not {deadline_ms}")
    records = load_records(results, variant, planner)
    summary = summary_of(records, level, deadline_ms)
    if out is not None:
        try:
            for path in plot_summary(summary, out, separate, title, paper):
                stderr.print(f"wrote {path}", highlight=False)
        except ValueError as exc:  # matplotlib: unknown file format
            raise SweepError(f"cannot write {out}: {exc}") from None
    if by_budget:
        unknown = sorted(set(by_budget) - {r["budget"] for r in summary["rows"]})
        if unknown:
            raise SweepError(f"--by-budget: no points at budget(s) {', '.join(unknown)}; the results have: "
                             + ", ".join(sorted({r['budget'] for r in summary['rows']}, key=lambda b: (len(b), b))))
        typer.echo(budget_grid(summary, by_budget, variant, records))
    elif markdown:
        typer.echo(markdown_table(summary["rows"]))
    elif table or as_json:
        print_summary(summary, as_json)
