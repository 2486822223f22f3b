"""The sequence bound at any size: its linear relaxation with cuts (docs/bounds.md, "The
sequence bound at any size").

The exact sequence bound (:func:`rearrange.bounds.path.relaxed_plans`) is a Held-Karp table over
``2^events`` subsets. Here the same relaxed problem per broken set, a shortest path through the
events under precedence constraints, is bounded from below by a linear program: each event
has one successor and one predecessor, *subtour cuts* (no set of events closes a cycle) and
*precedence cuts* (a set that holds the start and an event but not one that must come before it
is left at least twice), separated by minimum cuts. A broken object's buffer visit is relaxed in
two ways (its buffer point dropped, or its carries kept with separations to and from the buffer);
one program per set bounds the larger of the two. The bound is the least value over the broken
sets (the minimum feedback vertex sets), each set's cheap assignment bound first so that most sets
never need the program. Every value returned is a dual bound, valid whatever the solver's
rounding.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rearrange.bounds.fvs import disjoint_cycles, minimum_fvs

#: Most broken sets (minimum feedback vertex sets) compared; beyond it no bound is given.
MAX_SETS = 200
#: Most branches of the enumeration of the minimum feedback vertex sets (each a few short-cycle
#: searches, a few ms at 40 objects).
MAX_STATES = 5000
#: Most programs solved per bound; the sets left then count with their assignment bound.
MAX_PROGRAMS = 24
#: Most events (objects plus broken objects) of one program: at n = 100 the programs took 2-16 s
#: for gains of 0-0.4 % over the assignment bound (TRLB D 0.2-0.4), so larger scenes get that one.
MAX_EVENTS = 64
#: Rounds of cut separation per program (each one linear program).
ROUNDS = 30
#: Rounds without a rise of 0.01 % after which a program stops.
STALL = 4
#: Most minimum-cut computations per program (the separation's work; each about a millisecond).
MAX_FLOWS = 300
#: Most cuts added per round.
MAX_CUTS = 12
#: Most objects on cycles for which the FVS solver is asked (0.3 s) whether the broken sets must
#: be minimum ones.
MAX_FVS_NODES = 40
_EPS = 1e-6
_SCALE = 1e6


def broken_sets(sub: nx.DiGraph, k: int) -> list[frozenset[int]] | None:
    """Every set of ``k`` objects that a plan with ``k`` spare actions can move more than once,
    when ``k`` is the proven size of a minimum feedback vertex set (then they are exactly the
    minimum sets: objects on cycles only); None when that is not proven or there are too many."""
    if k == 0:
        return [frozenset()] if nx.is_directed_acyclic_graph(sub) else []
    comps = [c for c in nx.strongly_connected_components(sub)
             if len(c) > 1 or sub.has_edge(*(next(iter(c)),) * 2)]
    cyclic = sorted(set().union(*comps))
    if disjoint_cycles(sub.subgraph(cyclic)) < k and (
            len(cyclic) > MAX_FVS_NODES or minimum_fvs(sub, 0.3).lower_bound < k):
        return None
    return _minimum_sets(sub.subgraph(cyclic).copy(), k)


def _minimum_sets(g: nx.DiGraph, k: int) -> list[frozenset[int]] | None:
    """Every feedback vertex set of ``k`` nodes of ``g`` (``k`` its proven minimum, so each is
    minimal), by branching on the nodes of a shortest cycle (a set must hold one of them); None
    beyond :data:`MAX_SETS` sets or :data:`MAX_STATES` branches."""
    found: set[frozenset[int]] = set()
    seen: set[frozenset[int]] = set()
    states = 0
    stack: list[frozenset[int]] = [frozenset()]
    while stack:
        taken = stack.pop()
        if taken in seen:
            continue
        seen.add(taken)
        states += 1
        if states > MAX_STATES:
            return None
        cycle = _shortest_cycle(g, taken)
        if cycle is None:
            found.add(taken)
            if len(found) > MAX_SETS:
                return None
            continue
        if len(taken) < k and _packing(g, taken | set(cycle), k - len(taken)) <= k - len(taken):
            stack.extend(taken | {v} for v in sorted(cycle, reverse=True))
    return sorted(found, key=sorted)


def _packing(g: nx.DiGraph, removed: frozenset[int] | set[int], most: int) -> int:
    """1 plus the number of node-disjoint short cycles found greedily in ``g`` without
    ``removed`` (the nodes of a first cycle among them), counting no further than past ``most``:
    more than ``most`` means no ``most`` nodes break every cycle (prunes a branch)."""
    count = 1
    gone = frozenset(removed)
    while count <= most:
        cycle = _shortest_cycle(g, gone)
        if cycle is None:
            break
        count += 1
        gone = gone | set(cycle)
    return count


def _shortest_cycle(g: nx.DiGraph, removed: frozenset[int]) -> list[int] | None:
    """A short cycle of ``g`` without the ``removed`` nodes (breadth-first from each node of a
    strong component: a shortest one, or the first of at most 3 nodes), or None when there is
    none."""
    h = g.subgraph(set(g) - removed)
    best: list[int] | None = None
    for comp in nx.strongly_connected_components(h):
        if len(comp) == 1:
            v = next(iter(comp))
            if h.has_edge(v, v):
                return [v]
            continue
        for root in sorted(comp):
            parent = {root: root}
            frontier = [root]
            depth = 0
            done = False
            while frontier and not done and (best is None or depth + 1 < len(best)):
                depth += 1
                nxt = []
                for u in frontier:
                    for w in h.successors(u):
                        if w == root:
                            path = [u]
                            while path[-1] != root:
                                path.append(parent[path[-1]])
                            best = path[::-1]
                            done = True
                            break
                        if w not in parent and w in comp:
                            parent[w] = u
                            nxt.append(w)
                    if done:
                        break
                frontier = nxt
            if best is not None and len(best) <= 3:
                return best  # short enough: a branch per node, and 2-cycles are rare here
    return best


class Events:
    """The relaxed problem of one broken set: events ``1..E`` (node 0 is the start and the end),
    the cost of going from one to the next (``cost[e, f]``, the entered event's inside length
    included), the forbidden successions and the precedence pairs ``(i, j)``: ``j`` before
    ``i``."""

    def __init__(self, starts: NDArray[np.float64], goals: NDArray[np.float64],
                 sep: NDArray[np.float64], preds: list[list[int]], broken: list[int],
                 home: NDArray[np.float64] | None, carry: bool = False) -> None:
        m = len(starts)
        extra = {b: m + 1 + t for t, b in enumerate(broken)}
        e_n = m + len(broken)
        self.size = e_n + 1
        is_broken = np.zeros(m, dtype=bool)
        is_broken[broken] = True
        # Events 1..m: D_i (moved once) or G_i (a broken object's last place); then S_b.
        entry = np.vstack([np.where(is_broken[:, None], goals, starts), starts[broken]])
        leave = np.vstack([goals, starts[broken]])
        inner = np.concatenate([np.where(is_broken, 0.0, np.hypot(*(goals - starts).T)),
                                np.zeros(len(broken))])
        obj = np.concatenate([np.arange(m), np.asarray(broken, dtype=np.intp)])
        # The object just set down and the one picked next stand on the plane at once, and the
        # relaxed length covers the empty segment between them: separated (docs/bounds.md).
        gap = np.hypot(*(leave[:, None, :] - entry[None, :, :]).transpose(2, 0, 1))
        other = obj[:, None] != obj[None, :]
        gap = np.where(other, np.maximum(gap, sep[np.ix_(obj, obj)]), gap)
        if carry and broken:
            # ``carry``: a broken object's two carries keep |s_b - g_b| (its G's inside
            # length); the segments from and to its buffer then count only their separations.
            inner[broken] = np.hypot(*(goals[broken] - starts[broken]).T)
            s_rows = np.arange(m, e_n)
            g_cols = np.asarray(broken, dtype=np.intp)
            gap[s_rows, :] = np.where(other[s_rows, :], sep[np.ix_(obj[s_rows], obj)], 0.0)
            gap[:, g_cols] = np.where(other[:, g_cols], sep[np.ix_(obj, obj[g_cols])], 0.0)
        cost = np.zeros((self.size, self.size))
        cost[1:, 1:] = gap + inner[None, :]
        if home is None:
            cost[0, 1:] = inner
        else:
            cost[0, 1:] = np.hypot(*(entry - home).T) + inner
            cost[1:, 0] = np.hypot(*(leave - home).T)
        self.cost = cost
        # Relaxed segments inside events (each may lose the tolerance at both ends): the D
        # events' carries, and with ``carry`` each broken object's |s_b - g_b|.
        self.inside = m if carry else int(m - len(broken))
        # Precedences: j's first pick before i's last place; a broken object's S before its G.
        before = np.zeros((self.size, self.size), dtype=bool)
        for i in range(m):
            for j in preds[i]:
                before[i + 1, extra.get(j, j + 1)] = True
            if i in extra:
                before[i + 1, extra[i]] = True
        closed = before.copy()
        for v in range(1, self.size):
            closed |= closed[:, [v]] & closed[[v], :]
        forbid = np.eye(self.size, dtype=bool)
        # e -> f is impossible when f must come before e, or some l lies between them.
        # (closed[e, f]: f before e; closed[f, l] and closed[l, e]: l between.)
        one = closed.astype(np.int64)
        forbid |= closed | ((one @ one).T > 0)
        forbid[0, 1:] = closed[1:, :].any(axis=1)
        forbid[1:, 0] = closed[:, 1:].any(axis=0)
        self.forbid = forbid
        self.prec = np.argwhere(before)


def _assign(cost: NDArray[np.float64], forbid: NDArray[np.bool_]) -> float:
    """The cheapest successor assignment avoiding ``forbid`` (inf when none). (Not
    ``bounds.path._assign``: path imports this module, so this one may not import path.)"""
    from scipy.optimize import linear_sum_assignment

    big = float(np.abs(cost).sum() + 1.0)
    rows, cols = linear_sum_assignment(np.where(forbid, big, cost))
    if forbid[rows, cols].any():
        return math.inf
    return float(cost[rows, cols].sum())


def sequence_lp(ev: Events, alts: list[tuple[NDArray[np.float64], float]],
                rounds: int = ROUNDS, stop_at: float = math.inf) -> float:
    """A lower bound, over every event sequence of ``ev``, on the largest of its lengths under
    the cost matrices ``alts`` (each less its slack): the assignment program with subtour and
    precedence cuts (module docstring), ``min t`` with ``t >= c_i x - cut_i`` for every
    relaxation ``i`` (so the best mixture of them is found); it stops once it reaches
    ``stop_at``. -inf when no program was solved."""
    from scipy.optimize import linprog
    from scipy.sparse import csr_array

    n = ev.size
    dy, dx = np.nonzero(~ev.forbid)
    nx_ = len(dy)
    nv = nx_ + 1  # the successions, then t
    obj = np.zeros(nv)
    obj[-1] = 1.0
    cols = np.arange(nx_)
    a_eq = csr_array((np.ones(2 * nx_), (np.concatenate([dy, n + dx]), np.tile(cols, 2))),
                     shape=(2 * n, nv))
    b_eq = np.ones(2 * n)
    # t lies between -max(cut) (the costs are >= 0) and the dearest assignment's length.
    lo = np.zeros(nv)
    hi = np.ones(nv)
    lo[-1] = -max(cut for _, cut in alts)
    hi[-1] = max(float(np.where(ev.forbid, 0.0, c).max(axis=1).sum()) - cut
                 for c, cut in alts) + 1.0
    r_idx: list[NDArray[np.intp]] = []
    r_col: list[NDArray[np.intp]] = []
    r_val: list[NDArray[np.float64]] = []
    b_ub: list[float] = []
    for c, cut in alts:
        r_idx.append(np.full(nv, len(b_ub), dtype=np.intp))
        r_col.append(np.arange(nv))
        r_val.append(np.append(c[dy, dx], -1.0))
        b_ub.append(cut)
    seen: set[bytes] = set()
    best = -math.inf
    budget = [MAX_FLOWS]
    history: list[float] = []
    for _ in range(rounds):
        a_ub = csr_array((np.concatenate(r_val), (np.concatenate(r_idx), np.concatenate(r_col))),
                         shape=(len(b_ub), nv))
        res = linprog(obj, A_ub=a_ub, b_ub=np.array(b_ub), A_eq=a_eq, b_eq=b_eq,
                      bounds=np.column_stack([lo, hi]), method="highs")
        if res.status != 0:
            break  # (an infeasible program would prove more; its bound so far is kept)
        value = _dual_bound(obj, a_eq, b_eq, a_ub, np.array(b_ub), lo, hi, res)
        history.append(value)
        best = max(best, value)
        if best >= stop_at:
            break
        if len(history) > STALL and history[-1] <= history[-1 - STALL] + 1e-4 * abs(best):
            break  # the cuts found stopped raising it
        cuts = new_cuts(res.x[:nx_], dy, dx, n, ev.prec, budget, seen)
        for sel, vals, bound in cuts:
            r_idx.append(np.full(len(sel), len(b_ub), dtype=np.intp))
            r_col.append(sel)
            r_val.append(vals)
            b_ub.append(bound)
        if not cuts:
            break
    return best


def new_cuts(x: NDArray[np.float64], dy: NDArray[np.intp], dx: NDArray[np.intp], n: int,
             prec: NDArray[np.intp], budget: list[int], seen: set[bytes]
             ) -> list[tuple[NDArray[np.intp], NDArray[np.float64], float]]:
    """The cuts that successions ``x`` (over the pairs ``dy -> dx``) violate and ``seen`` does not
    hold yet (they join it), as rows ``vals @ x[sel] <= bound``: subtour cuts, else precedence
    cuts (module docstring)."""
    found = [(w, False) for w in _subtours(x, dy, dx, n, budget)]
    if not found:
        found = [(w, True) for w in _precedence_cuts(x, dy, dx, n, prec, budget)]
    out = []
    for w, is_prec in found:
        key = np.packbits(w).tobytes() + bytes([is_prec])
        if key in seen:
            continue
        seen.add(key)
        if is_prec:
            # At least two successions leave W (it holds the start): -sum <= -2.
            sel = np.flatnonzero(w[dy] & ((dx == 0) | ~w[dx]))
            out.append((sel, -np.ones(len(sel)), -2.0))
        else:
            sel = np.flatnonzero((dy > 0) & (dx > 0) & w[dy] & w[dx])
            out.append((sel, np.ones(len(sel)), float(w.sum() - 1)))
    return out


def _dual_bound(c: NDArray[np.float64], a_eq: object, b_eq: NDArray[np.float64],
                a_ub: object, b_ub: NDArray[np.float64], lo: NDArray[np.float64],
                hi: NDArray[np.float64], res: object) -> float:
    """``min c x`` over ``lo <= x <= hi`` and the constraints is at least ``b y`` plus the least
    of each reduced cost times a bound of its variable, for any duals ``y`` of the right signs
    (weak duality)."""
    y_eq = np.asarray(res.eqlin.marginals)  # type: ignore[attr-defined]
    y_ub = np.minimum(np.asarray(res.ineqlin.marginals), 0.0)  # type: ignore[attr-defined]
    red = c - a_eq.T @ y_eq - a_ub.T @ y_ub  # type: ignore[attr-defined]
    value = float(b_eq @ y_eq) + float(b_ub @ y_ub)
    return value + float(np.minimum(red * lo, red * hi).sum())


def _weights(x: NDArray[np.float64], dy: NDArray[np.intp], dx: NDArray[np.intp], n: int
             ) -> NDArray[np.float64]:
    """Successions in use as an ``(n + 1) x (n + 1)`` matrix; node ``n`` is the end."""
    w = np.zeros((n + 1, n + 1))
    np.add.at(w, (dy, np.where(dx == 0, n, dx)), x)
    return w


def _subtours(x: NDArray[np.float64], dy: NDArray[np.intp], dx: NDArray[np.intp], n: int,
              budget: list[int]) -> list[NDArray[np.bool_]]:
    """Sets ``W`` of events whose successions inside sum to more than ``|W| - 1``: the strong
    components of the successions in use, else the source side of a minimum cut from an event
    to the start (merged with the end), while ``budget[0]`` cuts remain."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import breadth_first_order, connected_components, maximum_flow

    w = _weights(x, dy, dx, n)
    cap = w[:n, :n].copy()
    cap[:, 0] += w[:n, n]
    inner = cap.copy()
    inner[0, :] = inner[:, 0] = 0.0

    def violated(mask: NDArray[np.bool_]) -> bool:
        return bool(mask.sum() - inner[np.ix_(mask, mask)].sum() < 1.0 - _EPS)

    found: list[NDArray[np.bool_]] = []
    _, labels = connected_components(csr_array(inner > _EPS), directed=True, connection="strong")
    for lab in np.unique(labels[1:]):
        mask = labels == lab
        mask[0] = False
        if violated(mask):
            found.append(mask)
    if found:
        return found
    graph = csr_array(np.floor(cap * _SCALE).astype(np.int64))
    covered = np.zeros(n, dtype=bool)
    for v in range(1, n):
        if covered[v] or budget[0] <= 0 or len(found) >= MAX_CUTS:
            continue
        budget[0] -= 1
        res = maximum_flow(graph, v, 0)
        if res.flow_value >= (1.0 - _EPS) * _SCALE:
            continue
        order = breadth_first_order(csr_array((graph - res.flow) > 0), v, directed=True,
                                    return_predecessors=False)
        mask = np.zeros(n, dtype=bool)
        mask[order] = True
        if not mask[0] and violated(mask) and not any((mask == f).all() for f in found):
            found.append(mask)
            covered |= mask
    return found


