"""Kernel template: POMCP's simulations, calling the simulated turn (see :mod:`hexplan_plugins.planners.pomcp`).

Bound to a game's turn (:func:`hexplan_plugins.planners._search.search_kernels`, itself bound to the
predator's kernels) by :func:`hexplan.kernels.bind`, so that the search is compiled once and cached
on disk.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rng import integer
from hexplan.rules import captured_at
from hexplan.world.routes import path_distance
from hexplan_plugins.planners._search import (
    CAPTURE, GOAL, ONGOING, STAY, borrowed, borrowed_world, end_value, step_reward, walk, walk_to_goal,
)

ACTIONS = 7  # the 6 neighbour directions and "stay"

play_step = slot("_turn.play_step, bound to the predator")
predator_step = slot("PredatorModel.step")
predator_moves = slot("PredatorModel.moves")
goal_rollout = slot("_turn.goal_rollout, bound to the predator")


@numba.njit(cache=True, inline="always")
def move_target(neighbours, cell, action):
    """The cell action ``action`` leads to from ``cell`` (-1: into a wall); ``neighbours``: the
    world's (not the world: a reference count per array it holds, seven times a tree level)."""
    if action == STAY:
        return cell
    return neighbours[cell, action]


@numba.njit(cache=True)
def random_rollout(w, pparams, state, prey, steps, code, radius, los, rewards, rng):
    """Discounted return of uniformly random valid moves for at most ``steps`` steps (then the end
    value, :func:`~hexplan_plugins.planners._search.end_value`).

    Each step is ``play_step``'s, written out: an inlined call binds every array it receives (the world's
    eleven) to a reference count, and that cost a third of a rollout step under the lab's rules.
    """
    total = 0.0
    g = 1.0
    neighbours, positions, visible, goal = w.neighbours, w.positions, w.visible, w.goal
    for _ in range(steps):
        count = 1  # stay is always valid
        for k in range(6):
            if neighbours[prey, k] >= 0:
                count += 1
        pick = integer(rng, count)
        nxt = prey
        for k in range(6):
            if neighbours[prey, k] >= 0:
                if pick == 0:
                    nxt = neighbours[prey, k]
                    break
                pick -= 1
        if nxt == goal:
            out = GOAL
        elif captured_at(positions, visible, nxt, state[0], code, radius, los):
            out = CAPTURE
        else:
            out = ONGOING
            for _ in range(predator_moves(pparams, rng)):
                predator_step(w, pparams, state, np.int64(nxt), rng)
                if captured_at(positions, visible, nxt, state[0], code, radius, los):
                    out = CAPTURE
                    break
        total += step_reward(out, g, rewards)
        if out != ONGOING:
            return total
        g *= rewards[1]
        prey = nxt
    return total + g * end_value(w, prey, rewards)


@numba.njit(cache=True)
def free_run_leaf(w, prey, steps, rewards):
    """The ``free-run`` leaf value: walking the shortest path to the goal with no predator for at most
    ``steps`` steps (then the end value at the cell reached; standing still if the goal is unreachable)."""
    d = path_distance(w, prey, w.goal)
    if 0 <= d <= steps:
        return walk_to_goal(d, rewards)
    tail = rewards[4]
    if rewards[5] != 0.0:  # the end value is the free run from where the walk stops
        tail = walk_to_goal(d - steps if d >= 0 else -1, rewards)
    return walk(steps, rewards) + rewards[1] ** steps * tail


@numba.njit(cache=True, nogil=True)  # root-parallel workers run it in threads of one process
def simulate(w, pparams, code, radius, los, rewards, states, rows, root_cell, horizon, exploration, rollout,
             h_prey, h_visits, a_n, a_q, a_head, o_obs, o_node, o_next, counts, rng):
    """Run one simulation per row of ``states`` (sampled predator states); returns the simulations run.

    ``rows``: each state's own predator parameters, ``(len(states), len(pparams))``, or
    ``(0, len(pparams))``: every simulation plays ``pparams`` (see the TLPPO search's ``rows``).

    ``counts`` = (history nodes, observation entries) in use; node 0 is the root. The caller guarantees
    room for one node and one entry per simulation.
    """
    path_node = np.empty(horizon + 1, dtype=np.int64)
    path_action = np.empty(horizon + 1, dtype=np.int64)
    path_r = np.empty(horizon + 1, dtype=np.float64)
    state = np.empty(states.shape[1], dtype=np.int32)
    own = pparams.copy()  # what a simulation plays: its row is written here, never into the model's array
    return _simulate(borrowed_world(w), borrowed(own), code, radius, los, borrowed(rewards),
                     borrowed(states), borrowed(rows), root_cell, horizon, exploration, rollout, borrowed(h_prey), borrowed(h_visits),
                     borrowed(a_n), borrowed(a_q), borrowed(a_head), borrowed(o_obs), borrowed(o_node), borrowed(o_next),
                     borrowed(counts), borrowed(rng), borrowed(path_node), borrowed(path_action), borrowed(path_r),
                     borrowed(state))


