"""``hexplan bench planners``: decision times and throughput of TLPPO and POMCP, and POMCP against pomdp_py.

For each world (the lab's 21_05, imported from a cellworld_data checkout, and the project's
cluttered arena) and each planner and budget, episodes are played through the ordinary agent loop
(particle belief, lockstep simulator) until enough decisions are timed; compilation is done by a
warm-up episode first. It prints branches per second, decision time p50/p99 and episodes per second.
Then the same POMCP problem (same world, predator rules, rewards, horizon, discount, exploration and
number of simulations) is planned by pomdp_py's POMCP from the same belief particles, and the speed
ratio is printed. Numbers are wall-clock on whatever else the machine is doing: never asserted.

``--workers 1,2`` adds one POMCP row per worker count (``plugins.pomcp.workers``), their episodes
played in turn so that they share the machine's load alike; ``--episode-decisions N``
ends each timed episode after N decisions, so that large budgets (the paper's 175,000) are timed in
minutes; each row also gives the process's CPU seconds per decision (all threads) and, with
``plugins.pomcp.reuse``, the mean root visits kept from the last decision.
"""

from __future__ import annotations

import json
import os
import random
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import typer

from hexplan.cli.app import bench_app, say, stderr
from hexplan.cli.commands._bench_worlds import bench_worlds
from hexplan.cli.options import KEY_VALUE, split_commas

DEFAULT_BUDGETS = "100,1000,10000"
class _Cut(Exception):
    """Raised from the step callback to end an episode after ``--episode-decisions`` decisions."""


def _play_cut(session, seed: int, index: int, cut: int, log=None) -> dict[str, Any]:
    """Episode ``index``, ended after ``cut`` decisions: its decision times and branches, as a result dict."""
    planner = session.planner
    ms: list[float] = []
    branches: list[int] = []
    reused: list[int] = []
    decide = planner.decide

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        d = decide(*args, **kwargs)
        ms.append((time.perf_counter() - t0) * 1000.0)
        branches.append(int(d.branches))
        if "reused" in d.info:  # POMCP's tree reuse: root visits carried over from the last decision
            reused.append(int(d.info["reused"]))
        return d

    def on_step(_index: int, _step: int) -> None:
        if len(ms) >= cut:
            raise _Cut

    planner.decide = timed
    try:
        (result,) = session.play(seed, [index], log, on_step=on_step)
    except _Cut:
        result = {"survived": False, "cut": True}
    finally:
        del planner.decide
    return {**result, "decision_ms": ms, "decisions": len(ms), "branches_mean": float(np.mean(branches)) if branches else 0.0,
            "reused": reused}


