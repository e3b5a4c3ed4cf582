"""The rows of issue 26's table that concern arena files, caches, exit codes and result files, each run
once in a fresh process: exit status, wall seconds, peak memory and its last error or cache line.

    python docs/scripts/hostile_table.py [--rows 1a,3,...] [--big-results-gib 1]

Run it with another checkout first on ``PYTHONPATH`` (``PYTHONPATH=/path/to/old python ...``) to get
the "before" column. Each row's input is made in a temporary folder (world and kernel caches there
too, so every row starts cold); ``HEXPLAN_KERNELS`` stays the user's, so compiled kernels are reused.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ARENA = "name: small\nlayout: {radius: 4}\n"


def rows(tmp: Path, big_gib: float) -> list[tuple[str, str, list[str], dict[str, str]]]:
    """(row, what, argv after ``python -m hexplan``, extra environment)."""
    (tmp / "r60.yaml").write_text("layout: {radius: 60}\n")
    (tmp / "r100.yaml").write_text("layout: {radius: 100}\n")
    (tmp / "small.yaml").write_text(ARENA)
    (tmp / "self.yaml").symlink_to("self.yaml")
    (tmp / "link-loop.yaml").write_text("extends: self.yaml\nlayout: {radius: 3}\n")
    sets = "".join(f"  s{i}: [{{set: s{i + 1}}}]\n" for i in range(400))
    (tmp / "chain.yaml").write_text("layout: {radius: 4}\nobstacle_sets:\n" + sets + "  s400: [5]\nobstacles: s0\n")
    for name, tag in (("bool", "!!bool maybe"), ("int", "!!int ''"), ("float", "!!float ''"), ("timestamp", "!!timestamp x")):
        (tmp / f"tag-{name}.yaml").write_text(f"layout: {{radius: 3}}\nx: {tag}\n")
    (tmp / "secret.txt").write_text("password: hunter2\ntoken: abc\n")
    (tmp / "passwd.yaml").write_text("extends: /etc/passwd\nlayout: {radius: 3}\n")
    (tmp / "secret.yaml").write_text("extends: secret.txt\nlayout: {radius: 3}\n")
    (tmp / "keys.yaml").write_text("layout: {radius: 3}\n" + "".join(f"k{i}: 1\n" for i in range(200_000)))
    (tmp / "blobs.yaml").write_text("layout: {radius: 100}\nobstacles:\n" + "  - blob: {center: 5, radius: 100, density: 0.5}\n" * 2000)
    (tmp / "plotdir").mkdir()
    big = tmp / "big.jsonl"
    done = subprocess.run([sys.executable, "-m", "hexplan", "sweep", str(tmp / "small.yaml"), "-p", "shortest-path", "-n", "2",
                    "-w", "0", "-q", "-o", str(big)], env=env_for(tmp, {}), capture_output=True, text=True)
    if not big.exists():
        raise SystemExit(f"the sweep that makes row 13b's results file failed:\n{done.stderr[-2000:]}")
    with open(big, "ab") as f:
        pad = (b" " * 4095 + b"\n") * 1024
        for _ in range(int(big_gib * 256)):
            f.write(pad)
    small = str(tmp / "small.yaml")
    return [
        ("1a", "layout: {radius: 60}, validate", ["validate", str(tmp / "r60.yaml")], {}),
        ("1b", "layout: {radius: 100}, validate", ["validate", str(tmp / "r100.yaml")], {}),
        ("2a", "200,000 unknown keys, validate", ["validate", str(tmp / "keys.yaml")], {}),
        ("2b", "2,000 blobs on radius 100, validate", ["validate", str(tmp / "blobs.yaml")], {}),
        ("3", "extends: a symlink loop, validate", ["validate", str(tmp / "link-loop.yaml")], {}),
        ("4", "a chain of 400 obstacle sets, validate", ["validate", str(tmp / "chain.yaml")], {}),
        ("5a", "x: !!bool maybe", ["validate", str(tmp / "tag-bool.yaml")], {}),
        ("5b", "x: !!int ''", ["validate", str(tmp / "tag-int.yaml")], {}),
        ("5c", "x: !!float ''", ["validate", str(tmp / "tag-float.yaml")], {}),
        ("5d", "x: !!timestamp x", ["validate", str(tmp / "tag-timestamp.yaml")], {}),
        ("6a", "extends: /etc/passwd", ["validate", str(tmp / "passwd.yaml")], {}),
        ("6b", "extends: secret.txt (password: ...)", ["validate", str(tmp / "secret.yaml")], {}),
        ("13a", "sweep -o /proc/self/mem", ["sweep", small, "-p", "shortest-path", "-n", "1", "-w", "0", "-q", "-o", "/proc/self/mem"], {}),
        ("13b", f"plot on a {big_gib:g} GiB results file", ["plot", str(big), "-o", str(tmp / "p.png")], {}),
        ("14a", "lppo --plot DIR", ["lppo", small, "--plot", str(tmp / "plotdir")], {}),
        ("14b", "sweep -x dask -w 0", ["sweep", small, "-p", "shortest-path", "-n", "1", "-x", "dask", "-w", "0", "-q",
                                       "-o", str(tmp / "d.jsonl")], {}),
        ("14c", "run -t zenoh without the rig's key file", ["run", small, "-p", "shortest-path", "-n", "1", "-q", "-t", "zenoh",
                                                            "--connect", "tcp/127.0.0.1:9", "-o", "start_timeout=5"],
         {"HEXPLAN_RIG_KEYS": str(tmp / "no-keys")}),
    ]


def env_for(tmp: Path, extra: dict[str, str]) -> dict[str, str]:
    return {**os.environ, "HEXPLAN_CACHE": str(tmp / "worlds"), **extra}


def cache_rows(tmp: Path) -> list[tuple[str, str, list[str], dict[str, str], object]]:
    """Rows 7-9: a world cache entry damaged or tampered with, then ``hexplan run`` (each after a first run)."""
    import numpy as np

    def truncate(path):
        path.write_bytes(path.read_bytes()[:200])

    def spawn(path):
        with np.load(path) as d:
            arrays = {k: d[k] for k in d.files}
        arrays["spawn_cells"] = np.array([10 ** 6], dtype=np.int32)
        np.savez(path.with_name("t.npz"), **arrays)
        os.replace(path.with_name("t.npz"), path)

    run = ["run", str(tmp / "small.yaml"), "-p", "tlppo", "-b", "20", "-n", "2", "-q"]
    return [("7", "a truncated world .npz, then run", run, {}, truncate),
            ("8", "spawn_cells out of range in the world .npz, then run", run, {}, spawn)]


#: The child: hexplan's main, then its own peak memory on stderr (absent if it died of a signal).
CHILD = """import resource, sys
from hexplan.cli import main
try:
    status = main(sys.argv[1:])