@numba.njit(cache=True)
def _simulate(w, pparams, code, radius, los, rewards, states, rows, root_cell, horizon, exploration, rollout,
              h_prey, h_visits, a_n, a_q, a_head, o_obs, o_node, o_next, counts, rng, path_node, path_action, path_r, state):
    neighbours, visible = w.neighbours, w.visible
    unseen = neighbours.shape[0]
    discount = rewards[1]
    for b in range(states.shape[0]):
        for k in range(states.shape[1]):
            state[k] = states[b, k]
        if rows.shape[0] > 0:
            for k in range(rows.shape[1]):
                pparams[k] = rows[b, k]
        node = 0
        prey = root_cell
        depth = 0
        leaf = 0.0
        out = ONGOING
        while depth < horizon:
            if node != 0 and h_visits[node] == 0:
                if rollout == 0:
                    leaf = random_rollout(w, pparams, state, prey, horizon - depth, code, radius, los, rewards, rng)
                elif rollout == 2:
                    leaf = free_run_leaf(w, prey, horizon - depth, rewards)
                else:
                    leaf = goal_rollout(w, pparams, state, prey, horizon - depth, code, radius, los, rewards, rng)
                break
            # UCB1 over valid moves; untried ones first, from a random offset
            best = -1
            best_score = -np.inf
            logn = np.log(max(h_visits[node], 1))
            offset = integer(rng, ACTIONS)
            for j in range(ACTIONS):
                a = (j + offset) % ACTIONS
                if move_target(neighbours, prey, a) < 0:
                    continue
                n = a_n[node, a]
                if n == 0:
                    best = a
                    break
                score = a_q[node, a] + exploration * np.sqrt(logn / n)
                if score > best_score:
                    best_score = score
                    best = a
            nxt = move_target(neighbours, prey, best)
            out = play_step(w, pparams, state, prey, nxt, code, radius, los, rng)
            path_node[depth] = node
            path_action[depth] = best
            path_r[depth] = step_reward(out, 1.0, rewards)
            depth += 1
            if out != ONGOING:
                break
            obs = state[0] if visible[nxt, state[0]] else unseen
            entry = a_head[node, best]
            while entry >= 0 and o_obs[entry] != obs:
                entry = o_next[entry]
            if entry < 0:
                child = counts[0]
                counts[0] += 1
                h_prey[child] = nxt
                h_visits[child] = 0
                for k in range(ACTIONS):
                    a_n[child, k] = 0
                    a_q[child, k] = 0.0
                    a_head[child, k] = -1
                entry = counts[1]
                counts[1] += 1
                o_obs[entry] = obs
                o_node[entry] = child
                o_next[entry] = a_head[node, best]
                a_head[node, best] = entry
            node = o_node[entry]
            prey = nxt
        if depth >= horizon and out == ONGOING:
            leaf = end_value(w, prey, rewards)  # the tree itself reached the horizon
        if depth < horizon and node != 0 and h_visits[node] == 0:
            h_visits[node] = 1  # the node valued by the rollout now counts as visited
        g = leaf
        for d in range(depth - 1, -1, -1):
            g = path_r[d] + discount * g
            nd = path_node[d]
            a = path_action[d]
            h_visits[nd] += 1
            a_n[nd, a] += 1
            a_q[nd, a] += (g - a_q[nd, a]) / a_n[nd, a]
    return states.shape[0]


@numba.njit(cache=True, nogil=True)
def reroot(h_prey, h_visits, a_n, a_q, a_head, o_obs, o_node, o_next, child,
           n_prey, n_visits, n_a_n, n_a_q, n_a_head, n_o_obs, n_o_node, n_o_next, n_counts):
    """Copy the subtree under node ``child`` into the ``n_`` arrays with ``child`` as its root (node 0);
    returns the nodes copied.

    Nodes are renumbered breadth first and every entry list keeps its order, so a search that goes on
    from the copy makes exactly the choices it would make from the subtree.
    """
    queue = np.empty(n_prey.shape[0], dtype=np.int64)  # old node of each new node
    queue[0] = child
    tail = 1
    entries = 0
    head = 0
    while head < tail:
        old = queue[head]
        new = head
        head += 1
        n_prey[new] = h_prey[old]
        n_visits[new] = h_visits[old]
        for a in range(ACTIONS):
            n_a_n[new, a] = a_n[old, a]
            n_a_q[new, a] = a_q[old, a]
            n_a_head[new, a] = -1
            prev = -1
            e = a_head[old, a]
            while e >= 0:
                n_o_obs[entries] = o_obs[e]
                n_o_node[entries] = tail
                n_o_next[entries] = -1
                queue[tail] = o_node[e]
                tail += 1
                if prev < 0:
                    n_a_head[new, a] = entries
                else:
                    n_o_next[prev] = entries
                prev = entries
                entries += 1
                e = o_next[e]
    n_counts[0] = tail
    n_counts[1] = entries
    return tail