def _time_planner(arenas: list, planner: str, budget: int, decisions: int, max_episodes: int, seed: int,
                  cut: int = 0, logged: bool = False) -> list[dict[str, Any]]:
    """Per arena variant (several: the ``--workers`` counts), play episodes until ``decisions`` decisions
    are timed (after one warm-up episode). The variants take turns episode by episode, so that they
    share whatever else the machine is doing. With ``cut``, each episode ends after that many decisions
    (the warm-up one after two). ``logged``: the episodes are logged (to nowhere), as with ``--log``, so
    that the planners report their options (``Decision.options``)."""
    from contextlib import ExitStack

    from hexplan.agent import EpisodeLog, Session
    from hexplan.components import Budget
    from hexplan.stats import percentile

    log = EpisodeLog(None) if logged else None  # records built as for a log file, and dropped

    def play(session, s: int, index: int, n: int) -> dict[str, Any]:
        return _play_cut(session, s, index, n, log) if cut else session.play(s, [index], log)[0]

    with ExitStack() as stack:
        sessions = [stack.enter_context(Session(a, planner, Budget(branches=budget))) for a in arenas]
        for session in sessions:
            play(session, seed + 10_000, 0, 2)  # warm-up: numba compiles its kernels for this problem here
        runs = [{"ms": [], "branches": 0, "episodes": 0, "elapsed": 0.0, "cpu": 0.0, "survived": 0, "reused": []} for _ in arenas]
        while any(len(r["ms"]) < decisions and r["episodes"] < max_episodes for r in runs):
            for session, r in zip(sessions, runs):
                if len(r["ms"]) >= decisions or r["episodes"] >= max_episodes:
                    continue
                t0, c0 = time.perf_counter(), time.process_time()
                result = play(session, seed, r["episodes"], cut)
                r["elapsed"] += time.perf_counter() - t0
                r["cpu"] += time.process_time() - c0
                r["ms"].extend(result["decision_ms"])
                r["branches"] += int(round(result["branches_mean"] * result["decisions"]))
                r["survived"] += bool(result["survived"])
                r["reused"].extend(result.get("reused", []))
                r["episodes"] += 1
    rows = []
    for arena, r in zip(arenas, runs):
        ms, episodes, elapsed = r["ms"], r["episodes"], r["elapsed"]
        total_ms = float(np.sum(ms))
        rows.append({
            "planner": planner, "budget": budget, "workers": arena.plugins.get(planner, {}).get("workers") if planner == "pomcp" else None,
            "decisions": len(ms), "episodes": episodes, "survived": r["survived"],
            "cpu_s_per_decision": r["cpu"] / len(ms) if ms else None,
            "reused_mean": float(np.mean(r["reused"])) if r["reused"] else None,
            "branches_per_s": r["branches"] / (total_ms / 1000.0) if total_ms > 0 else None,
            "ms_p50": percentile(ms, 50), "ms_p99": percentile(ms, 99),
            "episodes_per_s": episodes / elapsed if elapsed > 0 else None,
            "episode_s": elapsed / episodes if episodes else None,
        })
    return rows


# -- the same POMCP problem through pomdp_py ----------------------------------------------------------------

