"""What ``hexplan bench planners`` measures: decision times and throughput of TLPPO and POMCP, and POMCP against pomdp_py.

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

import random
import time
from types import SimpleNamespace
from typing import Any

import numpy as np

from hexplan.bench._worlds import Note, _silent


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


def time_planner(arenas: list, planner: str, budget: int, decisions: int, max_episodes: int, seed: int,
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


def pomdp_py_problem(problem, horizon: int, discount: float, exploration: float):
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


def compare_pomdp_py(arena, sims: int, repeats: int, seed: int, note: Note = _silent) -> dict[str, Any] | None:
    """Time hexplan's POMCP and pomdp_py's on the same decisions (same belief particles, same settings);
    None, told to ``note``, when pomdp_py or a Python model of the predator is missing."""
    try:
        import pomdp_py  # noqa: F401
    except ImportError:
        note("skipped", "pomdp_py comparison (pip install -e '.[dev]')")
        return None
    from hexplan.agent import make_filter, make_planner
    from hexplan.assemble import make_problem
    from hexplan.components import Budget, Observation

    problem = make_problem(arena)
    ours = make_planner("pomcp", problem)
    params = ours.params
    discount = float(ours.game.rewards[1])
    model = pomdp_py_problem(problem, params.horizon, discount, params.exploration)
    if model is None:
        note("skipped", f"pomdp_py comparison (predator {problem.predator.name!r} has no Python model)")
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


def with_workers(arena, workers: Any):
    """``arena`` with ``plugins.pomcp.workers`` set to ``workers`` (unchanged when None)."""
    if workers is None:
        return arena
    import dataclasses

    return dataclasses.replace(arena, plugins={**arena.plugins, "pomcp": {**arena.plugins.get("pomcp", {}), "workers": workers}})
