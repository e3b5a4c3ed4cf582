"""Why the exact ``occupancy`` filter loses to particles against the fast predator (issue 20).

Two measurements on an arena (the imported 21_05 with the fast predator's settings, by default):

1. ``rows``: the occupancy filter's one-turn transition (the reactive plugin's exact turn,
   ``PredatorModel.transition``) against Monte-Carlo of the predator's own kernels from the same
   ``place``d state: the total variation distance per (cell, prey) pair.
2. ``chase``: what the filter forgets. The predator sees the prey at ``p`` and starts chasing it; the
   prey then stands at an unseen cell ``q`` next to ``p``. After k unseen turns, where is the predator?
   The truth: the kernels played from the chasing state (destination ``p`` kept, as the particle
   filter's particles keep it). The occupancy filter: its cell belief, moved by the exact turn (without
   its small ``mix``) and conditioned on "unseen" each turn. Printed: the mean distance in hops from the predator to ``p``
   (where the chase heads) by each, and their total variation distance.

    python docs/scripts/occupancy_memory.py 21_05.yaml --set lppo.depth=3 --set predator.speed=1.5 \
        --set predator.randomness=0.1
"""

from __future__ import annotations

import argparse

import numba
import numpy as np

from hexplan.arena import load_arena, parse_overrides
from hexplan.assemble import make_problem
from hexplan.rules import capture_args, captured
from hexplan_plugins.predators import reactive


@numba.njit(cache=True)
def _turns(w, params, start, prey, code, radius, los, rng, turns, ends):
    """``ends[m, k]``: the predator's cell after turn k + 1 from state ``start`` (-1: the prey caught)."""
    state = start.copy()
    for m in range(ends.shape[0]):
        state[:] = start
        alive = True
        for k in range(turns):
            if alive:
                for _ in range(reactive.moves(params, rng)):
                    reactive.step(w, params, state, prey, rng)
                    if captured(w, prey, state[0], code, radius, los):
                        alive = False
                        break
            ends[m, k] = state[0] if alive else -1


@numba.njit(cache=True)
def _placed_turn(w, params, cell, prey, code, radius, los, rng, state, ends):
    """``ends[m]``: one turn from a state ``place``d at ``cell`` (-1: a capture)."""
    for m in range(ends.shape[0]):
        reactive.place(w, params, cell, prey, rng, state)
        out = cell
        for _ in range(reactive.moves(params, rng)):
            reactive.step(w, params, state, prey, rng)
            out = state[0]
            if captured(w, prey, out, code, radius, los):
                out = -1
                break
        ends[m] = out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("arena")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--draws", type=int, default=20_000)
    ap.add_argument("--turns", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    problem = make_problem(load_arena(a.arena, parse_overrides(a.set)))
    model, w = problem.predator, problem.world.arrays()
    cap = capture_args(problem.capture)
    t = model.transition(model, w, cap)
    rng = np.random.default_rng(a.seed)
    stream = np.array([a.seed + 1, 12345], np.uint64)
    cells = np.asarray(w.free_cells)
    state = np.zeros(model.state_size, np.int32)

    tv = []
    for _ in range(a.pairs):
        cell, prey = (int(x) for x in rng.choice(cells, 2, replace=False))
        ends = np.zeros(a.draws, np.int32)
        _placed_turn(w, model.params, cell, prey, *cap, stream, state, ends)
        sampled = np.bincount(ends[ends >= 0], minlength=t.size) / a.draws
        tv.append(0.5 * np.abs(sampled - t.row(cell, prey)).sum())
    print(f"rows: {a.pairs} (cell, prey) pairs, {a.draws} draws each: total variation exact turn vs kernels "
          f"median {np.median(tv):.4f}, max {np.max(tv):.4f} (sampling error ~{1 / np.sqrt(a.draws):.3f})")

    hops_true = np.zeros(a.turns)
    hops_occ = np.zeros(a.turns)
    tvs = np.zeros(a.turns)
    done = 0
    start_hops = 0
    visible, nb = np.asarray(w.visible), np.asarray(w.neighbours)
    dist = np.asarray(problem.world.distance)
    while done < a.pairs:
        p = int(rng.choice(cells))
        seers = cells[visible[cells, p] & (dist[cells, p] >= 3)]
        if len(seers) == 0:
            continue
        c = int(rng.choice(seers))
        q = next((int(q) for q in nb[p] if q >= 0 and not visible[c, q]), None)
        if q is None:
            continue
        # the chasing state: placed at c seeing the prey at p (destination p), then the prey steps to q
        reactive.place(w, model.params, c, p, stream, state)
        ends = np.zeros((a.draws, a.turns), np.int32)
        _turns(w, model.params, state.copy(), q, *cap, stream, a.turns, ends)
        belief = np.zeros(t.size)
        belief[c] = 1.0
        unseen = ~visible[q]
        ok = np.ones(a.draws, bool)
        row = np.zeros((3, a.turns))
        for k in range(a.turns):
            # the truth, conditioned as the filter is: alive and unseen at every turn so far
            ok &= ends[:, k] >= 0
            ok[ok] &= unseen[ends[ok, k]]
            belief = t.turn(belief, q) * unseen
            if belief.sum() <= 0 or ok.sum() < 100:
                break  # the chase mostly ended (caught, or the prey seen): not counted
            belief = belief / belief.sum()
            truth = np.bincount(ends[ok, k], minlength=t.size) / ok.sum()
            to_p = np.where(dist[:, p] >= 0, dist[:, p], 0)
            row[:, k] = truth @ to_p, belief @ to_p, 0.5 * np.abs(truth - belief).sum()
        else:
            start_hops += dist[c, p]
            hops_true += row[0]
            hops_occ += row[1]
            tvs += row[2]
            done += 1
    print(f"chase: {a.pairs} chases (predator sees the prey at p from 3+ hops, the prey steps to an unseen q)")
    print(f"the predator started {start_hops / done:.2f} hops from p on average")
    print("turn | mean hops from the predator to p: kernels (the particles' model) | occupancy filter | total variation")
    for k in range(a.turns):
        print(f"{k + 1} | {hops_true[k] / done:.3f} | {hops_occ[k] / done:.3f} | {tvs[k] / done:.3f}")


if __name__ == "__main__":
    main()
