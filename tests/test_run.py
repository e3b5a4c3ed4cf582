"""``hexplan run`` and the agent loop: summaries, logs, seeds, subsets, errors, interrupts."""

from __future__ import annotations

import io
import json
import textwrap

import numpy as np
import pytest

from hexplan import Budget, Decision, EpisodeTask
from hexplan.agent import (Agent, EpisodeLog, Session, episode_seed, run_episodes, run_tasks, strip_timing,
                           summarize)
from hexplan.cli.app import main
from hexplan.simulation import InvalidMove


@pytest.fixture
def arena(tmp_path):
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent("""
        name: runner
        layout: {radius: 5}
        obstacles: [20, 21, 30, 31, 32, 45, 46, 58, 59, 60, 70]
        predator: {speed: 0.6, randomness: 0.2}
    """))
    return path


def cli(capsys, *args):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def records(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_run_prints_survival_interval_outcomes_and_times(arena, capsys):
    code, out, err = cli(capsys, "run", arena, "--planner", "shortest-path", "--episodes", 12, "--seed", 3, "-q")
    assert code == 0, err
    assert "survival" in out and "95% Wilson interval" in out and "captures" in out and "timeouts" in out
    assert "p50" in out and "p99" in out
    assert "Traceback" not in err


def test_run_json_is_one_object_with_consistent_counts(arena, capsys):
    code, out, _ = cli(capsys, "run", arena, "-p", "shortest-path", "-n", 20, "--seed", 4, "--json", "-q")
    assert code == 0
    report = json.loads(out)
    assert report["episodes"] == 20 == len(report["results"])
    assert report["survived"] + report["captures"] + report["timeouts"] == 20
    lo, hi = report["interval"]
    assert 0 <= lo <= report["survival"] <= hi <= 1
    assert report["ms_p50"] is not None and report["ms_p50"] <= report["ms_p99"]
    assert report["planner"] == "shortest-path" and report["filter"] == "particle" and report["transport"] == "sim"


def test_log_has_a_header_one_record_per_step_and_one_end_per_episode(arena, tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    code, out, _ = cli(capsys, "run", arena, "-p", "shortest-path", "-n", 5, "--seed", 1, "--log", log, "--json", "-q")
    assert code == 0
    recs = records(log)
    assert recs[0]["type"] == "run" and recs[0]["arena"]["radius"] == 5 and recs[0]["arena"]["lppo"]
    steps = [r for r in recs if r["type"] == "step"]
    ends = [r for r in recs if r["type"] == "end"]
    assert [e["episode"] for e in ends] == list(range(5))
    report = json.loads(out)
    for e, res in zip(ends, report["results"]):
        mine = [s for s in steps if s["episode"] == e["episode"]]
        assert [s["step"] for s in mine] == list(range(e["steps"]))  # one decision per prey step
        assert e["outcome"] == res["outcome"]
        for s in mine:
            assert {"prey", "predator", "seen", "decision", "ms", "branches", "belief"} <= set(s)
            assert s["seen"] in (-1, s["predator"])
            assert s["belief"]["top"] and abs(sum(p for _, p in s["belief"]["top"]) - 1) < 0.2 or len(s["belief"]["top"]) == 24
        # consecutive steps: the decision is where the prey is at the next step
        for a, b in zip(mine, mine[1:]):
            assert a["decision"] == b["prey"]


def test_same_seed_same_log_apart_from_timing(arena, tmp_path, capsys):
    logs = []
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        path = tmp_path / f"{name}.jsonl"
        assert cli(capsys, "run", arena, "-p", "shortest-path", "-n", 6, "--seed", seed, "--log", path, "-q", "--filter", "occupancy")[0] == 0
        logs.append([strip_timing(r) for r in records(path)])
    assert logs[0] == logs[1]
    assert logs[0] != logs[2]
    raw = [records(tmp_path / "a.jsonl"), records(tmp_path / "b.jsonl")]
    assert any(x != y for x, y in zip(*raw))  # timing fields do differ: the comparison above stripped them


def test_any_subset_of_episodes_reproduces_on_its_own(arena):
    everything = run_episodes(arena, "shortest-path", 10, seed=5, episodes=8)
    alone = run_episodes(arena, "shortest-path", 10, seed=5, indices=[6, 2])
    drop = lambda r: strip_timing({k: v for k, v in r.items()})  # noqa: E731
    assert drop(alone[0]) == drop(everything[6]) and drop(alone[1]) == drop(everything[2])
    assert len({r["seed"] for r in everything}) == 8
    assert everything[3]["seed"] == episode_seed(5, 3) != episode_seed(6, 3)


def test_run_tasks_gives_the_same_results_as_run_episodes(arena):
    budget = Budget(branches=10)
    tasks = [EpisodeTask(str(arena), "shortest-path", budget, seed=2, index=i, variant="v") for i in (4, 1, 3)]
    got = run_tasks(tasks)
    want = run_episodes(arena, "shortest-path", budget, seed=2, indices=[4, 1, 3])
    assert [strip_timing({k: v for k, v in g.items() if k not in ("index", "variant")}) for g in got] == [strip_timing(w) for w in want]
    assert [g["index"] for g in got] == [4, 1, 3] and all(g["variant"] == "v" for g in got)


def test_shortest_path_walks_the_shortest_path(tmp_path):
    from hexplan.arena import load_arena
    from hexplan.assemble import make_problem

    body = "name: safe\nlayout: {radius: 4}\nobstacles: [25, 26, 27]\ncapture: {rule: same-cell}\n"
    path = tmp_path / "safe.yaml"
    path.write_text(body)
    world = make_problem(load_arena(path)).world
    route = world.path(world.start, world.goal)
    away = next(int(c) for c in world.free_cells if world.distance[c, route].min() >= 2)
    # a predator that (almost) never moves, away from the route: shortest-path always reaches the goal
    path.write_text(body + f"predator: {{speed: 0.001, spawn: {{rule: cells, cells: [{away}]}}}}\n")
    for r in run_episodes(path, "shortest-path", 1, seed=0, episodes=3):
        assert r["outcome"] == "goal" and r["survived"]
        assert r["steps"] == len(route) - 1 == world.distance[world.start, world.goal]


def test_summary_counts_and_percentiles():
    rs = [{"outcome": o, "steps": 3, "decision_ms": [1.0, 2.0, 3.0]} for o in ("goal", "goal", "capture", "timeout")]
    s = summarize(rs)
    assert (s["episodes"], s["survived"], s["captures"], s["timeouts"]) == (4, 2, 1, 1)
    assert s["survival"] == 0.5 and s["interval"][0] < 0.5 < s["interval"][1]
    assert s["ms_p50"] == 2.0 and s["decisions"] == 12


class _Wrong:
    """A planner that jumps straight to the goal: an invalid move."""

    def __init__(self, goal):
        self.goal = goal

    def reset(self, rng):
        pass

    def decide(self, observation, belief, budget, rng):
        return Decision(cell=self.goal)


def test_an_invalid_decision_is_a_clear_error(arena):
    with Session(arena, "shortest-path", 5) as s:
        s.planner = _Wrong(int(s.problem.world.goal))
        with pytest.raises(InvalidMove, match="neither its cell nor a free neighbour"):
            s.play(0, [0])


def test_ctrl_c_leaves_a_complete_log(arena):
    buf = io.StringIO()
    calls = []

    def interrupt(index, step):
        calls.append(step)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_episodes(arena, "shortest-path", 5, seed=1, episodes=4, log=EpisodeLog(buf), on_step=interrupt)
    recs = [json.loads(x) for x in buf.getvalue().splitlines()]
    assert recs[-1]["type"] == "end" and recs[-1]["outcome"] == "interrupted"
    assert sum(r["type"] == "step" for r in recs) >= 3


class _DeadlineTransport:
    """Wraps a transport and pretends the world gives 12.5 ms per decision."""

    def __init__(self, inner):
        self.inner = inner

    def start_episode(self, index, seed):
        return self.inner.start_episode(index, seed)

    def act(self, decision):
        return self.inner.act(decision)

    def deadline_ms(self):
        return 12.5

    def faults(self):
        return {"late": 0}

    def close(self):
        self.inner.close()


class _Recorder:
    def __init__(self, inner):
        self.inner, self.budgets = inner, []

    def reset(self, rng):
        self.inner.reset(rng)

    def decide(self, observation, belief, budget, rng):
        self.budgets.append(budget)
        return self.inner.decide(observation, belief, budget, rng)


def test_a_transport_deadline_caps_the_planner_budget(arena):
    with Session(arena, "shortest-path", Budget(branches=50, ms=40.0)) as s:
        agent = Agent(s.problem, _Recorder(s.planner), s.belief, _DeadlineTransport(s.transport), s.budget)
        result = agent.run_episode(0, 0)
    assert all(b.ms == 12.5 and b.branches == 50 for b in agent.planner.budgets)
    assert result["faults"] == {"late": 0}


@pytest.mark.parametrize("args, message", [
    (["-p", "no-such-planner"], "unknown planner"),
    (["-p", "shortest-path", "--filter", "particles"], "unknown filter"),
    (["-p", "shortest-path", "--transport", "carrier-pigeon"], "unknown transport"),
    (["-p", "shortest-path", "--budget", "0"], "at least 1"),
    (["-p", "shortest-path", "--budget-ms", "-3"], "positive"),
    (["-p", "shortest-path", "--set", "predator.sped=2"], "did you mean"),
    (["-p", "shortest-path", "--transport-opt", "novalue"], "key=value"),
])
def test_bad_input_is_a_message_and_a_non_zero_exit(arena, capsys, args, message):
    code, out, err = cli(capsys, "run", arena, *args, "-q")
    assert code != 0
    assert message in err and "Traceback" not in err


def test_missing_arena_and_unwritable_log(arena, tmp_path, capsys):
    code, _, err = cli(capsys, "run", tmp_path / "nope.yaml", "-p", "shortest-path", "-q")
    assert code != 0 and "nope.yaml" in err and "Traceback" not in err
    code, _, err = cli(capsys, "run", arena, "-p", "shortest-path", "-q", "--log", tmp_path / "no" / "dir" / "x.jsonl")
    assert code != 0 and "cannot write the log" in err


def test_transport_options_reach_the_factory(arena):
    with Session(arena, "shortest-path", 3, transport_options={"connect": "tcp/127.0.0.1:1", "x": 2}) as s:
        assert s.transport.options == {"connect": "tcp/127.0.0.1:1", "x": 2}


def test_episode_seeds_are_63_bit_and_distinct():
    seeds = {episode_seed(s, i) for s in range(3) for i in range(200)}
    assert len(seeds) == 600 and all(0 <= x < 2**63 for x in seeds)
    assert isinstance(np.random.SeedSequence(episode_seed(0, 0)).entropy, int)


def test_the_fault_line_shows_only_counters_that_are_not_zero(capsys):
    from hexplan.cli.commands.run import _print_summary

    report = {"budget": {"branches": 10, "ms": None}, "interval": [0.1, 0.9], "arena": "a", "rules": "paper", "planner": "p",
              "filter": "f", "transport": "t", "seed": 0, "survival": 0.5, "survived": 1, "episodes": 2, "captures": 1,
              "timeouts": 0, "interrupted": 0, "ms_p50": 1.0, "ms_p99": 2.0, "decisions": 9, "log": None,
              "faults": {"late": 0, "lost": 2, "malformed": 0}}
    _print_summary(report)
    lines = capsys.readouterr().out.splitlines()
    assert [line for line in lines if line.startswith("faults")] == ["faults  lost 2"]
    _print_summary({**report, "faults": {"late": 0}})
    assert not any(line.startswith("faults") for line in capsys.readouterr().out.splitlines())
