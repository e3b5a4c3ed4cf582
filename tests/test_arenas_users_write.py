"""Arenas users write (issue 8): a way forward from every cell, no planner that waits forever, warnings
from ``validate``, YAML 1.2 numbers, alias bombs, literal messages, thresholds, interop honesty."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hexplan import Observation, Waiting
from hexplan.agent import run_episodes
from hexplan.arena import load_arena, parse_overrides
from hexplan.cli import main
from hexplan.lint import arena_warnings, options_dead_ends
from hexplan.limits import MAX_VALUES
from hexplan.world import build_world
from hexplan.world.lppo import tlppo_options

# A radius-6 maze: three walls from alternate edges. Under `visible`, the start's only LPPO in view is
# itself, so with `forward: false` TLPPO's only option there is to wait. The predator barely moves and
# starts in the far corner: any waiting is a stall, not evasion. (Since issue 9 `cellworld-2022` has
# random turns, which move even a 0.01-speed robot one turn in ten: the file asks for random sub-steps.)
STALL = """\
    name: stall
    rules: cellworld-2022
    layout: {radius: 6}
    obstacles:
      - line: [[-6, -6], [-6, 2]]
      - line: [[0, 6], [0, -2]]
      - line: [[6, -6], [6, 2]]
    lppo: {select: top-k, k: 4, options: visible}
    predator: {speed: 0.01, randomness_per: step, spawn: {rule: cells, cells: [[6, 6]]}}