def _precedence_cuts(x: NDArray[np.float64], dy: NDArray[np.intp], dx: NDArray[np.intp],
                     n: int, prec: NDArray[np.intp], budget: list[int]
                     ) -> list[NDArray[np.bool_]]:
    """Sets ``W`` holding the start and an event ``i`` but neither an event ``j`` before ``i``
    nor the end, which successions of total less than 2 leave: a sequence starts in ``W``, must
    leave it for ``j``, come back for ``i`` and leave again for the end. A minimum cut from
    {start, i} to {j, end}; masks over nodes ``0..n-1``."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import breadth_first_order, maximum_flow

    w = _weights(x, dy, dx, n)
    size = n + 3  # 0 start, 1..n-1 events, n the end, n + 1 a source, n + 2 a sink
    base = np.zeros((size, size), dtype=np.int64)
    base[:n + 1, :n + 1] = np.floor(w * _SCALE).astype(np.int64)
    big = 4 * int(_SCALE)
    # One sparse structure for every pair: an arc from the source to each event and the start,
    # from each event and the end to the sink; a pair switches its four on.
    base[n + 1, :n] = base[:n + 1, n + 2] = 1
    graph = csr_array(base)
    # Where each switch sits in the sparse data (column indices are sorted within a row).
    row = np.repeat(np.arange(size), np.diff(graph.indptr))
    src = np.full(size, -1)
    snk = np.full(size, -1)
    on = row == n + 1
    src[graph.indices[on]] = np.flatnonzero(on)
    on = graph.indices == n + 2
    snk[row[on]] = np.flatnonzero(on)
    zero = graph.data.copy()
    zero[np.concatenate([src[src >= 0], snk[snk >= 0]])] = 0
    found: list[NDArray[np.bool_]] = []
    for i, j in prec:
        if budget[0] <= 0 or len(found) >= MAX_CUTS:
            break
        budget[0] -= 1
        graph.data[:] = zero
        graph.data[[src[0], src[int(i)], snk[int(j)], snk[n]]] = big
        res = maximum_flow(graph, n + 1, n + 2)
        if res.flow_value >= (2.0 - _EPS) * _SCALE:
            continue
        order = breadth_first_order(csr_array((graph - res.flow) > 0), n + 1, directed=True,
                                    return_predecessors=False)
        mask = np.zeros(size, dtype=bool)
        mask[order] = True
        inside = mask[:n]
        if w[np.ix_(inside, ~mask[:n + 1])].sum() < 2.0 - _EPS and not any(
                (inside == f).all() for f in found):
            found.append(inside)
    return found


def sequence_bound(starts: NDArray[np.float64], goals: NDArray[np.float64],
                   sep: NDArray[np.float64], sub: nx.DiGraph, k: int,
                   home: NDArray[np.float64] | None, slack: float, floor: float = -math.inf
                   ) -> tuple[float, int] | None:
    """The least relaxed sequence length over the broken sets of ``k`` objects (local indices;
    ``sub`` the dependency graph over them), each less ``slack`` per segment, and how many sets
    were compared; None when the sets are not known (:func:`broken_sets`) or too large, or when
    it is found not to exceed ``floor`` (a bound the caller has already)."""
    sets = broken_sets(sub, k)
    if sets is None:
        return None
    m = len(starts)
    if m + k > MAX_EVENTS:
        return None
    preds = [sorted(sub.predecessors(i)) for i in range(m)]
    problems = []
    for broken in sorted(sets, key=sorted):
        # Two relaxations of the same set (the buffer points dropped, or the carries kept):
        # each a bound, so the set's bound is the larger, and the program's the best mixture.
        pair = [Events(starts, goals, sep, preds, sorted(broken), home, carry)
                for carry in (False, True)]
        between = pair[0].size - 2 + (2 if home is not None else 0)
        cuts = [slack * (ev.inside + between) for ev in pair]
        cheap = [_assign(ev.cost, ev.forbid) - cut for ev, cut in zip(pair, cuts, strict=True)]
        alts = list(zip(pair, cuts, strict=True))
        problems.append((max(cheap), alts if broken else alts[:1]))
    if not problems:
        return math.inf, 0
    problems.sort(key=lambda p: p[0])
    best = math.inf
    left = MAX_PROGRAMS
    for cheap_, evs in problems:
        if cheap_ >= best:
            break  # this set's bound, and every later one's, is at least ``best``
        if left > 0:
            left -= 1
            cheap_ = max(cheap_, sequence_lp(evs[0][0], [(ev.cost, cut) for ev, cut in evs],
                                             stop_at=best))
        best = min(best, cheap_)
        if best <= floor:
            return None  # the least over the sets is at most this set's: no better than floor
    return best, len(problems)