def _pomdp_py_problem(problem, horizon: int, discount: float, exploration: float):
    """pomdp_py models of ``problem`` (reactive predator, capture rule, rewards) in plain Python.

    The generative model mirrors the ``reactive`` kernels rule for rule, with lookups precomputed into
    Python lists (the fastest form pomdp_py's Python models can take; calling the numba kernels per
    step from Python costs ~13 us in argument conversion, more than this model's whole step).
    """
    import pomdp_py

    from hexplan.rules import capture_args, capture_mask

    arena, world = problem.arena, problem.world
    w = world.arrays()
    n = world.size
    goal = int(world.goal)
    rule = arena.predator
    if problem.predator.name != "reactive":
        return None
    speed, randomness, want_visible = rule.speed, rule.randomness, rule.destinations == "visible"
    nbrs = [[int(c) for c in row] for row in w.neighbours]
    next_hop = w.next_hop.tolist()
    visible = [set(np.flatnonzero(row).tolist()) for row in w.visible]
    dist = w.distance
    code, radius, los = capture_args(problem.capture)
    catch = [set(np.flatnonzero(capture_mask(w, c, code, radius, los)).tolist()) for c in range(n)]
    cands = w.destination_cells
    qualifying = []
    for c in range(n):
        ok = [int(d) for d in cands if d != c and dist[c, d] > 0 and (bool(w.visible[c, d]) == want_visible)]
        if not ok:
            ok = [int(d) for d in cands if dist[c, d] > 0] or [int(d) for d in w.free_cells if dist[c, d] > 0] or [c]
        qualifying.append(ok)
    r_step, r_capture, r_goal = arena.rewards.step, arena.rewards.capture, arena.rewards.goal
    class Move(pomdp_py.Action):
        """Move ``k``: towards neighbour k (0..5) or stay (6)."""

        def __init__(self, k):
            self.k = k

        def __hash__(self):
            return self.k

        def __eq__(self, other):
            return isinstance(other, Move) and other.k == self.k

    moves = [Move(k) for k in range(7)]
    actions_of = [[moves[k] for k in range(6) if nbrs[c][k] >= 0] + [moves[6]] for c in range(n)]
    whole, frac = int(speed), speed - int(speed)

    class S(pomdp_py.State):
        def __init__(self, prey, pred, dest, outcome=0):
            self.prey, self.pred, self.dest, self.outcome = prey, pred, dest, outcome

        def __hash__(self):
            return hash((self.prey, self.pred, self.dest, self.outcome))

        def __eq__(self, other):
            return isinstance(other, S) and (self.prey, self.pred, self.dest, self.outcome) == (other.prey, other.pred, other.dest, other.outcome)

    def predator_substep(pred, dest, prey):
        if prey in visible[pred]:
            dest = prey
        elif dest == pred or dest < 0 or dist[pred, dest] < 0:
            dest = random.choice(qualifying[pred])
        if randomness > 0.0 and random.random() < randomness:
            nxt = nbrs[pred][random.randrange(6)]
            return (pred, dest) if nxt < 0 else (nxt, dest)
        nxt = next_hop[pred][dest]
        return (pred, dest) if nxt < 0 or nxt == pred else (nxt, dest)

    class Transition(pomdp_py.TransitionModel):
        def sample(self, state, action):
            if state.outcome:
                return state
            k = action.k
            nxt = state.prey if k == 6 else nbrs[state.prey][k]
            if nxt == goal:
                return S(nxt, state.pred, state.dest, 1)
            if state.pred in catch[nxt]:
                return S(nxt, state.pred, state.dest, 2)
            pred, dest = state.pred, state.dest
            for _ in range(whole + (1 if random.random() < frac else 0)):
                pred, dest = predator_substep(pred, dest, nxt)
                if pred in catch[nxt]:
                    return S(nxt, pred, dest, 2)
            return S(nxt, pred, dest, 0)

    class Obs(pomdp_py.ObservationModel):
        def sample(self, next_state, action):
            if next_state.outcome:
                return pomdp_py.SimpleObservation(-2)
            return pomdp_py.SimpleObservation(next_state.pred if next_state.pred in visible[next_state.prey] else -1)

    class Reward(pomdp_py.RewardModel):
        def sample(self, state, action, next_state):
            if state.outcome:
                return 0.0
            return r_step + (r_goal if next_state.outcome == 1 else r_capture if next_state.outcome == 2 else 0.0)

    class Policy(pomdp_py.RolloutPolicy):
        def get_all_actions(self, state=None, history=None):
            return actions_of[state.prey] if state is not None else actions_of[0]

        def sample(self, state):
            return random.choice(actions_of[state.prey])

        def rollout(self, state, history=None):
            return random.choice(actions_of[state.prey])

    def decide(prey: int, states: np.ndarray, sims: int) -> tuple[int, float]:
        """pomdp_py's POMCP from the belief ``states``: the cell it moves the prey to, and its milliseconds."""
        particles = pomdp_py.Particles([S(prey, int(s[0]), int(s[1])) for s in states])
        policy = Policy()
        agent = pomdp_py.Agent(particles, policy, Transition(), Obs(), Reward())
        planner = pomdp_py.POMCP(max_depth=horizon, discount_factor=discount, num_sims=sims,
                                 exploration_const=exploration, rollout_policy=policy)
        t0 = time.perf_counter()
        action = planner.plan(agent)
        ms = (time.perf_counter() - t0) * 1000.0
        return (prey if action.k == 6 else nbrs[prey][action.k]), ms

    def plan(prey: int, states: np.ndarray, sims: int) -> float:
        return decide(prey, states, sims)[1]

    return SimpleNamespace(plan=plan, decide=decide, State=S, Move=Move, transition=Transition(), observation=Obs(), reward=Reward(), policy=Policy())


