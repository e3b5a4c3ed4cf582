"""The large CLI fuzz run (issues 13 and 26): N generated hostile command lines, in-process, counted.

    python docs/scripts/fuzz_cli.py --examples 10000 [--timeout 30] [--seed 0]

Cases come from ``tests/fuzz_cli_cases.py`` (the same generator as tests/test_cli_fuzz.py), drawn by
hypothesis; each runs ``hexplan.cli.main`` in this process under a wall-clock alarm. Prints the counts
docs/fuzzing.md records: tracebacks, hangs, exits by status, exit-2 messages without a position, files
written outside their folder, non-arena files echoed, cases over 10 CPU-seconds (and, reported only,
over 10 s of wall time) or that raised the peak memory by over 500 MB, peak memory, and the slowest cases. The nightly run is ``--examples 10000``.
"""

from __future__ import annotations

import argparse
import collections
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

from fuzz_cli_cases import Workspace, cases, hostile_arenas, run_case  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=10_000)
    parser.add_argument("--timeout", type=float, default=30.0, help="wall seconds before a case counts as a hang")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--show", type=int, default=5, help="failing cases printed per kind of failure")
    parser.add_argument("--only", default="", metavar="PREFIX",
                        help="only cases whose kind starts with PREFIX ('arena': the hostile arena files of issue 26)")
    args = parser.parse_args()

    counts: collections.Counter[str] = collections.Counter()
    by_kind: collections.Counter[str] = collections.Counter()
    seconds_by_kind: collections.Counter[str] = collections.Counter()
    failures: dict[str, list[str]] = collections.defaultdict(list)
    slowest: list[tuple[float, list[str]]] = []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(Path(tmp))
        peak = [resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024]
        salt = iter(range(10 ** 9))

        @seed(args.seed)
        @settings(max_examples=args.examples, deadline=None, database=None, phases=["generate"],
                  suppress_health_check=list(HealthCheck))
        @given(case=hostile_arenas() if args.only.startswith("arena") else cases())
        def one(case):
            if not case.kind.startswith(args.only):
                return
            got = run_case(ws, case, ws.root / "cases" / "c", args.timeout, next(salt))
            counts["cases"] += 1
            by_kind[case.kind] += 1
            seconds_by_kind[case.kind] += got.seconds
            counts[f"exit {got.status}"] += 1
            counts["over 10 s wall"] += got.seconds > 10.0  # reported, not a failure: a loaded machine stretches it
            slowest.append((got.seconds, [f"({case.kind})", *case.argv]))
            slowest.sort(key=lambda t: -t[0])
            del slowest[5:]
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            grew = rss - peak[0]
            peak[0] = max(peak[0], rss)
            for name, bad in (("traceback", got.traceback), ("hang", got.hang), ("exit-2 without position", not got.located),
                              ("exit outside {0, 2}", got.status not in (0, 2)), ("wrote outside its folder", got.escaped_to is not None),
                              ("echoed a non-arena file", got.echoed), ("over 10 CPU-s", got.cpu_seconds > 10.0),
                              ("raised the peak by over 500 MB", grew > 500)):
                if bad:
                    counts[name] += 1
                    if len(failures[name]) < args.show:
                        failures[name].append(f"{case.argv!r} -> {got.status}: {got.err.strip()[-400:]}")
            if counts["cases"] % 500 == 0:
                print(f"... {counts['cases']} cases, {time.perf_counter() - started:.0f} s", file=sys.stderr, flush=True)

        one()
    elapsed = time.perf_counter() - started
    exits = {k: v for k, v in sorted(counts.items()) if k.startswith("exit ")}
    report = {
        "cases": counts["cases"], "seconds": round(elapsed, 1), "tracebacks": counts["traceback"], "hangs": counts["hang"],
        "exits": exits, "exit_2_without_position": counts["exit-2 without position"],
        "wrote_outside_folder": counts["wrote outside its folder"], "echoed_non_arena": counts["echoed a non-arena file"],
        "over_10_cpu_s": counts["over 10 CPU-s"], "over_10_s_wall": counts["over 10 s wall"],
        "raised_peak_over_500_mb": counts["raised the peak by over 500 MB"], "cpu_seconds": round(time.process_time(), 1),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "cases_by_kind": dict(sorted(by_kind.items())),
        "seconds_by_kind": {k: round(v, 1) for k, v in sorted(seconds_by_kind.items())},
        "slowest": [[round(s, 2), argv] for s, argv in slowest],
    }
    print(json.dumps({k: v for k, v in report.items() if k != "slowest"}, indent=1))
    print("slowest cases:")
    for s, argv in slowest:
        print(f"  {s:.2f} s  {' '.join(argv)[:200]}")
    for name, shown in failures.items():
        print(f"\n{name}:")
        for line in shown:
            print("  " + line)
    bad = sum(counts[k] for k in ("traceback", "hang", "exit-2 without position", "wrote outside its folder", "exit outside {0, 2}",
                                  "echoed a non-arena file", "over 10 CPU-s", "raised the peak by over 500 MB"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
