"""Kernel template: TLPPO's tree search, calling the simulated turn (see :mod:`hexplan_plugins.planners.tlppo`).

Bound to a game's turn (:func:`hexplan_plugins.planners._search.search_kernels`, itself bound to the
predator's kernels) by :func:`hexplan.kernels.bind`, so that the search is compiled once and cached
on disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rng import integer
from hexplan.world.routes import path_next, table_distance, table_next
from hexplan_plugins.planners._search import ONGOING, borrowed, borrowed_world, end_value, step_reward

play_step = slot("_turn.play_step, bound to the predator")
goal_rollout = slot("_turn.goal_rollout, bound to the predator (unused: the search walks to the goal itself)")


#: ``rollout`` of the search: 0 walks to the goal, 1 to random options, 2 (``"none"``) none (the order of
#: ``tlppo.ROLLOUTS``): a new node is worth its walk alone.
_NO_ROLLOUT = 2


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def walk(w, pparams, state, prey, target, t, horizon, code, radius, los, rewards, rng):
    """Walk the shortest path ``prey -> target`` (one step of staying if they are equal).

    Returns ``(cell, t, reward, discount_factor, outcome)``: where the prey stopped (the target, or
    where the walk ended by goal, capture or horizon), the time, the reward discounted to the walk's
    start, and the discount over the walk's duration.
    """
    total = 0.0
    g = 1.0
    while True:
        nxt = target if target == prey else path_next(w, prey, target)
        if nxt < 0:
            nxt = prey  # unreachable (only the goal can be): the prey stays
        out = play_step(w, pparams, state, prey, nxt, code, radius, los, rng)
        total += step_reward(out, g, rewards)
        g *= rewards[1]
        t += 1
        prey = nxt
        if out != ONGOING or prey == target or t >= horizon:
            return prey, t, total, g, out


@numba.njit(cache=True, no_cfunc_wrapper=True)
def free_run_value(w, cell, target, steps_left, rewards):
    """The return of walking ``cell -> target -> goal`` with no predator within ``steps_left`` steps.

    A walk longer than that is cut there and gets the end value of a horizon (the timeout reward at the
    episode's end; with ``rewards[5]``, a cut-off horizon's free run on to the goal, i.e. the whole walk).
    """
    return _free_run_value(w.distance, w.next_hop, w.goal, cell, target, steps_left, rewards)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _free_run_value(distance, next_hop, goal, cell, target, steps_left, rewards):
    """:func:`free_run_value` on the two things of the world it reads (a root set up from Python passes
    those, not the world's arrays: a kernel call pays for each array it receives)."""
    d1 = 1 if target == cell else table_distance(distance, next_hop, cell, target)
    d2 = table_distance(distance, next_hop, target, goal)
    step, gamma = rewards[0], rewards[1]
    if d1 >= 0 and d2 >= 0 and (d1 + d2 <= steps_left or rewards[5] != 0.0):
        d = d1 + d2
        return _cost(step, gamma, d) + gamma ** (d - 1) * rewards[3]
    end = rewards[4] if rewards[5] == 0.0 else 0.0
    return _cost(step, gamma, steps_left) + gamma ** steps_left * end


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _cost(step, gamma, steps):
    """The discounted sum of ``steps`` step rewards."""
    return step * steps if gamma == 1.0 else step * (1.0 - gamma ** steps) / (1.0 - gamma)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def expand(node, node_cell, node_edge0, node_nedge, edge_target, edge_child, edge_n, edge_q, edge_m2, counts, opt_ptr, opt_idx,
           w, rewards, steps_left, prior):
    """Give ``node`` its cell's options; with ``prior`` > 0 each starts with that many virtual visits
    at its predator-free return (:func:`free_run_value`), else unvisited."""
    cell = node_cell[node]
    a, b = opt_ptr[cell], opt_ptr[cell + 1]
    e0 = counts[1]
    for k in range(b - a):
        edge_target[e0 + k] = opt_idx[a + k]
        edge_child[e0 + k] = -1
        edge_m2[e0 + k] = 0.0
        if prior > 0:
            edge_n[e0 + k] = prior
            edge_q[e0 + k] = _free_run_value(w.distance, w.next_hop, w.goal, np.int64(cell), np.int64(opt_idx[a + k]),
                                             np.int64(steps_left), rewards)
        else:
            edge_n[e0 + k] = 0
            edge_q[e0 + k] = 0.0
    node_edge0[node] = e0
    node_nedge[node] = b - a
    counts[1] = e0 + (b - a)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def root_targets(opt_ptr, opt_idx, cell, carried, goal, arm):
    """The options of a root at ``cell``: the cell's own, then the ``carried`` option (-1: none) and, with
    ``arm``, the shortest path's arm (the ``goal``), each only if it is neither the cell nor already
    there; and the index of ``carried`` among them (-1: none). A new array: a miss of the caller's
    cache costs a call, not the dozen numpy calls the same lists take in Python."""
    a, b = opt_ptr[cell], opt_ptr[cell + 1]
    own = b - a
    out = np.empty(own + 2, np.int32)
    at = -1
    has_goal = False
    for k in range(own):
        out[k] = opt_idx[a + k]
        if out[k] == carried:
            at = k
        if out[k] == goal:
            has_goal = True
    m = own
    if carried >= 0 and carried != cell and at < 0:
        out[m] = carried
        at = m
        m += 1
        if carried == goal:
            has_goal = True
    if arm and goal != cell and not has_goal:
        out[m] = goal
        m += 1
    return out[:m].copy(), at


@numba.njit(cache=True, no_cfunc_wrapper=True)
def set_root(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior, node_cell, node_time, node_edge0, node_nedge, node_visits,
             edge_target, edge_child, edge_n, edge_q, edge_m2, counts):
    """Clear the tree to a root at ``root_cell`` whose options are ``targets``, each with ``prior``
    virtual visits at its predator-free return (:func:`free_run_value`), the root's visits their sum.

    A root set up here, not expanded by the search (it has options its cell lacks), gets the prior the
    search gives the options it expands; one call, where a loop in Python paid a call per option.
    """
    m = targets.shape[0]
    counts[0] = 1
    counts[1] = m
    _write_root(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior, node_cell, node_time, node_edge0, node_nedge,
                node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, 0)
    return m


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _write_root(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior, node_cell, node_time, node_edge0, node_nedge,
                node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, e0):
    """Node 0 as a root at ``root_cell`` with options ``targets``, their edges from ``e0`` on (the
    caller reserves them in ``counts``), each with ``prior`` virtual visits at its predator-free return."""
    m = targets.shape[0]
    node_cell[0] = root_cell
    node_time[0] = 0
    node_edge0[0] = e0
    node_nedge[0] = m
    node_visits[0] = prior * m
    for k in range(m):
        e = e0 + k
        edge_target[e] = targets[k]
        edge_child[e] = -1
        edge_m2[e] = 0.0
        if prior > 0:
            edge_n[e] = prior
            edge_q[e] = _free_run_value(distance, next_hop, goal, np.int64(root_cell), np.int64(targets[k]), np.int64(steps_left), rewards)
        else:
            edge_n[e] = 0
            edge_q[e] = 0.0


@numba.njit(cache=True, no_cfunc_wrapper=True)
def carry_walking(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior,
                  src_cell, src_time, src_edge0, src_nedge, src_visits, src_target, src_child, src_n, src_q, src_m2,
                  node_cell, node_time, node_edge0, node_nedge, node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, counts,
                  e, n, q, m2, child, keep, stack):
    """A root at ``root_cell`` on the way to the option it carries (``set_root`` with ``targets``), that
    option's edge ``e`` given ``n`` kept visits at mean ``q`` and sum of squares ``m2``, and the old tree's
    subtree under it (node ``child`` of ``src_*``, -1: none) copied with visits scaled by ``keep``
    (``copy_subtree``): one call where three paid a call each (reuse does this at most decisions)."""
    set_root(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior, node_cell, node_time, node_edge0, node_nedge,
             node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, counts)
    if n <= 0:
        return
    edge_n[e] += n
    edge_q[e] = q
    edge_m2[e] = m2
    node_visits[0] += n
    if child >= 0:
        c = counts[0]
        counts[0] = c + 1
        edge_child[e] = c
        copy_subtree(src_cell, src_time, src_edge0, src_nedge, src_visits, src_target, src_child, src_n, src_q, src_m2,
                     node_cell, node_time, node_edge0, node_nedge, node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2,
                     counts, child, c, keep, stack)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def reroot_walking(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior,
                   node_cell, node_time, node_edge0, node_nedge, node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, counts,
                   e, n, q, m2, child, keep, stack):
    """:func:`carry_walking` within one tree: the new root is node 0 again, its options appended after
    the edges in use, and the carried option's subtree (node ``child``) stays where it is, its visits
    scaled by ``keep`` (:func:`scale_subtree`). The old root's other subtrees are left unreachable;
    the caller compacts the tree (``carry_walking`` into a second one) before they fill it.

    The kept statistics are those ``carry_walking`` gives, so the search that follows makes the same
    choices, without a second tree to write. Returns the nodes the tree reaches (the root and the
    kept subtree's).
    """
    kept = 0
    if n > 0 and child >= 0:
        kept = scale_subtree(node_time, node_nedge, node_visits, node_edge0, edge_child, edge_n, edge_q, edge_m2, child, keep, stack)
    e0 = counts[1]
    counts[1] = e0 + targets.shape[0]
    _write_root(distance, next_hop, goal, rewards, root_cell, targets, steps_left, prior, node_cell, node_time, node_edge0, node_nedge,
                node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, e0)
    if n <= 0:
        return 1
    edge_n[e0 + e] += n
    edge_q[e0 + e] = q
    edge_m2[e0 + e] = m2
    node_visits[0] += n
    if child >= 0:
        edge_child[e0 + e] = child
    return 1 + kept


@numba.njit(cache=True, no_cfunc_wrapper=True)
def reroot_at(node_cell, node_time, node_edge0, node_nedge, node_visits, edge_target, edge_child, edge_n, edge_q, edge_m2, counts,
              child, keep, stack):
    """``copy_subtree`` of node ``child`` to the root within one tree: node 0 takes ``child``'s place
    (its cell, options and visits, scaled by ``keep`` with the subtree under it). What else the tree
    held is left unreachable (see :func:`reroot_walking`). Returns the nodes the tree reaches."""
    kept = scale_subtree(node_time, node_nedge, node_visits, node_edge0, edge_child, edge_n, edge_q, edge_m2, child, keep, stack)
    node_cell[0] = node_cell[child]
    node_time[0] = 0
    node_edge0[0] = node_edge0[child]
    node_nedge[0] = node_nedge[child]
    node_visits[0] = node_visits[child]
    return kept


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def scale_subtree(node_time, node_nedge, node_visits, node_edge0, edge_child, edge_n, edge_q, edge_m2, node, keep, stack):
    """What :func:`copy_subtree` makes of the subtree under ``node``, in place: visits (and sums of
    squared deviations) scaled by ``keep``, times shifted so that ``node`` is at 0, and an edge whose
    visits round to 0 starts afresh (its subtree cut off). ``stack``: scratch of at least the tree's
    node count. Returns the nodes scaled."""
    t0 = node_time[node]
    stack[0, 0] = node
    top = 1
    scaled = 0
    while top > 0:
        top -= 1
        s = stack[top, 0]
        scaled += 1
        node_time[s] -= t0
        node_visits[s] = np.int64(node_visits[s] * keep + 0.5)
        m = node_nedge[s]
        if m < 0:
            continue
        e0 = node_edge0[s]
        for k in range(m):
            se = e0 + k
            n = np.int64(edge_n[se] * keep + 0.5)
            edge_n[se] = n
            if n > 0:
                edge_m2[se] = edge_m2[se] * keep
                if edge_child[se] >= 0:
                    stack[top, 0] = edge_child[se]
                    top += 1
            else:
                edge_q[se] = 0.0
                edge_m2[se] = 0.0
                edge_child[se] = -1
    return scaled


#: ``detour_rule`` of the choice (the order of ``tlppo.DETOUR_RULES``): a fixed margin in reward units, the
#: detour's lower confidence bound against the fallback's upper one, or the paired difference's.
MARGIN, LCB, PAIRED = 0, 1, 2


@numba.njit(cache=True, no_cfunc_wrapper=True)
def choose(node_edge0, node_nedge, edge_target, edge_n, edge_q, next_hop, distance, prey, goal, prior, min_visits,
           min_share, by_visits, detour_margin, arm, carried, commit, rule, z, edge_m2, pairs, arm_until):
    """The root option decided on (its index among the root's edges; -1: no branch reached any), by
    the rules of :class:`hexplan_plugins.planners.tlppo.TlppoParams` (``choose``, ``min_visits`` (0:
    unset) and ``min_share``, the detour ``rule`` (``MARGIN``: ``detour_margin``, 0 off; ``LCB`` and
    ``PAIRED``: ``z`` standard errors of ``edge_m2`` or of the paired differences ``pairs``) with or
    without the shortest path's ``arm``, ``commit`` to the ``carried`` option (-1: none)). The prior's
    virtual visits are not evidence: only branches count. ``arm_until`` > 0 (the root's arm is the goal
    added to the cell's options): once another option has that many branches the arm is out of the
    choice, its own and as the fallback. Ties go to the first option, as Python's ``max`` and ``min``
    give them.
    """
    e0, m = node_edge0[0], node_nedge[0]
    most = 0
    others = 0  # the most branches of an option other than the arm
    for i in range(m):
        v = edge_n[e0 + i] - prior
        most = max(most, v)
        if edge_target[e0 + i] != goal:
            others = max(others, v)
    if most <= 0:
        return -1
    drop_arm = arm_until > 0 and others >= arm_until
    if drop_arm:
        most = others
    floor = min(min_visits if min_visits > 0 else max(1, math.ceil(most * min_share)), most)
    best = -1
    for i in range(m):
        if drop_arm and edge_target[e0 + i] == goal:
            continue
        v, q = max(edge_n[e0 + i] - prior, 0), edge_q[e0 + i]
        if by_visits:  # most visits, then value
            bv = max(edge_n[e0 + best] - prior, 0) if best >= 0 else -1
            if v > bv or (v == bv and q > edge_q[e0 + best]):
                best = i
        elif v >= floor and (best < 0 or q > edge_q[e0 + best]):  # the best value among the eligible
            best = i
    if rule != MARGIN or detour_margin > 0:
        best = _prefer_the_shortest_path(e0, m, edge_target, edge_n, edge_q, next_hop, distance, prey, goal, prior,
                                         detour_margin, arm and not drop_arm, best, rule, z, edge_m2, pairs, drop_arm)
    if carried >= 0 and commit > 0:
        for i in range(m):
            if edge_target[e0 + i] == carried:
                if max(edge_n[e0 + i] - prior, 0) >= floor and edge_q[e0 + i] >= edge_q[e0 + best] - commit:
                    best = i
                break
    return best


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _prefer_the_shortest_path(e0, m, edge_target, edge_n, edge_q, next_hop, distance, prey, goal, prior, margin, arm, best,
                              rule, z, edge_m2, pairs, dropped):
    """``best``, unless it leaves the shortest path to the goal without evidence that it beats the
    fallback: then the fallback (the shortest path is what a search must beat). The fallback is the
    shortest path's arm when the root has one (``arm``), else the best tried option on a shortest path.
    The evidence (``rule``): a value higher by ``margin``; a lower confidence bound (``z`` standard
    errors) above the fallback's upper one; or the paired differences with the arm (``pairs``: count,
    mean and sum of squared deviations per root option) with a lower bound above 0. ``dropped``: the
    root has an arm that is out of the choice (``arm_until``), not to be the fallback either."""
    target = edge_target[e0 + best]
    if arm:
        fallback = -1
        for i in range(m):
            if edge_n[e0 + i] > prior and edge_target[e0 + i] == goal:
                fallback = i
                break
        if fallback < 0 or (target != prey and table_next(distance, next_hop, prey, target) == table_next(distance, next_hop, prey, goal)):
            return best
    else:
        to_goal = table_distance(distance, next_hop, prey, goal)
        fallback = -1
        for i in range(m):
            t = edge_target[e0 + i]
            if dropped and t == goal:
                continue
            if edge_n[e0 + i] > prior and t != prey and table_distance(distance, next_hop, prey, t) + table_distance(distance, next_hop, t, goal) == to_goal:
                if i == best:
                    return best
                if fallback < 0 or edge_q[e0 + i] > edge_q[e0 + fallback]:
                    fallback = i
        if fallback < 0:
            return best
    if rule == LCB:
        lower = edge_q[e0 + best] - z * _standard_error(edge_n[e0 + best] - prior, edge_m2[e0 + best])
        upper = edge_q[e0 + fallback] + z * _standard_error(edge_n[e0 + fallback] - prior, edge_m2[e0 + fallback])
        return best if lower > upper else fallback
    if rule == PAIRED:
        n = np.int64(pairs[0, best])
        return best if n >= 2 and pairs[1, best] - z * _standard_error(n, pairs[2, best]) > 0.0 else fallback
    return best if edge_q[e0 + best] > edge_q[e0 + fallback] + margin else fallback


@numba.njit(cache=True, no_cfunc_wrapper=True)
def pair_targets(node_edge0, node_nedge, edge_target, next_hop, distance, prey, goal, rivals):
    """The root's edges off the shortest path to the goal (detours and waits: the options the arm must be
    paired with), into ``rivals``; returns ``(arm, n)``, the arm's edge (-1: the root has none, or no
    option to pair with it) and the number of rivals."""
    e0, m = node_edge0[0], node_nedge[0]
    arm = -1
    n = 0
    first = table_next(distance, next_hop, prey, goal)
    for i in range(max(m, 0)):
        t = edge_target[e0 + i]
        if t == goal:
            if arm < 0:
                arm = e0 + i
        elif t == prey or table_next(distance, next_hop, prey, t) != first:
            rivals[n] = e0 + i
            n += 1
    return (arm if n > 0 else -1), n


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _standard_error(n, m2):
    """The standard error of a mean of ``n`` samples whose squared deviations sum to ``m2`` (Welford's);
    infinite below two samples (no evidence)."""
    if n < 2:
        return np.inf
    return math.sqrt(m2 / (n - 1) / n)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def search(w, pparams, code, radius, los, rewards, states, rows, root_cell, horizon, exploration, rollout, prior, tree_depth,
           opt_ptr, opt_idx, node_cell, node_time, node_edge0, node_nedge, node_visits,
           edge_target, edge_child, edge_n, edge_q, edge_m2, counts, rng, path_index, path_value, state,
           arm, rivals, n_rivals, crn, pairs, best_rival):
    """Run one branch per row of ``states`` (sampled predator states); returns the branches run.

    ``rows``: each state's own predator parameters, ``(len(states), len(pparams))`` (a belief that
    learns them, :meth:`hexplan.BeliefFilter.sample_with_params`), or ``(0, len(pparams))``: every
    branch plays ``pparams``. Neither array is written.

    ``tree_depth`` > 0: a branch leaves the tree for its rollout after that many options (its last one
    grows no child), so that with 1 every root option is valued by its walk and the rollout after it.

    ``counts`` = (nodes, edges) in use; node 0 is the root at ``root_cell``. The caller guarantees room
    for one node and one node's edges per branch. ``path_index``, ``path_value`` (``(2, horizon + 2)``
    at least) and ``state`` (a state's size) are working arrays (``tlppo.search_workspace``). Each
    edge keeps its visits, mean return and the sum of squared deviations from it (``edge_m2``, Welford's).

    With ``arm`` >= 0 (the edge of the shortest path's arm; the root expanded), branches run in pairs,
    rows ``2k`` and ``2k + 1`` of ``states``: the first takes the root option among the first
    ``n_rivals`` edges of ``rivals`` that UCB1 picks (with ``best_rival``: the best valued of those
    tried, the one the choice would weigh against the arm), the second the arm, and the difference of their
    returns goes to ``pairs[:, rival]`` (count, mean, Welford's sum of squares; by root option). With
    ``crn`` the second replays the first's random stream: the two differ only by the prey's moves.
    """
    # views numba does not reference-count (see borrowed), of the same types: the kernels the loop calls
    # see no reference counts, and no second function is compiled to receive them. The arguments are
    # kept alive by the caller (a view does not own its data).
    path_edge, path_node = borrowed(path_index[0]), borrowed(path_index[1])
    path_r, path_df = borrowed(path_value[0]), borrowed(path_value[1])
    state = borrowed(state)
    # the parameters a branch plays: a copy, so that a branch's own row never reaches the model's array
    own = pparams.copy()
    w, pparams, rewards, states, rng = borrowed_world(w), borrowed(own), borrowed(rewards), borrowed(states), borrowed(rng)
    rows = borrowed(rows)
    opt_ptr, opt_idx, counts = borrowed(opt_ptr), borrowed(opt_idx), borrowed(counts)
    node_cell, node_time, node_edge0, node_nedge, node_visits = (borrowed(node_cell), borrowed(node_time),
                                                                 borrowed(node_edge0), borrowed(node_nedge),
                                                                 borrowed(node_visits))
    edge_target, edge_child, edge_n, edge_q = borrowed(edge_target), borrowed(edge_child), borrowed(edge_n), borrowed(edge_q)
    edge_m2 = borrowed(edge_m2)
    n_branches = states.shape[0]
    rival = -1
    rival_return = 0.0
    rng0, rng1 = rng[0], rng[1]
    for b in range(n_branches):
        for k in range(states.shape[1]):
            state[k] = states[b, k]
        if rows.shape[0] > 0:
            for k in range(rows.shape[1]):
                pparams[k] = rows[b, k]
        forced = -1  # the root's edge, when the pair decides it
        if arm >= 0:
            if b % 2 == 0:
                rival = _ucb1_among(rivals, n_rivals, edge_n, edge_q, node_visits[0], exploration, best_rival, prior)
                forced = rival
                rng0, rng1 = rng[0], rng[1]
            else:
                forced = arm
                if crn:
                    rng[0], rng[1] = rng0, rng1
        node = 0
        prey = root_cell
        t = 0
        levels = 0
        leaf = 0.0
        roll = -1  # the rollout that values the leaf (-1: none, ``leaf`` is its value)
        # the leaf's value ends with ``weight`` times the end value at ``prey`` (a horizon reached):
        # one end_value call site for the descent and the rollout (each site inlines it again)
        weight = 0.0
        # One loop, one walk call site, for the descent through the tree and the rollout after it: the
        # walk is inlined here, with the predator's calls, and each site would be compiled again.
        # The rollout values the leaf: a walk to the goal (``roll`` 0: cut by the horizon) or walks to
        # random options (1: no waits where there is a choice) until the horizon, then its end value.
        descending = True
        best = -1
        total = 0.0
        gr = 1.0
        ended = False
        while True:
            if descending:
                if node_nedge[node] < 0:
                    expand(np.int64(node), node_cell, node_edge0, node_nedge, edge_target, edge_child, edge_n, edge_q, edge_m2, counts,
                           opt_ptr, opt_idx, w, rewards, np.int64(horizon - t), prior)
                m = node_nedge[node]
                if m == 0:
                    roll = 0
                    descending = False
                    continue
                e0 = node_edge0[node]
                # UCB1; untried options first, from a random offset so that ties do not favour list order
                best = -1
                best_score = -np.inf
                logn = np.log(max(node_visits[node], 1))
                offset = integer(rng, m)
                if levels == 0 and forced >= 0:
                    best = forced
                    m = 0  # no choice to make: the loop below is skipped
                for j in range(m):
                    e = e0 + (j + offset) % m
                    if edge_n[e] == 0:
                        best = e
                        break
                    score = edge_q[e] + exploration * np.sqrt(logn / edge_n[e])
                    if score > best_score:
                        best_score = score
                        best = e
                target = edge_target[best]
            else:
                if t >= horizon:
                    break
                if roll == 0:
                    target = w.goal
                else:
                    lo, hi = opt_ptr[prey], opt_ptr[prey + 1]
                    if hi == lo:
                        ended = True  # no option to walk to: the return so far, without an end value
                        break
                    # an option, drawn again once if it is to stay put and there is another (one draw
                    # site in a loop: each site inlines the generator's code again)
                    for again in range(2):
                        target = opt_idx[lo + integer(rng, hi - lo)]
                        if target != prey or hi - lo <= 1:
                            break
            prey, t, r, df, out = walk(w, pparams, state, np.int64(prey), np.int64(target), np.int64(t), horizon, code, radius,
                                       los, rewards, rng)
            if not descending:
                total += gr * r
                gr *= df
                if out != ONGOING:
                    ended = True
                    break
                continue
            path_edge[levels] = best
            path_node[levels] = node
            path_r[levels] = r
            path_df[levels] = df
            levels += 1
            if out != ONGOING:
                break
            if t >= horizon:
                weight = 1.0
                break
            if levels != tree_depth:
                child = edge_child[best]
                if child >= 0:
                    node = child
                    continue
                child = counts[0]
                counts[0] += 1
                node_cell[child] = target
                node_time[child] = t
                node_nedge[child] = -1
                node_visits[child] = 0
                edge_child[best] = child
                node_visits[child] += 1
            # the branch leaves the tree: its new node (at ``tree_depth``, its last edge) is valued by the rollout
            roll = rollout if rollout < _NO_ROLLOUT else -1
            if roll < 0:
                break
            descending = False
        if roll >= 0:
            leaf = total
            if not ended:
                weight = gr
        if weight != 0.0:
            leaf += weight * end_value(w, prey, rewards)
        g = leaf
        for lv in range(levels - 1, -1, -1):
            g = path_r[lv] + path_df[lv] * g
            e = path_edge[lv]
            edge_n[e] += 1
            before = edge_q[e]
            edge_q[e] += (g - before) / edge_n[e]
            edge_m2[e] += (g - before) * (g - edge_q[e])
            node_visits[path_node[lv]] += 1
        if arm >= 0 and levels > 0:
            if b % 2 == 0:
                rival_return = g
            else:
                i = rival - node_edge0[0]
                pairs[0, i] += 1.0
                d = rival_return - g
                before = pairs[1, i]
                pairs[1, i] += (d - before) / pairs[0, i]
                pairs[2, i] += (d - before) * (d - pairs[1, i])
    return n_branches + 0 * own.shape[0]  # ``own`` is used to the end: the view above does not keep it


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _ucb1_among(edges, n, edge_n, edge_q, visits, exploration, best_valued, prior):
    """The edge among ``edges[:n]`` that UCB1 picks (an untried one first); with ``best_valued`` the
    best valued of those with branches beyond the ``prior`` (UCB1's pick if none has)."""
    if best_valued:
        best = -1
        for j in range(n):
            e = edges[j]
            if edge_n[e] > prior and (best < 0 or edge_q[e] > edge_q[best]):
                best = e
        if best >= 0:
            return best
    logn = np.log(max(visits, 1))
    best = edges[0]
    best_score = -np.inf
    for j in range(n):
        e = edges[j]
        if edge_n[e] == 0:
            return e
        score = edge_q[e] + exploration * np.sqrt(logn / edge_n[e])
        if score > best_score:
            best_score = score
            best = e
    return best


@numba.njit(cache=True, no_cfunc_wrapper=True)
def copy_subtree(src_cell, src_time, src_edge0, src_nedge, src_visits, src_target, src_child, src_n, src_q, src_m2,
                 dst_cell, dst_time, dst_edge0, dst_nedge, dst_visits, dst_target, dst_child, dst_n, dst_q, dst_m2,
                 dst_counts, src_node, dst_node, keep, stack):
    """Copy the subtree under ``src_node`` into the tree ``dst_*`` as node ``dst_node``, visits (and the
    sums of squared deviations, which grow with them) scaled by ``keep``.

    Node times are shifted so that ``dst_node`` is at time 0. An edge whose scaled visits round to 0
    starts afresh (no child). ``dst_node`` must already be allocated in ``dst_counts``; ``stack`` is
    scratch of at least the source's node count. Returns the nodes copied.
    """
    t0 = src_time[src_node]
    top = 0
    stack[0, 0] = src_node
    stack[0, 1] = dst_node
    top = 1
    copied = 0
    while top > 0:
        top -= 1
        s = stack[top, 0]
        d = stack[top, 1]
        copied += 1
        dst_cell[d] = src_cell[s]
        dst_time[d] = src_time[s] - t0
        dst_visits[d] = np.int64(src_visits[s] * keep + 0.5)
        m = src_nedge[s]
        dst_nedge[d] = m
        if m < 0:
            continue
        e0 = dst_counts[1]
        dst_edge0[d] = e0
        dst_counts[1] = e0 + m
        for k in range(m):
            se = src_edge0[s] + k
            de = e0 + k
            dst_target[de] = src_target[se]
            n = np.int64(src_n[se] * keep + 0.5)
            dst_n[de] = n
            dst_q[de] = src_q[se] if n > 0 else 0.0
            dst_m2[de] = src_m2[se] * keep if n > 0 else 0.0
            dst_child[de] = -1
            if n > 0 and src_child[se] >= 0:
                c = dst_counts[0]
                dst_counts[0] = c + 1
                dst_child[de] = c
                stack[top, 0] = src_child[se]
                stack[top, 1] = c
                top += 1
    return copied