finally:
    sys.stderr.write(f"\\n@maxrss {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}\\n")
sys.exit(status)
"""


def measure(argv: list[str], env: dict[str, str]) -> tuple[int, float, float, str]:
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-c", CHILD, *argv], env=env, capture_output=True, text=True, timeout=300)
        status, err = done.returncode, done.stderr
    except subprocess.TimeoutExpired:
        status, err = -9, "killed after 300 s"
    seconds = time.perf_counter() - start
    peak = float("nan")
    lines = []
    for line in err.splitlines():
        if line.startswith("@maxrss "):
            peak = int(line.split()[1]) / 1024
        elif line.strip():
            lines.append(line)
    telling = [line for line in lines if line.startswith("error:") or "cache" in line or "Traceback" in line]
    last = (telling or lines or [""])[-1]
    if "Traceback" in err:
        last = "Traceback: " + last
    return status, seconds, peak, last[:150].replace("|", "/")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", default="", help="comma list of rows to run (default: all)")
    parser.add_argument("--big-results-gib", type=float, default=1.0)
    args = parser.parse_args()
    wanted = set(filter(None, args.rows.split(",")))
    import hexplan

    print(f"hexplan from {Path(hexplan.__file__).parent}")
    print("| row | input | exit | seconds | peak MB | last line on stderr |\n|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        table = rows(tmp, args.big_results_gib)
        for row, what, argv, extra in table:
            if wanted and row not in wanted:
                continue
            status, seconds, peak, last = measure(argv, env_for(tmp, extra))
            print(f"| {row} | {what} | {status} | {seconds:.1f} | {peak:.0f} | {last} |", flush=True)
        for row, what, argv, extra, damage in cache_rows(tmp):
            if wanted and row not in wanted:
                continue
            shutil.rmtree(tmp / "worlds", ignore_errors=True)
            measure(argv, env_for(tmp, extra))
            for entry in (tmp / "worlds").glob("*.npz"):
                damage(entry)
            status, seconds, _, last = measure(argv, env_for(tmp, extra))
            again, _, _, _ = measure(argv, env_for(tmp, extra))
            print(f"| {row} | {what} | {status} (next run {again}) | {seconds:.1f} | | {last} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
