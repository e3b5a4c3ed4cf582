"""Generated hostile command lines for hexplan, and one in-process run of each (issue 13).

Shared by ``tests/test_cli_fuzz.py`` (a bounded example count in the suite) and
``docs/scripts/fuzz_cli.py`` (the large documented run). A case is an argv for ``hexplan.cli.main``
plus the places its hostile input came from (flags such as ``--budget-ms``, or files): an exit-2
message must name one of them (see :func:`located`).

Cases that would legitimately run long (a valid rig that serves forever, a valid zenoh link that
waits for a rig, a valid import that builds the lab's world twice) are not generated: every value
drawn for them is invalid, so the fuzzer measures the checks, not the planners.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import strategies as st

TINY_ARENA = "name: tiny\nrules: paper\nlayout: {radius: 3}\nstart: [-6, 0]\ngoal: [6, 0]\nobstacles: [[0, 0]]\n"

#: Values no option should accept silently, as YAML text: non-finite, huge, negative, wrong types.
HOSTILE = [
    ".nan", ".inf", "-.inf", "nan", "inf", "1e400", "1.0e+300", "-1", "0", "-0.0", "1e9", "1000000000",
    "9" * 5000, "[1]", "{a: 1}", "[[[[[[[[[[1]]]]]]]]]]", "true", "null", "''", "'[/b]'", "':100:'",
    "&a [*a]", "!!python/object:os.system", "\"\\ud800\"", "x" * 5000, "1e-400", "0x10", "0o17", "1_000",
    "[" * 300 + "]" * 300, "\"a\\0b\"",
]
#: Valid values that keep a run short.
GENTLE = ["1", "2", "3", "0.5", "5", "0.1"]

#: Keys of ``--set`` that reach the arena's and plugins' checks.
SET_KEYS = [
    "plugins.particle.particles", "plugins.particle.rejuvenate", "plugins.tlppo.horizon", "plugins.tlppo.exploration",
    "plugins.pomcp.horizon", "plugins.occupancy.samples", "plugins.occupancy.spawn_samples", "plugins.occupancy.mix",
    "plugins.reactive.tries", "plugins.sim-realtime.time_scale", "plugins.zenoh.start_timeout", "predator.speed",
    "prey.speed", "layout.radius", "layout.spacing", "lppo.k", "rules", "max_steps", "obstacles", "start", "goal",
    "plugins.particle", "plugins", "lppo", "plugins.nope.x", "visibility.tiles",
]
ZENOH_FLOATS = ["stale_ms", "link_timeout", "start_timeout", "margin_ms", "backoff_initial", "backoff_max"]
ZENOH_BAD = ([(k, v) for k in ZENOH_FLOATS for v in (".nan", ".inf", "-1", "1.0e+300", "[1]", "'x'", "true")]
             + [("connect", "[1]"), ("connect", "5"), ("connect", "{a: 1}"), ("connect", "'udp/[::1'"), ("rig", "5"),
                ("rig", "[x]"), ("rig", "'a/b'"), ("rig", "''"), ("mode", "'peer2'"), ("mode", "1"), ("agent", "'a b'"),
                ("allow_remote", "'yes'"), ("zenoh_config", "[1]"), ("start_timout", "3"), ("listen", "'tcp/x'"), ("conect", "x")])
RIG_BAD = [("--delay", v) for v in ("nan", "inf", "-1", "1e400", "1e9")] + \
    [("--tracking-hz", v) for v in ("1e9", "0", "nan", "-5", "inf")] + \
    [("--time-scale", v) for v in ("inf", "0", "nan", "1e6", "-1")] + \
    [("--jitter", v) for v in ("nan", "-1", "1e12")] + [("--loss", v) for v in ("nan", "1.5", "-0.1")] + \
    [("--malformed", v) for v in ("2", "nan")] + [("--noise", v) for v in ("nan", "-1", "1e9")] + \
    [("--agent-timeout", v) for v in ("0", "inf", "nan")] + [("--disconnect-at", v) for v in ("nan", "inf", "-3")] + \
    [("--seed", v) for v in ("-1", "x", "9" * 5000)] + [("--rig", v) for v in ("a/b", "", "x" * 100)]
BUDGET_MS = ["inf", "1e400", "nan", "-1", "0", "1e9", "3600001", "x", "1e-9", "5"]
BUDGETS = ["150ms", "1e400ms", "infms", "nanms", "0ms", "-5ms", "5..1e9", "5,...,", "...", "1.5m", "99999999999",
           "5..99999999999999999999", "1000/150ms", "1000/infms", "", ",,,", "5,10,...,2", "0", "2.5", "20k", "1e3"]
SEEDS = ["-1", "-0", "0", "1", "9" * 30, "x", "1.5", "9" * 5000, "2", "-99"]
LOG_TARGETS = ["/dev/full", "{fifo}", "{dir}", "{dir}/no/such/dir/log.jsonl", "/dev/null", "{dir}/log.jsonl", "/"]
WORLD_NAMES = ["../../x", "..", "a/b", "/abs", "w 1", "", "ok_1", "x" * 300, "a\x00b", ".hidden", "..x", "21_05", "-x"]

CELLWORLD_FILES = ["world_configuration/hexagonal", "cell_group/hexagonal.w.occlusions", "world_implementation/hexagonal.mice",
                   "cell_group/hexagonal.w.lppo"]
JSON_MUTANTS = [
    "", "[", "{}", "[]", "null", "1", '"x"', "[1,2,\"a\"]", "[-1]", "[331]", "[1e400]", "[NaN]", "[" * 100000,
    '{"cell_locations": []}', '{"cell_locations": [{"x": NaN, "y": 0}, 1, 2, 3, 4]}',
    '{"cell_locations": [{"x": 0, "y": 0}, {}, {}, {}, {"x": 0, "y": 0}]}',
    '{"cell_locations": [{"x": 0, "y": 0}, {}, {}, {}, {"x": 1e308, "y": 1e308}]}',
    '{"cell_locations": [{"x": 0, "y": 0}, {}, {}, {}, {"x": Infinity, "y": 0}]}',
    '{"cell_locations": [{"x": true, "y": 0}, {}, {}, {}, {"x": 1, "y": 0}]}',
    '{"cell_coordinates": [{"x": 1e400, "y": 0}], "connection_pattern": []}', '{"cell_coordinates": 5}',
    "[" + "9" * 5000 + "]", "\xff\xfe", "\ud800",
]
SPECIAL_FILES = ["/dev/zero", "{fifo}", "{dir}"]


@dataclass
class Case:
    """``argv`` for ``hexplan.cli.main``; ``sources``: where its hostile input is (flags or file paths)."""

    argv: list[str]
    sources: list[str]
    kind: str
    files: dict[str, str] = field(default_factory=dict)  # relative path -> text to write before the run
    links: dict[str, str] = field(default_factory=dict)  # relative path -> special file it stands for
    salt: int | None = None  # which mutation of the good episode log (render cases)
    symlinks: dict[str, str] = field(default_factory=dict)  # relative path -> what the link points to (as written)


class Workspace:
    """A folder with a tiny arena, a FIFO, a small valid episode log and a cellworld folder to mutate."""

    def __init__(self, root: Path):
        from hexplan.cli import main

        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.arena = self.root / "tiny.yaml"
        self.arena.write_text(TINY_ARENA)
        self.fifo = self.root / "fifo"
        if not self.fifo.exists():
            os.mkfifo(self.fifo)
        self.log = self.root / "good.jsonl"
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert main(["run", str(self.arena), "-p", "shortest-path", "-n", "1", "-q", "--log", str(self.log)]) == 0
            self.cellworld = self.root / "cellworld"
            assert main(["export", "cellworld", "arenas/paper.yaml" if Path("arenas/paper.yaml").is_file()
                         else str(Path(__file__).parents[1] / "arenas" / "paper.yaml"), "--out", str(self.cellworld), "--name", "w"]) == 0
        self.log_lines = self.log.read_text().splitlines()

    def expand(self, text: str, case_dir: Path) -> str:
        return text.replace("{fifo}", str(self.fifo)).replace("{dir}", str(case_dir))


def _flag_value(flags: list[tuple[str, str]]):
    return st.sampled_from(flags)


@st.composite
def cases(draw) -> Case:
    """One hostile command line of any of the classes of issue 13 (see the module docstring)."""
    kind = draw(st.sampled_from(["run", "run", "run-transport", "run-zenoh", "sweep", "validate", "lppo", "rig",
                                 "render", "import", "export", "plot", "arena", "arena"]))
    text = st.text(st.characters(codec="utf-8"), max_size=12)
    value = st.one_of(st.sampled_from(HOSTILE), st.sampled_from(GENTLE), text)
    arena = "{arena}"
    if kind == "run":
        argv = ["run", arena, "-p", draw(st.sampled_from(["shortest-path", "tlppo"])), "-q", "-n", "1", "--budget", "5"]
        sources = []
        for _ in range(draw(st.integers(1, 3))):
            what = draw(st.sampled_from(["--set", "--budget-ms", "--budget", "--seed", "--log", "--episodes", "--first-episode"]))
            if what == "--set":
                argv += ["--set", f"{draw(st.sampled_from(SET_KEYS))}={draw(value)}"]
            elif what == "--budget-ms":
                argv += ["--budget-ms", draw(st.sampled_from(BUDGET_MS))]
            elif what == "--budget":
                argv += ["--budget", draw(st.sampled_from(["0", "-1", "99999999999", "x", "1e9", "3"]))]
            elif what == "--seed":
                argv += ["--seed", draw(st.sampled_from(SEEDS))]
            elif what == "--log":
                target = draw(st.sampled_from(LOG_TARGETS))
                argv += ["--log", target]
                sources.append(target)  # an unwritable log is named by its path
            else:
                argv += [what, draw(st.sampled_from(["0", "-1", "x", "1", "9" * 5000]))]
            sources.append(what)
        return Case(argv, sources, kind)
    if kind == "run-transport":
        transport = draw(st.sampled_from(["sim", "sim-realtime"]))
        key = draw(st.one_of(st.sampled_from(["time_scale", "late", "margin_ms", "connect", "time_scal"]), text))
        argv = ["run", arena, "-p", "shortest-path", "-q", "-n", "1", "-t", transport]
        if transport == "sim-realtime" and key != "time_scale":
            argv += ["-o", "time_scale=1000"]
        option_value = draw(st.sampled_from(HOSTILE + ["hold", "heading"] + (["1000", "500"] if key == "time_scale" else ["0.5"])))
        return Case(argv + ["-o", f"{key}={option_value}"], ["--transport-opt", "-o"], kind)
    if kind == "run-zenoh":
        key, bad = draw(st.sampled_from(ZENOH_BAD))
        argv = ["run", arena, "-p", "shortest-path", "-q", "-n", "1", "-t", "zenoh", "-o", f"{key}={bad}"]
        other = [k for k in ZENOH_FLOATS if k != key]  # a second option, never one that overrides the bad one
        if draw(st.booleans()):
            argv += ["-o", f"{draw(st.sampled_from(other))}={draw(st.sampled_from(['0.5', '1', '.nan']))}"]
        # -o connect=X is --connect X (hexplan run merges the flag into the options): either name locates it
        return Case(argv, ["--transport-opt", "-o"] + (["--connect"] if key == "connect" else []), kind)
    if kind == "sweep":
        argv = ["sweep", arena, "-p", "shortest-path", "-n", "1", "--workers", "0", "--no-progress", "--out", "{dir}/out.jsonl",
                "--budgets", draw(st.sampled_from(BUDGETS))]
        if draw(st.booleans()):
            argv += ["--seed", draw(st.sampled_from(SEEDS))]
        if draw(st.booleans()):
            argv += ["--set", f"{draw(st.sampled_from(SET_KEYS))}={draw(value)}"]
        return Case(argv, ["--budgets", "--seed", "--set"], kind)
    if kind in ("validate", "lppo"):
        argv = [kind, arena]
        files: dict[str, str] = {}
        if draw(st.booleans()):
            argv += ["--set", f"{draw(st.sampled_from(SET_KEYS))}={draw(value)}"]
            sources = ["--set"]
        else:
            lines = TINY_ARENA.splitlines()
            i = draw(st.integers(0, len(lines)))
            lines.insert(i, draw(st.one_of(st.sampled_from([f"{k.split('.')[0]}: {v}" for k in SET_KEYS[:6] for v in HOSTILE[:8]]),
                                           st.sampled_from(["m: &m {<<: *m}", "extends: " + "x" * 5000, "extends: \"a\\0b\"",
                                                            "layout: {radius: " + "7" * 5000 + "}", "a: " + "[" * 500]),
                                           text.map(lambda t: f"name: {t}"), text)))
            files["mutant.yaml"] = "\n".join(lines) + "\n"
            argv[1] = "{dir}/mutant.yaml"
            sources = ["{dir}/mutant.yaml"]
        return Case(argv, sources, kind, files)
    if kind == "arena":
        return draw(hostile_arenas())
    if kind == "rig":
        flag, bad = draw(st.sampled_from(RIG_BAD))
        return Case(["rig", arena, f"{flag}={bad}" if bad.startswith("-") else flag, *([] if bad.startswith("-") else [bad])],
                    [flag], kind)
    if kind == "render":
        fps = draw(st.sampled_from([[], [], ["--fps", "nan"], ["--fps", "inf"], ["--fps", "0"], ["--fps", "1e400"], ["--fps", "12"]]))
        out = draw(st.sampled_from(["x.png", "x.png", "x.gif", "x.bmp"]))
        return Case(["render", "{dir}/log.jsonl", "--out", f"{{dir}}/{out}", *fps], ["{dir}/log.jsonl", "--fps", "--out"], kind,
                    {"log.jsonl": "{log}"}, salt=draw(st.integers(0, 10 ** 6)))
    if kind == "plot":
        flags = []
        for flag in draw(st.lists(st.sampled_from(["--level", "--deadline-ms"]), min_size=1, max_size=2)):
            flags += [flag, draw(st.sampled_from(["nan", "inf", "-1", "0", "1e400", "0.5", "100", "x"]))]
        return Case(["plot", "{dir}/none.jsonl", "--table", *flags], ["--level", "--deadline-ms", "{dir}/none.jsonl"], kind)
    if kind == "import":
        target = draw(st.sampled_from(CELLWORLD_FILES))
        if draw(st.integers(0, 4)) == 0:
            return Case(["import", "cellworld", "{cellworld}", "--world", "w", "-o", "{dir}/a.yaml"], [f"{{cellworld}}/{target}"], kind,
                        links={target: draw(st.sampled_from(SPECIAL_FILES))})
        return Case(["import", "cellworld", "{cellworld}", "--world", draw(st.sampled_from(["w", "w"] + WORLD_NAMES[:5])),
                     "-o", "{dir}/a.yaml"], [f"{{cellworld}}/{target}", "--world"], kind,
                    {f"cellworld/{target}": draw(st.sampled_from(JSON_MUTANTS))})
    name = draw(st.one_of(st.sampled_from(WORLD_NAMES), text))
    return Case(["export", "cellworld", arena, "--out", "{dir}/export", "--name", name], ["--name"], "export")


#: A file of ``key: value`` lines that is no arena: its content must never be printed (issue 26).
SECRET_MARK = "hunter2-not-for-print"
SECRET = f"password: {SECRET_MARK}\ntoken: {SECRET_MARK}\n"
#: Scalars PyYAML's constructors fail on with something other than a YAML error.
BAD_TAGS = ["!!bool maybe", "!!int ''", "!!float ''", "!!timestamp x", "!!int '-'", "!!float '+'", "!!int 0x",
            "!!timestamp 2020-13-45", "!!binary '=='", "!!int '1:'", "!!float '.'", "!!set 5", "!!omap [1]"]


@st.composite
def hostile_arenas(draw) -> Case:
    """An arena file of the shapes issue 26 found: ``extends`` loops (through links too) and non-arena
    targets, chains and cycles of obstacle sets, values PyYAML cannot construct, deep nesting, many keys
    or items, and obstacle items whose cost grows with the radius. ``validate`` loads each (without
    building its world: the load budget is what is fuzzed)."""
    shape = draw(st.sampled_from(["extends-loop", "extends-link-loop", "extends-other", "set-chain", "bad-tag", "deep",
                                  "many-keys", "many-items", "costly-obstacles", "open-radius"]))
    files: dict[str, str] = {}
    links: dict[str, str] = {}
    body = "layout: {radius: 3}\n"
    if shape == "extends-loop":
        n = draw(st.integers(1, 40))
        for i in range(1, n):
            files[f"loop{i}.yaml"] = f"extends: loop{(i + 1) % n}.yaml\nlayout: {{radius: 3}}\n"
        body = f"extends: loop{1 % n}.yaml\n" + body
        files.setdefault("loop0.yaml", "extends: loop1.yaml\n")
    elif shape == "extends-link-loop":
        n = draw(st.integers(1, 5))
        for i in range(n):
            links[f"l{i}.yaml"] = f"l{(i + 1) % n}.yaml"
        body = f"extends: l{draw(st.integers(0, n - 1))}.yaml\n" + body
    elif shape == "extends-other":
        target = draw(st.sampled_from(["/etc/passwd", "/etc/shadow", "/dev/zero", "/proc/self/environ", "secret.txt",
                                       "secret.yaml", "link.yaml", "..", "sub", "empty.yaml", "list.yaml", "../../tiny.yaml"]))
        files.update({"secret.txt": SECRET, "secret.yaml": SECRET, "empty.yaml": "", "list.yaml": "- 1\n- 2\n",
                      "sub/keep.yaml": "layout: {radius: 3}\n"})
        links["link.yaml"] = "secret.txt"
        body = f"extends: {target}\n" + body
    elif shape == "set-chain":
        n = draw(st.integers(2, 600))
        cyclic = draw(st.booleans())
        sets = "".join(f"  s{i}: [{{set: s{(i + 1) % n if cyclic else i + 1}}}, {i % 30}]\n" for i in range(n))
        body += "obstacle_sets:\n" + sets + ("" if cyclic else f"  s{n}: [1]\n") + "obstacles: s0\n"
    elif shape == "bad-tag":
        body += f"{draw(st.sampled_from(['x', 'lppo', 'name', 'start']))}: {draw(st.sampled_from(BAD_TAGS))}\n"
    elif shape == "deep":
        depth = draw(st.integers(60, 3000))
        form = draw(st.sampled_from(["flow-seq", "flow-map", "block"]))
        if form == "flow-seq":
            body += "x: " + "[" * depth + "]" * depth + "\n"
        elif form == "flow-map":
            body += "x: " + "{a: " * depth + "1" + "}" * depth + "\n"
        else:
            body += "x:\n" + "".join("  " * i + "- \n" for i in range(min(depth, 400)))
    elif shape == "many-keys":
        body += "".join(f"k{i}: {i}\n" for i in range(draw(st.sampled_from([10, 1000, 12_000]))))
    elif shape == "many-items":
        body = "layout: {radius: 100}\nobstacles: [" + ",".join(str(1 + i % 30000) for i in range(draw(st.sampled_from([100, 5_000, 25_000])))) + "]\n"
    elif shape == "costly-obstacles":
        radius = draw(st.integers(1, 100))
        item = draw(st.sampled_from([f"blob: {{center: 0, radius: {radius}}}", f"ring: {{center: 0, radius: {radius}}}",
                                     "random: {density: 0.1, seed: 1}", f"line: [0, {radius}]"]))
        count = draw(st.sampled_from([1, 50, 2000]))
        body = f"layout: {{radius: {radius}}}\nobstacles:\n" + f"  - {item}\n" * count
    else:
        body = f"layout: {{radius: {draw(st.integers(1, 200))}}}\n"
    files["mutant.yaml"] = body
    return Case(["validate", "--no-warnings", "{dir}/mutant.yaml"], ["{dir}/mutant.yaml"], "arena-" + shape, files,
                symlinks=links)


@dataclass
class Outcome:
    case: Case
    status: int | None  # None: no status (an exception escaped main, or a hang)
    out: str
    err: str
    seconds: float
    traceback: bool
    hang: bool
    located: bool  # an exit-2 message names where its input came from (always true for other statuses)
    escaped_to: Path | None = None  # a file written outside the case's folder
    echoed: bool = False  # printed what a file that is no arena holds (SECRET_MARK, /etc/passwd's lines)
    cpu_seconds: float = 0.0  # this process's CPU time for the case (wall time grows with the machine's load)


class _Hang(Exception):
    pass


def _on_alarm(signum, frame):
    raise _Hang()


def _mutate_log(ws: Workspace, draw_index: int, payload: str) -> str:
    """The good log with one line replaced (or truncated, or a hostile value inserted)."""
    lines = list(ws.log_lines)
    i = draw_index % len(lines)
    record = json.loads(lines[i])
    choices = [
        lambda: payload,
        lambda: lines[i][: len(lines[i]) // 2],
        lambda: json.dumps({**record, "prey": 10 ** 6}),
        lambda: json.dumps({**record, "prey": "x"}),
        lambda: json.dumps({**record, "predator": -5}),
        lambda: json.dumps({**record, "belief": {"top": [[1]]}}),
        lambda: json.dumps({**record, "belief": {"top": [[1, float("nan")]]}}),
        lambda: json.dumps({**record, "arena": {**record.get("arena", {}), "radius": 10 ** 9}}),
        lambda: json.dumps({**record, "arena": {**record.get("arena", {}), "spacing": -1}}),
        lambda: json.dumps({**record, "arena": {**record.get("arena", {}), "start": 10 ** 5}}),
        lambda: json.dumps({**record, "arena": "x"}),
        lambda: "[" * 100000,
        lambda: '{"type": "step", "episode": ' + "9" * 5000 + "}",
    ]
    lines[i] = choices[(draw_index // len(lines)) % len(choices)]()
    return "\n".join(lines) + "\n"


def run_case(ws: Workspace, case: Case, case_dir: Path, timeout_s: float = 30.0, salt: int = 0) -> Outcome:
    """Run ``case`` in-process under a wall-clock alarm; classify what it printed and returned."""
    from hexplan.cli import main

    shutil.rmtree(case_dir, ignore_errors=True)
    case_dir.mkdir(parents=True)

    def fill(text: str) -> str:
        return (ws.expand(text, case_dir).replace("{arena}", str(ws.arena)).replace("{cellworld}", str(case_dir / "cellworld")))

    if case.kind == "import":
        for rel in CELLWORLD_FILES:  # only what the importer reads: the lab's astar tables are large
            (case_dir / "cellworld" / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(ws.cellworld / rel, case_dir / "cellworld" / rel)
    for rel, text in case.files.items():
        path = case_dir / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if text == "{log}":
            salt = salt if case.salt is None else case.salt
            text = _mutate_log(ws, salt, HOSTILE[salt % len(HOSTILE)])
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
    for rel, target in case.symlinks.items():
        (case_dir / rel).symlink_to(target)
    for rel, special in case.links.items():
        path = case_dir / "cellworld" / rel
        path.unlink(missing_ok=True)
        path.symlink_to(fill(special))
    argv = [fill(a) for a in case.argv]
    sources = [fill(s) for s in case.sources]
    out, err = io.StringIO(), io.StringIO()
    status: int | None = None
    hang = traceback = False
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(argv)
    except _Hang:
        hang = True
    except BaseException as exc:  # noqa: BLE001 -- anything escaping main() is what the fuzzer looks for
        traceback = True
        err.write(f"Traceback (escaped main): {type(exc).__name__}: {exc}\n")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
    text_out, text_err = out.getvalue(), err.getvalue()
    traceback = traceback or "Traceback" in text_out or "Traceback" in text_err
    echoed = SECRET_MARK in text_out + text_err or "root:" in text_out + text_err
    return Outcome(case, status, text_out, text_err, seconds, traceback, hang,
                   located(status, text_err, sources), escaped(case_dir, {Path(r).parts[0] for r in [*case.files, *case.symlinks]}),
                   echoed, cpu_seconds)


def located(status: int | None, err: str, sources: list[str]) -> bool:
    """An exit-2 message names where the bad input came from: a ``file:line:col``, a flag of ``sources``
    (``--set``, ``--budget-ms``...), or a file of ``sources`` (with a key path, or a whole-file reason:
    not a regular file, too big, not UTF-8). Other statuses need no position."""
    if status != 2:
        return True
    errors = [line for line in err.splitlines() if line.strip()]
    if not errors:
        return False
    if re.search(r"\S:[1-9]\d*:\d+: ", err):  # file:line:col, where an override made the file's own value wrong
        return True
    for source in sources:
        if source.startswith("-"):
            if re.search(rf"(^|[\s'\"]){re.escape(source)}\b", err) or (source == "-o" and "--transport-opt" in err):
                return True
        elif source in err:
            return True
    return False


#: What a case may write in its own folder; anything else there, or beside it, escaped its ``--out``.
EXPECTED = {"log.jsonl", "a.yaml", "out.jsonl", "mutant.yaml", "x.png", "x.gif", "cellworld", "export"}


def escaped(case_dir: Path, own: set[str] = frozenset()) -> Path | None:
    """A file written outside where the case was told to write (``export --name ../../x``); ``own``: the
    names the case's own files took in its folder."""
    for path in list(case_dir.iterdir()) + list(case_dir.parent.iterdir()):
        if path.parent == case_dir and path.name not in EXPECTED | own:
            return path
        if path.parent == case_dir.parent and path != case_dir:
            return path
    return None