def _compare_pomdp_py(arena, sims: int, repeats: int, seed: int) -> dict[str, Any] | None:
    """Time hexplan's POMCP and pomdp_py's on the same decisions (same belief particles, same settings)."""
    try:
        import pomdp_py  # noqa: F401
    except ImportError:
        say("skipped", "pomdp_py comparison (pip install -e '.[dev]')")
        return None
    from hexplan.agent import make_filter, make_planner
    from hexplan.assemble import make_problem
    from hexplan.components import Budget, Observation

    problem = make_problem(arena)
    ours = make_planner("pomcp", problem)
    params = ours.params
    discount = float(ours.game.rewards[1])
    model = _pomdp_py_problem(problem, params.horizon, discount, params.exploration)
    if model is None:
        say("skipped", f"pomdp_py comparison (predator {problem.predator.name!r} has no Python model)")
        return None
    belief = make_filter("particle", problem)
    rng = np.random.default_rng(seed)
    random.seed(seed)
    obs = Observation(step=0, prey=int(problem.world.start))
    belief.reset(obs, rng)
    ours.decide(obs, belief, Budget(branches=10), rng)  # compile
    ours_ms, theirs_ms = [], []
    for _ in range(repeats):
        states = belief.sample(4096, rng)
        theirs_ms.append(model.plan(obs.prey, states, sims))
        ours_ms.append(ours.decide(obs, belief, Budget(branches=sims), rng).elapsed_ms)
    ours_med, theirs_med = float(np.median(ours_ms)), float(np.median(theirs_ms))
    return {"simulations": sims, "horizon": params.horizon, "hexplan_ms": ours_med, "pomdp_py_ms": theirs_med,
            "hexplan_sims_per_s": sims / ours_med * 1000.0, "pomdp_py_sims_per_s": sims / theirs_med * 1000.0,
            "ratio": theirs_med / ours_med}


def _fmt(x: Any, spec: str) -> str:
    return "-" if x is None else format(x, spec)