"""


def write(folder: Path, text: str, name: str = "arena.yaml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def stall_file(tmp_path_factory) -> Path:
    return write(tmp_path_factory.mktemp("stall"), STALL)


def test_without_a_way_forward_the_start_can_only_wait(stall_file):
    world = build_world(load_arena(stall_file, parse_overrides(["lppo.forward=false"])))
    start = int(world.start)
    assert world.options(start).tolist() == [start]
    assert len(world.forward_options) == 0
    assert start in options_dead_ends(world, world.options_ptr, world.options_idx)


def test_forward_options_lead_every_cell_to_the_goal(stall_file):
    world = build_world(load_arena(stall_file))
    added = world.forward_options
    assert len(added)
    to_goal = world.distance[:, world.goal]
    for cell, option in added.tolist():
        assert option in world.options(cell).tolist()
        assert 0 <= to_goal[option] < to_goal[cell]  # strictly nearer: the induction that reaches the goal
        assert world.is_lppo[option] or option == world.goal
    assert len(options_dead_ends(world, world.options_ptr, world.options_idx)) == 0
    # every free cell has an option nearer the goal, so following such options always arrives
    for c in world.free_cells.tolist():
        if c != world.goal:
            assert (to_goal[world.options(c)] < to_goal[c]).any(), c


def test_forward_options_also_when_the_goal_is_no_lppo(stall_file):
    world = build_world(load_arena(stall_file, parse_overrides(["lppo.endpoints=false"])))
    assert world.goal not in world.lppo.tolist()
    ptr, idx, added = tlppo_options(world.lppo, world.distance, world.next_hop, world.visible, world.free, "visible", world.goal)
    assert world.goal in added[:, 1].tolist()
    assert len(options_dead_ends(world, ptr, idx)) == 0


def test_tlppo_stalled_here_and_no_longer_does(stall_file):
    old = run_episodes(stall_file, "tlppo", 100, seed=0, episodes=2,
                       overrides=parse_overrides(["lppo.forward=false", "plugins.tlppo.patience=0",
                                                 "plugins.tlppo.shortest_path_arm=false"]))
    # it waits at the start until the last moment the goal can still be reached (the deadline rule)
    assert all(r["longest_wait"] >= 100 for r in old)
    new = run_episodes(stall_file, "tlppo", 100, seed=0, episodes=2)
    world = build_world(load_arena(stall_file))
    shortest = int(world.distance[world.start, world.goal])
    assert all(r["outcome"] == "goal" and r["steps"] == shortest and r["longest_wait"] == 0 for r in new)


def test_patience_bounds_any_planners_wait(stall_file):
    # the paper's POMCP (random rollouts, nothing beyond its 50-step horizon) dithers in a maze
    stuck = run_episodes(stall_file, "pomcp", 100, seed=0, episodes=1,
                         overrides=parse_overrides(["plugins.pomcp.horizon_value=zero", "plugins.pomcp.patience=0"]))
    assert stuck[0]["longest_wait"] >= 100
    bounded = run_episodes(stall_file, "pomcp", 100, seed=0, episodes=2,
                           overrides=parse_overrides(["plugins.pomcp.patience=10"]))
    # after 10 unseen steps without progress every decision is a step of the shortest path until a new best
    world = build_world(load_arena(stall_file))
    assert all(r["outcome"] != "timeout" and r["longest_wait"] < 10 + 2 * int(world.distance[world.start, world.goal])
               for r in bounded)


def test_waiting_counts_unseen_steps_without_progress(stall_file):
    world = build_world(load_arena(stall_file))
    waiting = Waiting(world)
    start = int(world.start)
    nearer = int(world.next_hop[start, world.goal])
    runs = [waiting.see(Observation(0, start)), waiting.see(Observation(1, start)), waiting.see(Observation(2, start)),
            waiting.see(Observation(3, start, predator=nearer)), waiting.see(Observation(4, start)),
            waiting.see(Observation(5, nearer))]
    assert runs == [0, 1, 2, 0, 1, 0] and waiting.longest == 2


def test_the_deadline_forces_the_shortest_path(stall_file):
    from hexplan_plugins.planners._search import deadline_move

    world = build_world(load_arena(stall_file))
    start, goal = int(world.start), int(world.goal)
    d = int(world.distance[start, goal])
    assert deadline_move(world, Observation(150 - d - 2, start), 150) is None
    # one step of slack left: a step away would make the goal unreachable, so the shortest path is taken
    assert deadline_move(world, Observation(150 - d - 1, start), 150) == int(world.next_hop[start, goal])
    assert deadline_move(world, Observation(150 - d, start), 150) == int(world.next_hop[start, goal])


def test_a_horizon_is_worth_the_timeout_at_the_episodes_end_and_else_a_free_run(stall_file):
    from hexplan.assemble import make_problem
    from hexplan_plugins.planners._search import decision_rewards, make_game

    problem = make_problem(load_arena(stall_file))
    game = make_game(problem)
    at_end = decision_rewards(game, Observation(100, int(problem.world.start)), 50, 150, "free-run")
    assert at_end[4] == problem.rewards.timeout == -10.0 and at_end[5] == 0.0
    cut = decision_rewards(game, Observation(10, int(problem.world.start)), 50, 150, "free-run")
    assert cut[4] == 0.0 and cut[5] == 1.0
    assert decision_rewards(game, Observation(10, 0), 50, 150, "zero")[5] == 0.0


# -- validate's warnings -----------------------------------------------------------------------------


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    rc = main(list(args))
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return rc, out, err


def warnings_of(err: str) -> list[str]:
    return [line for line in err.splitlines() if ": warning: " in line]


def test_warnings_are_located_and_exit_0_unless_strict(tmp_path, capsys):
    path = write(tmp_path, STALL.replace("options: visible}", "options: visible, forward: false}"))
    rc, _, err = run_cli(capsys, "validate", str(path))
    lines = warnings_of(err)
    assert rc == 0 and lines
    dead = [w for w in lines if "lppo.options: warning: the options rule visible leaves" in w]
    assert dead and dead[0].startswith(f"{path}:8:") and "lppo.forward: true adds a way forward" in dead[0]
    rc, _, err = run_cli(capsys, "validate", "--strict", str(path))
    assert rc == 2 and "--strict makes warnings fail" in err


def test_spawn_warnings(tmp_path, capsys):
    near = write(tmp_path, """\
        name: near
        layout: {radius: 6}
        predator: {spawn: {rule: cells, cells: [0, 1, 100]}}
    """, "near.yaml")
    walled = write(tmp_path, """\
        name: walled
        layout: {radius: 6}
        obstacles:
          - ring: {center: [0, 0], radius: 1}
        predator: {spawn: {rule: cells, cells: [[0, 0], [8, 0]]}}
    """, "walled.yaml")
    rc, _, err = run_cli(capsys, "validate", str(near))
    text = "\n".join(warnings_of(err))
    assert rc == 0 and "may spawn on the start cell 0" in text and "within capture of the start cell" in text
    rc, _, err = run_cli(capsys, "validate", str(walled))
    walled_off = [w for w in warnings_of(err) if "cannot reach the prey's region" in w]
    assert rc == 0 and len(walled_off) == 1 and "1 of 2 spawn cells" in walled_off[0]


def test_lppo_rules_that_select_nothing_or_everything(tmp_path, capsys):
    path = write(tmp_path, "name: open\nlayout: {radius: 6}\n")
    rc, _, err = run_cli(capsys, "validate", str(path), "--set", "lppo.select=threshold", "--set", "lppo.threshold=1e0")
    assert rc == 0 and any("selects no cell besides start and goal" in w for w in warnings_of(err))
    rc, _, err = run_cli(capsys, "validate", str(path), "--set", "lppo.select=threshold", "--set", "lppo.threshold=0")
    assert rc == 0 and any("selects all" in w for w in warnings_of(err))
    # top-k in an open arena: most products are 0; the tie at 0 is skipped, and validate says so
    arena = load_arena(path, parse_overrides(["lppo.k=200"]))
    world = build_world(arena)
    assert len(world.lppo) < int(world.free.sum())
    assert any("tied at 0 skipped" in w.message for w in arena_warnings(arena, world))
    kept = build_world(load_arena(path, parse_overrides(["lppo.k=200", "lppo.zero_products=keep"])))
    assert len(kept.lppo) == int(kept.free.sum())


def test_eigenvector_centrality_concentrating_in_a_maze(capsys):
    maze = Path(__file__).parents[1] / "arenas" / "maze.yaml"
    rc, _, err = run_cli(capsys, "validate", str(maze), "--set", "lppo.centrality=eigenvector")
    assert rc == 0 and any("lppo.centrality: warning: eigenvector centrality concentrates" in w for w in warnings_of(err))


def test_run_prints_the_warnings_once(stall_file, capsys):
    rc, _, err = run_cli(capsys, "run", str(stall_file), "-p", "tlppo", "-n", "1", "-q", "--set", "lppo.forward=false")
    assert rc == 0
    assert len([w for w in warnings_of(err) if "lppo.options" in w]) == 1


def test_the_log_header_says_what_was_added(stall_file, tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    rc, _, _ = run_cli(capsys, "run", str(stall_file), "-p", "tlppo", "-n", "1", "-q", "--log", str(log))
    header = json.loads(log.read_text().splitlines()[0])
    world = build_world(load_arena(stall_file))
    assert rc == 0 and header["arena"]["forward_options"] == world.forward_options.tolist()
    assert header["planner_setup"] == {"options": "visible", "forward_options": world.forward_options.tolist()}


def test_lppo_json_lists_every_free_cell_and_the_added_options(stall_file, capsys):
    rc, out, _ = run_cli(capsys, "lppo", str(stall_file), "--all", "--json")
    report = json.loads(out)
    world = build_world(load_arena(stall_file))
    assert rc == 0 and len(report["cells"]) == int(world.free.sum())
    assert sum(c["lppo"] for c in report["cells"]) == len(world.lppo) == report["lppos"]
    assert report["forward_options"] == world.forward_options.tolist()
    assert {"q50", "q90", "q100", "nonzero"} <= set(report["product_scale"])
    by_cell = {c["cell"]: c for c in report["cells"]}
    for cell, option in world.forward_options.tolist():
        assert option in by_cell[cell]["forward_added"]


# -- input fixes -------------------------------------------------------------------------------------


def test_yaml_12_numbers_in_files_and_set(tmp_path):
    path = write(tmp_path, "name: n\nlayout: {radius: 5}\nlppo: {select: threshold, threshold: 5e-7}\n")
    assert load_arena(path).lppo.threshold == 5e-7
    assert parse_overrides(["lppo.threshold=1e0", "rewards.goal=-2E+1", "name=5e"]) == [
        ("lppo.threshold", 1.0), ("rewards.goal", -20.0), ("name", "5e")]
    assert load_arena(path, parse_overrides(["lppo.threshold=1e-9"])).lppo.threshold == 1e-9


def test_every_spawn_problem_at_once(tmp_path, capsys):
    path = write(tmp_path, """\
        name: s
        layout: {radius: 5}
        obstacles: [[0, 0]]
        predator:
          spawn: {rule: cells, cells: [[100, 0], [0, 0]]}
    """)
    rc, _, err = run_cli(capsys, "validate", str(path))
    assert rc == 2
    assert f"{path}:5:32: predator.spawn.cells[0]: [100, 0] is off the arena" in err
    assert "predator.spawn.cells[1]: cell 45 is an obstacle" in err


def test_an_alias_bomb_is_refused_at_the_alias(tmp_path, capsys):
    lines = ["a: &a [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 9):
        prev, cur = chr(96 + i), chr(97 + i)
        lines.append(f"{cur}: &{cur} [" + ", ".join([f"*{prev}"] * 10) + "]")
    path = write(tmp_path, "\n".join(lines) + "\n")
    rc, _, err = run_cli(capsys, "validate", str(path))
    # the first alias that stands for more than the budget: *f on line 7 (about 10**6 values)
    assert MAX_VALUES < 10**6
    assert rc == 2 and f"{path}:7:8:" in err and f"more than {MAX_VALUES} values once aliases are expanded" in err


def test_a_mapping_that_merges_itself(tmp_path, capsys):
    path = write(tmp_path, "m: &m {<<: *m}\n")
    rc, _, err = run_cli(capsys, "validate", str(path))
    assert rc == 2 and f"{path}:1:8: m: '<<' merges a mapping that contains this one" in err


@pytest.mark.parametrize("text", ["[/b]", ":100:", "[bold red]x[/]", "[x, y]"])
def test_messages_print_user_text_literally(tmp_path, capsys, text):
    name = f"x{text.replace('/', '')}.yaml"
    path = write(tmp_path, f'name: n\nlayout: {{radius: 5}}\n"{text}": 1\n', name)
    rc, _, err = run_cli(capsys, "validate", str(path))
    assert rc == 2 and f"{name}:3:1: " in err and f"unknown key '{text}'" in err
    rc, _, err = run_cli(capsys, "validate", str(tmp_path / f"missing{text}.yaml"))
    assert rc == 2 and f"missing{text}.yaml" in err


def test_set_messages_keep_their_brackets(tmp_path, capsys):
    path = write(tmp_path, "name: n\nlayout: {radius: 5}\n")
    rc, _, err = run_cli(capsys, "validate", str(path), "--set", "obstacles=[abc]")
    assert rc == 2 and "expected a cell (an id, or [x, y] doubled coordinates)" in err


def test_a_huge_integer_is_an_error_with_its_position(tmp_path, capsys):
    path = write(tmp_path, "name: n\nlayout: {radius: " + "9" * 5000 + "}\n")
    rc, _, err = run_cli(capsys, "validate", str(path))
    assert rc == 2 and f"{path}:2:18: layout.radius: cannot read value: an integer of 5000 digits" in err


# -- interop -----------------------------------------------------------------------------------------

REFERENCE = Path(__file__).parents[2] / "shared" / "reference" / "cellworld_data"
needs_reference = pytest.mark.skipif(not REFERENCE.is_dir(), reason=f"reference data not available: {REFERENCE}")


def test_export_names_the_spawn_set_as_the_lab_does(stall_file, tmp_path, capsys):
    rc, out, _ = run_cli(capsys, "export", "cellworld", str(stall_file), "--out", str(tmp_path / "out"))
    names = [Path(line).name for line in out.splitlines()]
    assert rc == 0 and "hexplan_r6.stall.spawn_locations_old" in names
    assert not any(n.endswith(".spawn_locations") for n in names)


@needs_reference
def test_import_warns_where_the_rule_does_not_reproduce_the_stored_lppo(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "import", "cellworld", str(REFERENCE), "--world", "20_05", "-o", str(tmp_path / "a.yaml"))
    assert rc == 0 and "does not reproduce the stored hexagonal.20_05.lppo" in err
    header = (tmp_path / "a.yaml").read_text()
    assert "Checked at import: the LPPO rule written does not reproduce" in header
    assert "reproduces its cell_visibility" not in header  # no claim the import did not check
    rc, _, err = run_cli(capsys, "import", "cellworld", str(REFERENCE), "--world", "21_05", "-o", str(tmp_path / "b.yaml"))
    assert rc == 0 and "warning" not in err
    assert "these rules give the stored hexagonal.21_05.lppo (35 cells)" in (tmp_path / "b.yaml").read_text()


@needs_reference
def test_importing_the_open_world_does_not_make_every_cell_an_lppo(tmp_path, capsys):
    path = tmp_path / "00_00.yaml"
    rc, _, err = run_cli(capsys, "import", "cellworld", str(REFERENCE), "--world", "00_00", "-o", str(path))
    assert rc == 0 and "selects all 331 free cells" in err
    world = build_world(load_arena(path))
    assert 2 < len(world.lppo) < 331 and np.all(world.derivative_product[world.lppo[1:-1]] > 0)


# -- hexplan bench arenas ----------------------------------------------------------------------------


def test_one_sided_fisher_test():
    from hexplan.bench.arenas import one_sided_worse

    # values of scipy.stats.fisher_exact(..., alternative="less")
    assert one_sided_worse(0, 100, 3, 100) == pytest.approx(0.1231155779, rel=1e-9)
    assert one_sided_worse(10, 100, 30, 100) == pytest.approx(0.000325205354, rel=1e-6)
    assert one_sided_worse(90, 100, 30, 100) > 0.999
    assert one_sided_worse(0, 0, 3, 100) == 1.0


def test_the_suite_draws_every_variant_and_is_seeded():
    from hexplan.arena.generate import FAMILIES, suite

    a, b = suite(60, seed=3), suite(60, seed=3)
    assert [x.doc for x in a] == [x.doc for x in b]
    assert [x.doc for x in suite(60, seed=4)] != [x.doc for x in a]
    docs = [x.doc for x in a]
    assert {x.family for x in a} == set(FAMILIES)
    assert {d["rules"] for d in docs} == {"paper", "cellworld-2022"}
    assert {(d["lppo"]["centrality"], d["lppo"]["select"], d["lppo"]["options"]) for d in docs} == {
        (c, s, o) for c in ("truncated", "eigenvector") for s in ("top-k", "percent", "threshold") for o in ("unblocked", "visible")}
    radii = [d["layout"]["radius"] for d in docs]
    speeds = [d["predator"]["speed"] for d in docs]
    densities = [x.density for x in a]
    assert 5 <= min(radii) and max(radii) <= 20 and 0.4 <= min(speeds) and max(speeds) <= 1.5
    assert 0.05 <= min(densities) and max(densities) <= 0.40


def test_bench_arenas_runs_resumes_and_reports(tmp_path, capsys, monkeypatch):
    import hexplan.cli.progress

    monkeypatch.setattr(hexplan.cli.progress, "EVERY_S", 0.0)
    out = tmp_path / "bench.jsonl"
    args = ["bench", "arenas", "--count", "2", "--episodes", "2", "--workers", "0", "--out", str(out),
            "--markdown", str(tmp_path / "t.md"), "--plot", str(tmp_path / "g.png"), "--json"]
    rc, stdout, err = run_cli(capsys, *args)
    assert "episodes: 12/12 (" in err and "\x1b[" not in err  # progress lines off a terminal (a log, CI)
    report = json.loads(stdout)
    assert rc == 0 and len(report["arenas"]) == 2
    for entry in report["arenas"]:
        for planner in ("tlppo", "pomcp", "shortest-path"):
            assert entry[planner]["n"] == 2 and 0.0 <= entry[planner]["interval"][0] <= entry[planner]["interval"][1] <= 1.0
    lines = out.read_text().splitlines()
    assert len(lines) == 1 + 2 * 3 * 2  # header, then one record per episode
    table = (tmp_path / "t.md").read_text()
    assert "bench-000-fill" in table and "mean gain over the shortest path" in table
    assert (tmp_path / "g.png").stat().st_size > 0
    rc, stdout, err = run_cli(capsys, *args)  # everything is there: nothing is played again
    assert rc == 0 and "12 episodes already in" in err and "; 0 to play" in err
    assert json.loads(stdout)["arenas"] == report["arenas"]
    rc, _, err = run_cli(capsys, *[a if a != "2" else "3" for a in args])
    assert rc != 0 and "other settings" in err
    # the stored records are read as they are kept, gzipped; an archive missing episodes is not played into
    import gzip

    packed = tmp_path / "bench.jsonl.gz"
    packed.write_bytes(gzip.compress(out.read_bytes()))
    rc, stdout, _ = run_cli(capsys, *[str(packed) if a == str(out) else a for a in args])
    assert rc == 0 and json.loads(stdout)["arenas"] == report["arenas"]
    packed.write_bytes(gzip.compress("".join(out.read_text().splitlines(keepends=True)[:-2]).encode()))
    rc, _, err = run_cli(capsys, *[str(packed) if a == str(out) else a for a in args])
    assert rc == 2 and "compressed archive" in err and "Traceback" not in err


def test_tlppo_leaves_the_shortest_path_only_for_a_better_value(tmp_path):
    from hexplan import Budget
    from hexplan.assemble import make_problem
    from hexplan.testing import FixedBelief
    from hexplan_plugins.planners.tlppo import Tlppo, TlppoParams

    problem = make_problem(load_arena(Path(__file__).parents[1] / "arenas" / "cluttered.yaml"))
    w = problem.world
    prey = int(w.start)
    # the predator believed to stand a few cells down the shortest path: straight on is a capture
    hidden = w.path(prey, int(w.goal))[4]
    on_path = lambda cell: w.distance[cell, w.goal] == w.distance[prey, w.goal] - 1  # noqa: E731
    # a margin no estimate can beat: every decision is a step along a shortest path to the goal
    # (prior 3 and the tree, ``tree_depth`` 0, the defaults this test was written for: with prior 1
    # every option here is a capture valued within 0.2 of the others, and the choice among them falls
    # on the path by tie order; the flat search values every option a capture, since each walk on to
    # the goal passes the predator: docs/planners.md, "Detours on evidence, sixth look")
    strict = Tlppo(problem, TlppoParams(detour_margin=1e9, prior=3, tree_depth=0))
    for seed in range(5):
        d = strict.decide(Observation(0, prey), FixedBelief(problem, [hidden]), Budget(branches=100), np.random.default_rng(seed))
        assert on_path(d.cell), d
    # without the margin the same searches leave the path (a wait or a detour) at least once
    free = Tlppo(problem, TlppoParams(detour_margin=0.0, prior=3, tree_depth=0))
    cells = [free.decide(Observation(0, prey), FixedBelief(problem, [hidden]), Budget(branches=100), np.random.default_rng(s)).cell
             for s in range(20)]
    assert not all(on_path(c) for c in cells)


def test_the_bench_pairs_episodes_by_seed_and_corrects_over_the_suite():
    from hexplan.bench.arenas import analyse

    def eps(arena, planner, wins, n=12):
        return [{"arena": arena, "planner": planner, "index": i, "seed": 1000 + i, "outcome": "goal" if i in wins else "capture"}
                for i in range(n)]

    rows = [{"arena": f"a{k}"} for k in range(3)]
    records = []
    for k in range(3):
        records += eps(f"a{k}", "shortest-path", set(range(11)))
        # a0: TLPPO survives 1 of the 12 episodes, the shortest path 11: 11 discordant pairs against 1
        records += eps(f"a{k}", "tlppo", {11} if k == 0 else set(range(11)))
        records += eps(f"a{k}", "pomcp", set(range(11)))
    report = analyse(rows, records, stall_steps=30)
    a0 = report["arenas"][0]["tlppo"]
    assert (a0["pairs"], a0["only_mine"], a0["only_base"]) == (12, 1, 11)
    assert a0["p_worse"] == pytest.approx(13 / 4096)
    assert a0["p_worse_holm"] == pytest.approx(3 * 13 / 4096)
    assert report["suite"]["tlppo"]["significantly_worse"] == ["a0"] == report["suite"]["tlppo"]["significantly_worse_holm"]
    # episodes of another run seed do not pair up
    for r in records:
        if r["planner"] == "tlppo":
            r["seed"] += 1
    assert analyse(rows, records, 30)["arenas"][0]["tlppo"]["pairs"] == 0
