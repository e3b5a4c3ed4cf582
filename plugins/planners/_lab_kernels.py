"""Kernel template: the lab's 2022 search, one open-loop tree over target cells (see :mod:`._lab`).

Bound to a :class:`hexplan.PredatorModel`'s ``step`` and ``moves`` by :func:`hexplan.kernels.bind`
(:class:`hexplan_plugins.planners._lab.LabSearch`). The rules are those of
``../shared/reference/lab-2022.md`` ("The search"): each simulation picks a root child by UCB1, then
plays up to ``horizon`` time steps, each worth the step reward, the goal's reward or the capture's
(checked at the start of the step, where the predator's last turn left it), descending to a child
of the current node whenever the prey stands on its target (descending to its own cell costs no step;
with ``once``, at most one descent a step, as the lab's loop);
a simulation still going at the horizon gets the end reward; the total is averaged into every edge of
the path (``backup`` 0), or each edge gets the return from its own descent on (``backup`` 1).
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rng import uniform
from hexplan.rules import captured
from hexplan.world.routes import path_next
from hexplan_plugins.planners._search import end_value

predator_step = slot("PredatorModel.step")
predator_moves = slot("PredatorModel.moves")

SAME, DISCOUNTED = 0, 1  # backup rules


@numba.njit(cache=True)
def expand(node, node_cell, node_edge0, node_nedge, edge_target, edge_child, edge_n, edge_q, counts, opt_ptr, opt_idx):
    """Give ``node`` the options of its cell as unvisited edges."""
    cell = node_cell[node]
    a, b = opt_ptr[cell], opt_ptr[cell + 1]
    e0 = counts[1]
    for k in range(b - a):
        edge_target[e0 + k] = opt_idx[a + k]
        edge_child[e0 + k] = -1
        edge_n[e0 + k] = 0
        edge_q[e0 + k] = 0.0
    node_edge0[node] = e0
    node_nedge[node] = b - a
    counts[1] = e0 + (b - a)


@numba.njit(cache=True)
def ucb1(e0, m, visits, edge_n, edge_q, c, rng):
    """The edge of ``e0 .. e0 + m`` with the highest ``q + c sqrt(2 ln visits / n)``; an unvisited edge
    scores +infinity; ties are broken uniformly at random (reservoir sampling). -1 when ``m`` is 0."""
    best = -1
    best_score = -np.inf
    ties = 0
    logn = np.log(visits) if visits > 0 else 0.0
    for e in range(e0, e0 + m):
        n = edge_n[e]
        score = np.inf if n == 0 else edge_q[e] + c * np.sqrt(2.0 * logn / n)
        if best < 0 or score > best_score:
            best = e
            best_score = score
            ties = 1
        elif score == best_score:
            ties += 1
            if uniform(rng) * ties < 1.0:
                best = e
    return best


@numba.njit(cache=True)
def search(w, pparams, code, radius, los, rewards, states, root_cell, horizon, c, backup, once, last_best, opt_ptr, opt_idx,
           node_cell, node_edge0, node_nedge, node_visits, node_last, edge_target, edge_child, edge_n, edge_q, counts, rng):
    """Run one simulation per row of ``states`` (predator states drawn from the belief); returns how many.

    Node 0 is the root at ``root_cell``; ``node_visits`` counts the visits of a node's edges (UCB1's
    ``sum_j n_j``), ``node_last`` the edge last chosen at a node (-1: none yet). ``once``: at most one
    descent per time step (the lab's loop), else as many as the prey stands on targets; ``last_best``:
    the backup follows ``node_last`` from the root (the lab's ``update_reward``), else the simulated
    path. ``rewards``: step, discount, capture, goal, then what a simulation the horizon
    stops gets (:func:`~hexplan_plugins.planners._search.end_value`). The caller guarantees room for ``horizon + 2`` nodes per simulation and their edges.
    """
    cap = horizon + 2
    path = np.empty(cap, dtype=np.int64)
    path_node = np.empty(cap, dtype=np.int64)
    before = np.empty(cap, dtype=np.float64)  # value gathered before the edge's descent
    g_at = np.empty(cap, dtype=np.float64)  # discount at that descent
    state = np.empty(states.shape[1], dtype=np.int32)
    step_r, gamma, capture_r, goal_r = rewards[0], rewards[1], rewards[2], rewards[3]
    for b in range(states.shape[0]):
        for k in range(states.shape[1]):
            state[k] = states[b, k]
        node = 0
        if node_nedge[0] < 0:
            expand(0, node_cell, node_edge0, node_nedge, edge_target, edge_child, edge_n, edge_q, counts, opt_ptr, opt_idx)
        e = ucb1(node_edge0[0], node_nedge[0], node_visits[0], edge_n, edge_q, c, rng)
        if e < 0:
            return 0
        node_last[0] = e
        levels = 0
        path[0] = e
        path_node[0] = 0
        before[0] = 0.0
        g_at[0] = 1.0
        levels = 1
        target = edge_target[e]
        prey = root_cell
        value = 0.0
        g = 1.0
        stopped = False
        for _ in range(horizon):
            r = step_r
            if prey == w.goal:
                value += g * (r + goal_r)
                stopped = True
                break
            if captured(w, prey, state[0], code, radius, los):
                value += g * (r + capture_r)
                stopped = True
                break
            descents = 0
            while prey == target and levels < cap and not (once and descents == 1):
                descents += 1
                child = edge_child[e]
                if child < 0:
                    child = counts[0]
                    counts[0] += 1
                    node_cell[child] = target
                    node_nedge[child] = -1
                    node_visits[child] = 0
                    node_last[child] = -1
                    edge_child[e] = child
                node = child
                if node_nedge[node] < 0:
                    expand(node, node_cell, node_edge0, node_nedge, edge_target, edge_child, edge_n, edge_q, counts, opt_ptr, opt_idx)
                e = ucb1(node_edge0[node], node_nedge[node], node_visits[node], edge_n, edge_q, c, rng)
                if e < 0:
                    break
                node_last[node] = e
                path[levels] = e
                path_node[levels] = node
                before[levels] = value
                g_at[levels] = g
                levels += 1
                target = edge_target[e]
            if prey != target:
                nxt = path_next(w, prey, target)
                if nxt >= 0:
                    prey = nxt
            for _k in range(predator_moves(pparams, rng)):
                predator_step(w, pparams, state, np.int64(prey), rng)
            value += g * r
            g *= gamma
        if not stopped:
            value += g * end_value(w, prey, rewards)
        if last_best:
            # the lab's update_reward: from the root along each node's last chosen edge, while there is one
            node = 0
            for _lv in range(counts[0]):
                e = node_last[node]
                if e < 0:
                    break
                edge_n[e] += 1
                edge_q[e] += (value - edge_q[e]) / edge_n[e]
                node_visits[node] += 1
                node = edge_child[e]
                if node < 0:
                    break
            continue
        for lv in range(levels):
            e = path[lv]
            ret = value if backup == SAME else (value - before[lv]) / g_at[lv]
            edge_n[e] += 1
            edge_q[e] += (ret - edge_q[e]) / edge_n[e]
            node_visits[path_node[lv]] += 1
    return states.shape[0]


@numba.njit(cache=True)
def choose_ucb1(e0, m, visits, edge_n, edge_q, c, rng):
    """The lab's decision: UCB1 with its exploration term, as in the search (an unvisited edge wins)."""
    return ucb1(e0, m, visits, edge_n, edge_q, c, rng)