@bench_app.command("planners")
def bench_planners(
    arena: list[Path] = typer.Option([], "--arena", callback=split_commas, help="Arena file(s) to bench instead of the lab's 21_05 world and arenas/cluttered.yaml."),
    budgets: list[str] = typer.Option([DEFAULT_BUDGETS], "--budget", "--budgets", "-b", callback=split_commas, help="Branch budgets (repeat, or a comma list)."),
    planners: list[str] = typer.Option(["tlppo,pomcp"], "--planner", "--planners", "-p", callback=split_commas, help="Planner names (repeat, or a comma list)."),
    decisions: int = typer.Option(200, "--decisions", min=1, help="Decisions timed per planner and budget (a quarter above 1,000 branches)."),
    max_episodes: int = typer.Option(50, "--max-episodes", min=1, help="At most this many episodes per planner and budget."),
    pomdp_py_sims: int = typer.Option(1000, "--pomdp-py-sims", min=1, help="Simulations per decision in the pomdp_py comparison."),
    pomdp_py_repeats: int = typer.Option(3, "--pomdp-py-repeats", min=1, help="Decisions timed in the pomdp_py comparison."),
    no_pomdp_py: bool = typer.Option(False, "--no-pomdp-py", help="Skip the pomdp_py comparison."),
    set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="key.path=value override for the arenas (repeatable)."),
    workers: list[str] = typer.Option([], "--workers", "-w", callback=split_commas, help="POMCP worker counts (plugins.pomcp.workers: whole numbers or auto; repeat, or a comma list), one row each, their episodes interleaved; default: the arena's."),
    episode_decisions: int = typer.Option(0, "--episode-decisions", min=0, help="End each timed episode after this many decisions (0: play it out; a cut episode counts as not survived); the warm-up episode then stops after 2."),
    seed: int = typer.Option(0, "--seed", min=0),
    logged: bool = typer.Option(False, "--logged", help="Build every step's log record, as --log does, and drop it: the planners then report their options (Decision.options; docs/view.md)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Branches/s, decision p50/p99 at several budgets and episodes/s of TLPPO and POMCP; POMCP vs pomdp_py."""
    from hexplan.arena import parse_overrides
    from hexplan.errors import ConfigError, Issue

    budgets, planners = ",".join(budgets), ",".join(planners)  # the lists as one comma list, as before
    try:
        budget_list = [int(b) for b in budgets.split(",") if b.strip()]
    except ValueError:
        raise ConfigError([Issue("--budgets", 0, 0, "", f"expected comma-separated integers, got {budgets!r}")]) from None
    if not budget_list or min(budget_list) < 1:
        raise ConfigError([Issue("--budgets", 0, 0, "", "budgets must be positive integers")])
    worker_list = _worker_counts(",".join(workers))
    overrides = parse_overrides(set_)
    worlds = bench_worlds(list(arena), overrides)
    report: dict[str, Any] = {"worlds": {}, "load_average": list(os.getloadavg())}
    for name, arena_obj in worlds:
        rows = []
        for planner in [p.strip() for p in planners.split(",") if p.strip()]:
            for b in budget_list:
                counts = worker_list if planner == "pomcp" and worker_list else [None]
                want = decisions if b <= 1000 else max(1, decisions // 4)
                stderr.print(f"{name}: {planner} at {b} branches{'' if counts == [None] else ', workers ' + ' and '.join(map(str, counts))} ...")
                rows.extend(_time_planner([_with_workers(arena_obj, w) for w in counts], planner, b, want, max_episodes, seed,
                                          episode_decisions, logged))
        entry: dict[str, Any] = {"rules": arena_obj.rules, "rows": rows}
        if not no_pomdp_py and "pomcp" in planners:
            stderr.print(f"{name}: pomdp_py POMCP at {pomdp_py_sims} simulations ...")
            entry["pomdp_py"] = _compare_pomdp_py(arena_obj, pomdp_py_sims, pomdp_py_repeats, seed)
        report["worlds"][name] = entry
        if not as_json:
            _print_world(name, entry)
    if as_json:
        typer.echo(json.dumps(report, indent=2))


def _worker_counts(text: str) -> list[Any]:
    """``--workers``: whole numbers >= 1 or ``auto``, comma-separated (empty: none given)."""
    from hexplan.errors import ConfigError, Issue

    out: list[Any] = []
    for part in (p.strip() for p in text.split(",")) if text.strip() else ():
        if part == "auto":
            out.append(part)
        elif part.isdigit() and int(part) >= 1:
            out.append(int(part))
        else:
            raise ConfigError([Issue("--workers", 0, 0, "", f"expected whole numbers >= 1 or auto, comma-separated; got {text!r}")])
    return out


def _with_workers(arena, workers: Any):
    """``arena`` with ``plugins.pomcp.workers`` set to ``workers`` (unchanged when None)."""
    if workers is None:
        return arena
    import dataclasses

    return dataclasses.replace(arena, plugins={**arena.plugins, "pomcp": {**arena.plugins.get("pomcp", {}), "workers": workers}})


def _print_world(name: str, entry: dict[str, Any]) -> None:
    typer.echo(f"\n== {name} (rules {entry['rules']}) ==  load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    typer.echo(f"{'planner':<8} {'budget':>7} {'workers':>7} {'decisions':>9} {'branches/s':>11} {'p50 ms':>8} {'p99 ms':>8} "
               f"{'cpu s/dec':>9} {'reused':>8} {'episodes/s':>10} {'s/episode':>9} {'survived':>9}")
    for r in entry["rows"]:
        typer.echo(f"{r['planner']:<8} {r['budget']:>7} {_fmt(r.get('workers'), ''):>7} {r['decisions']:>9} {_fmt(r['branches_per_s'], ',.0f'):>11} "
                   f"{_fmt(r['ms_p50'], '.3f'):>8} {_fmt(r['ms_p99'], '.3f'):>8} {_fmt(r.get('cpu_s_per_decision'), '.3f'):>9} "
                   f"{_fmt(r.get('reused_mean'), ',.0f'):>8} "
                   f"{_fmt(r['episodes_per_s'], '.2f'):>10} {_fmt(r['episode_s'], '.3f'):>9} {r['survived']:>4}/{r['episodes']:<4}")
    c = entry.get("pomdp_py")
    if c:
        typer.echo(f"POMCP, {c['simulations']} simulations, horizon {c['horizon']}: hexplan {c['hexplan_ms']:.1f} ms "
                   f"({c['hexplan_sims_per_s']:,.0f} sims/s), pomdp_py {c['pomdp_py_ms']:.1f} ms "
                   f"({c['pomdp_py_sims_per_s']:,.0f} sims/s): hexplan is {c['ratio']:.1f}x faster")
