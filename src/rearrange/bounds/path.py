"""A proven lower bound on the tool path of any plan with a given number of actions.

The larger of two bounds is given: the *assignment bound* (:func:`assignment_bound`, any size:
the direct distances plus a minimum-cost assignment of put-down points to next pick-up points)
and the *sequence bound*: exact (Held-Karp over first picks and last places) for scenes of at
most :data:`MAX_EVENTS` events, its linear relaxation with cuts beyond
(:mod:`rearrange.bounds.sequence_lp`). Definitions, proofs and the tolerance handling:
docs/bounds.md ("The sequence bound", "The sequence bound at any size", "The assignment bound").
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rearrange.bounds import dependency_graph, is_acyclic_without, minimum_fvs
from rearrange.bounds.fvs import disjoint_cycles
from rearrange.placement import (
    ANGLE_TOL,
    CIRCLE,
    CLEARANCE_EPS,
    ELLIPSE,
    OVERLAP_TOL,
    POLYGON,
    POS_TOL,
    Footprints,
    conflicts,
    curve_coords,
    lens_area,
    polygons,
)
from rearrange.scene import Scene

#: Most events (misplaced objects + broken objects) the exact bound handles (2^E subsets).
MAX_EVENTS = 16
#: Most broken sets tried; beyond it no bound is given.
MAX_SETS = 400
#: Most Held-Karp table rows over all broken sets (sets x 2^events): about a second here.
MAX_WORK = 1 << 23
#: Most objects on cycles for which the assignment bound asks the FVS solver (0.3 s) whether
#: the actions are the fewest possible, when a packing of disjoint cycles does not show it.
MAX_FVS_NODES = 40
#: How far a tolerated pick or place point can be from the intended one (both coordinates).
POINT_SLACK = float(np.hypot(POS_TOL, POS_TOL))


def robust_graph(scene: Scene) -> nx.DiGraph:
    """The dependency graph (:func:`rearrange.bounds.dependency_graph`) restricted to the edges
    ``j -> i`` that hold for every goal pose of ``i`` the validator accepts (docs/bounds.md,
    "Tolerances"): the others could be avoided by placing ``i`` within tolerance."""
    g = dependency_graph(scene)
    if not g.number_of_edges():
        return g
    keep = nx.DiGraph()
    keep.add_nodes_from(g.nodes)
    c = scene.clearance
    for j, i in g.edges():
        # Largest displacement of a footprint point: the position tolerance plus the rotation
        # tolerance at the body's outermost point.
        shift = POINT_SLACK + scene.bodies[i].radius * np.radians(ANGLE_TOL)
        start = scene.start_prints.take([j])
        if c > 0:
            # Within ``c - shift`` for the intended goal: within ``c`` for every tolerated one.
            robust = c > shift and bool(conflicts(scene.goal_prints.take([i]), start, c - shift,
                                                  undecided=False)[0])
        else:
            core = _eroded(scene, i, shift)
            robust = core is not None and bool(conflicts(core, start, 0.0, undecided=False)[0])
        if robust:
            keep.add_edge(j, i)
    return keep


def _eroded(scene: Scene, i: int, shift: float) -> Footprints | None:
    """A footprint inside every tolerated goal footprint of object ``i`` (``shift``: the largest
    displacement), whose ``area`` is still ``i``'s own (the contract's threshold uses it)."""
    goal = scene.goal_prints.take([i])
    body = scene.bodies[i]
    if body.kind == CIRCLE:
        r = body.axes[0] - shift
        if r <= 0:
            return None
        return Footprints(goal.kind, goal.pose, np.array([[r, r]]), goal.area, goal.geom)
    if body.kind == ELLIPSE:
        a, b = body.axes
        inner = polygons(curve_coords(a, b, 1024, outer=False), goal.pose)[0]
    else:
        inner = goal.geom[0]
    # A mitred inward offset of a polygon lies inside its erosion (exact at convex corners).
    core = inner.buffer(-shift, join_style="mitre")
    if core.is_empty:
        return None
    return Footprints(np.array([POLYGON], dtype=np.int8), goal.pose, np.zeros((1, 2)),
                      goal.area, np.array([core], dtype=object))


@dataclass(frozen=True)
class PathBound:
    """A lower bound on the tool path of plans with at most ``actions`` actions.

    ``method`` says which bound attains it: ``"sequence"`` (exact, small scenes; ``broken`` is a
    broken set that attains it, objects the cheapest relaxed sequence moves more than once, and
    ``sets`` how many broken sets were compared), ``"events"`` (its linear relaxation at any size,
    :mod:`rearrange.bounds.sequence_lp`; ``sets`` as for ``"sequence"``, ``broken`` empty) or
    ``"assignment"`` (any size, ``broken`` empty).
    """

    value: float
    actions: int
    broken: frozenset[int]
    sets: int
    method: str = "sequence"


@dataclass(frozen=True)
class RelaxedPlan:
    """The shortest event sequence of one broken set: its length and its events in order, each
    ``("D", i)`` (object ``i`` straight from start to goal), ``("S", i)`` (first pick of a broken
    object, to a buffer) or ``("G", i)`` (its last place, at the goal); ``i`` is an object index."""

    value: float
    broken: frozenset[int]
    events: tuple[tuple[str, int], ...]


def relaxed_plans(scene: Scene, actions: int | None = None, graph: nx.DiGraph | None = None,
                  max_events: int = MAX_EVENTS,
                  max_sets: int = MAX_SETS) -> list[RelaxedPlan] | None:
    """The shortest relaxed event sequence (docs/bounds.md) of every broken set of
    ``min(actions - m, m)`` objects, shortest first (their exact lengths, before the tolerance
    slack); None when the scene is too large for them (see :func:`path_bound`). ``graph``
    defaults to :func:`robust_graph`. A planner can try to realise them: they are the orders a
    plan with free buffer visits would follow."""
    idx = np.flatnonzero(scene.misplaced)
    m = len(idx)
    home = None if scene.home is None else np.array([scene.home.x, scene.home.y])
    if m == 0:
        return [RelaxedPlan(0.0, frozenset(), ())]
    g = robust_graph(scene) if graph is None else graph
    actions = _fewest_actions(g, m) if actions is None else actions
    if actions is None:
        return None
    k = min(actions - m, m)
    if k < 0 or m + k > max_events:
        return None
    nodes = idx.tolist()
    sets: list[frozenset[int]] = []
    for combo in itertools.combinations(nodes, k):
        if is_acyclic_without(g, set(combo)):
            sets.append(frozenset(combo))
            if len(sets) > max_sets or len(sets) << (m + k) > MAX_WORK:
                return None
    starts = scene.starts[idx, :2]
    goals = scene.goals[idx, :2]
    preds = [[nodes.index(j) for j in g.predecessors(i)] for i in nodes]
    out = []
    for broken in sorted(sets, key=sorted):
        local = [nodes.index(b) for b in sorted(broken)]
        value, order = _shortest_sequence(starts, goals, preds, local, home)
        events = tuple((kind, nodes[i]) for kind, i in order)
        out.append(RelaxedPlan(value, broken, events))
    out.sort(key=lambda r: r.value)
    return out


def path_bound(scene: Scene, actions: int | None = None, graph: nx.DiGraph | None = None,
               max_events: int = MAX_EVENTS, max_sets: int = MAX_SETS) -> PathBound | None:
    """The lower bound on the tool path of every plan with at most ``actions`` actions (default:
    the fewest possible, ``n_misplaced + |minimum FVS|``): the larger of
    :func:`assignment_bound` (any size) and the exact sequence bound of docs/bounds.md
    (when the scene has at most ``max_events`` events, ``max_sets`` broken sets and
    :data:`MAX_WORK` table rows in all). None when no plan has that few actions (or, with
    ``actions=None``, when the fewest is not proven and the scene is too large for either).
    """
    if {"class", "no-goal"} & scene.variants:
        return None  # its relaxation assumes one fixed goal per object (docs/variants.md)
    m = int(scene.misplaced.sum())
    g = robust_graph(scene) if graph is None and m else graph
    fewest = actions
    if actions is None and m:
        fvs = minimum_fvs(g, 2.0)
        fewest = m + fvs.size
        actions = fewest if fvs.optimal else None
    assign = None if fewest is None else assignment_bound(scene, fewest, g)
    plans = relaxed_plans(scene, actions, g, max_events, max_sets) if actions is not None else None
    if plans is not None and not plans:
        return None  # no broken set of that size leaves the graph acyclic: no such plan
    if not plans:
        events = None if actions is None or g is None else _events_bound(
            scene, actions, g, -np.inf if assign is None else assign)
        if events is not None and events[0] > (assign if assign is not None else -np.inf):
            return PathBound(events[0], actions or m, frozenset(), events[1], "events")
        if assign is None:
            return None
        return PathBound(assign, m if fewest is None else fewest, frozenset(), 0, "assignment")
    # Each segment of a sequence can lose the tolerance at both of its ends (docs/bounds.md):
    # D events have one segment inside, and consecutive events (and the home legs) one between.
    def slack(rp: RelaxedPlan) -> float:
        inside = sum(kind == "D" for kind, _ in rp.events)
        between = len(rp.events) - 1 + (2 if scene.home is not None else 0)
        return 2 * POINT_SLACK * (inside + between)

    best = min(plans, key=lambda rp: rp.value - slack(rp))
    # A free buffer visit can make the relaxed sequence shorter than the loaded travel alone,
    # which every plan has (each carry up to the tolerances at its ends).
    idx = np.flatnonzero(scene.misplaced)
    direct = _loaded(scene, idx)
    value = max(best.value - slack(best), direct)
    n_actions = m if actions is None else actions
    if assign is not None and assign > value:
        return PathBound(assign, n_actions, frozenset(), len(plans), "assignment")
    return PathBound(value, n_actions, best.broken, len(plans), "sequence")


def _events_bound(scene: Scene, actions: int, graph: nx.DiGraph, floor: float = -np.inf
                  ) -> tuple[float, int] | None:
    """The sequence bound's linear relaxation (:mod:`rearrange.bounds.sequence_lp`) and how
    many broken sets it compared, raised to the loaded travel; None when not computed or found
    not to exceed ``floor``."""
    from rearrange.bounds.sequence_lp import sequence_bound

    idx = np.flatnonzero(scene.misplaced)
    m = len(idx)
    k = actions - m
    if k < 0 or m == 0:
        return None
    local = {int(v): t for t, v in enumerate(idx.tolist())}
    sub = nx.relabel_nodes(graph.subgraph(local), local)
    home = None if scene.home is None else np.array([scene.home.x, scene.home.y])
    found = sequence_bound(scene.starts[idx, :2], scene.goals[idx, :2],
                           separations(scene)[np.ix_(idx, idx)], sub, min(k, m), home,
                           2 * POINT_SLACK, floor)
    if found is None or not np.isfinite(found[0]):
        return None
    direct = _loaded(scene, idx)
    return max(found[0], direct), found[1]


def separations(scene: Scene) -> NDArray[np.float64]:
    """``sep[a, b]``: a proven lower bound on the distance between the positions of objects
    ``a`` and ``b`` whenever both lie in the plane at once (a valid arrangement): the discs of
    :attr:`~rearrange.geometry.Body.inner_radius` about their origins lie inside the footprints,
    so they may overlap by at most what the placement rule allows (``docs/bounds.md``)."""
    # Computed once per pair of distinct (inner radius, area): objects often share a shape.
    kinds, which = np.unique(np.column_stack([[b.inner_radius for b in scene.bodies],
                                              scene.areas]), axis=0, return_inverse=True)
    r, area = kinds[:, 0], kinds[:, 1]
    n = len(kinds)
    ra, rb = np.broadcast_to(r[:, None], (n, n)), np.broadcast_to(r[None, :], (n, n))
    if scene.clearance > 0:
        sep = ra + rb + scene.clearance - CLEARANCE_EPS
    else:
        thr = OVERLAP_TOL * np.minimum(area[:, None], area[None, :])
        # Largest centre distance at which the discs still overlap by more than ``thr``: every
        # valid distance is beyond it (the lens area falls as the centres part).
        lo, hi = np.abs(ra - rb), ra + rb
        lo = np.where(lens_area(lo, ra, rb) > thr, lo, 0.0)
        for _ in range(25):
            mid = 0.5 * (lo + hi)
            over = lens_area(mid, ra, rb) > thr
            lo, hi = np.where(over, mid, lo), np.where(over, hi, mid)
        sep = lo
    which = np.ravel(which)
    out = np.maximum(sep, 0.0)[np.ix_(which, which)]
    np.fill_diagonal(out, 0.0)
    return np.asarray(out)


def assignment_bound(scene: Scene, actions: int, graph: nx.DiGraph | None = None
                     ) -> float | None:
    """A lower bound on the tool path of every plan with at most ``actions`` actions, any size
    (``docs/bounds.md``): the direct distances of the misplaced objects (loaded travel) plus a
    minimum-cost assignment of the points where the tool puts something down (home, the goals,
    ``actions - m`` places anywhere) to the points where it next picks something up (the starts,
    home, ``actions - m`` picks anywhere), with the transitions no plan can make forbidden. None
    when no plan has that few actions. ``graph`` defaults to :func:`robust_graph`. O(n^3)
    (``scipy.optimize.linear_sum_assignment``). None for scenes with classes or objects
    without a goal (the relaxation assumes one fixed goal per object).
    """
    if {"class", "no-goal"} & scene.variants:
        return None
    idx = np.flatnonzero(scene.misplaced)
    m = len(idx)
    k = actions - m
    if k < 0:
        return None
    if actions == 0 or m == 0:
        return 0.0
    g = robust_graph(scene) if graph is None else graph
    local = {int(v): t for t, v in enumerate(idx.tolist())}
    if k == 0 and not nx.is_directed_acyclic_graph(g.subgraph(local)):
        return None
    sub = g.subgraph(local)
    once = _moved_once(sub, k)
    before, order = _order_forbids(sub, local, once)
    if k == 1:
        before |= _two_path_ancestors(g, local)
    value = _carry_bound(scene, idx, k, before, separations(scene), order)
    if value is None:
        return None
    direct = _loaded(scene, idx)
    return max(value, direct)


def _loaded(scene: Scene, idx: NDArray[np.intp]) -> float:
    """The loaded travel every plan has: each misplaced object's start-goal distance, less the
    tolerance at both ends of its carries."""
    return float(np.maximum(np.hypot(*(scene.goals[idx, :2] - scene.starts[idx, :2]).T)
                            - 2 * POINT_SLACK, 0.0).sum())


def _assign(cost: NDArray[np.float64], forbid: NDArray[np.bool_]
            ) -> tuple[float, NDArray[np.intp]] | None:
    """Minimum-cost perfect assignment avoiding ``forbid``: its cost and the column of each row,
    or None when every assignment uses a forbidden pair."""
    from scipy.optimize import linear_sum_assignment

    big = float(np.abs(cost).sum() + 1.0)
    rows, cols = linear_sum_assignment(np.where(forbid, big, cost))
    if forbid[rows, cols].any():
        return None
    return float(cost[rows, cols].sum()), cols


def _two_path_ancestors(g: nx.DiGraph, local: dict[int, int]) -> NDArray[np.bool_]:
    """``out[i, j]``: two paths ``j -> ... -> i`` share no inner node (``j`` is ``i``'s
    immediate dominator from ``j``). With one spare action at most one object moves more than
    once, so one of the paths has only objects moved once inside, and along it ``j``'s first
    pick comes before ``i``'s last place (``docs/bounds.md``)."""
    m = len(local)
    out = np.zeros((m, m), dtype=bool)
    sub = g.subgraph(local)
    for j in sub:
        for i, d in nx.immediate_dominators(sub, j).items():
            if d == j and i != j:
                out[local[i], local[j]] = True
    return out


def _moved_once(sub: nx.DiGraph, k: int) -> set[int]:
    """Misplaced objects that every plan with ``m + k`` actions moves exactly once, straight to
    the goal: all of them when ``k = 0``; when ``k`` is the proven minimum feedback vertex set
    size, every object on no cycle (the objects moved more than once then form a minimum FVS, and
    no minimum FVS holds a node on no cycle); else none (``docs/bounds.md``)."""
    if k == 0:
        return set(sub)
    comps = [c for c in nx.strongly_connected_components(sub)
             if len(c) > 1 or sub.has_edge(*(next(iter(c)),) * 2)]
    cyclic = set().union(*comps)
    if disjoint_cycles(sub.subgraph(cyclic)) < k and (
            len(cyclic) > MAX_FVS_NODES or minimum_fvs(sub, 0.3).lower_bound < k):
        return set()
    return set(sub) - cyclic


def _order_forbids(sub: nx.DiGraph, local: dict[int, int], once: set[int]
                   ) -> tuple[NDArray[np.bool_],
                              tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]]:
    """The order every plan keeps, given the objects ``once`` that it moves exactly once
    (``docs/bounds.md``): ``before[i, j]`` when ``j``'s first pick comes before ``i``'s last
    place (a path ``j -> ... -> i`` with only ``once`` objects inside), ``skip[i, j]`` when ``j``
    cannot be picked right after ``i``'s last place (``i``, ``j`` and some ``l`` between them on
    such a path all in ``once``), ``first[j]`` when ``j`` cannot be picked first and ``last[i]``
    when ``i`` cannot be placed last (in ``once``, with a predecessor or a successor)."""
    m = len(local)
    before = np.zeros((m, m), dtype=bool)
    skip = np.zeros((m, m), dtype=bool)
    first = np.zeros(m, dtype=bool)
    last = np.zeros(m, dtype=bool)
    inner = sub.subgraph(once)
    for j in sub:
        # Everything reachable from j through objects moved once.
        seen = {j}
        stack = [j]
        while stack:
            v = stack.pop()
            for w in sub.successors(v):
                if w not in seen:
                    seen.add(w)
                    before[local[w], local[j]] = True
                    if w in once:
                        stack.append(w)
    for i in once:
        first[local[i]] = sub.in_degree(i) > 0
        last[local[i]] = sub.out_degree(i) > 0
        for c in inner.successors(i):
            for j in nx.descendants(inner, c):
                skip[local[i], local[j]] = True
    return before, (skip, first, last)


def _carry_bound(scene: Scene, idx: NDArray[np.intp], k: int, before: NDArray[np.bool_],
                 sep: NDArray[np.float64],
                 order: tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]
                 ) -> float | None:
    """:func:`assignment_bound` for ``k = actions - m`` spare actions, ``before`` and ``order``
    the forbidden transitions (``docs/bounds.md``); None when every assignment uses one."""
    m = len(idx)
    s, gl = scene.starts[idx, :2], scene.goals[idx, :2]
    # The nearest any other object can be to object i: a place or pick of an unknown object
    # right after i's last place or right before j's first pick is at least that far away.
    off = np.where(np.eye(scene.n, dtype=bool), np.inf, sep).min(axis=1)
    near = np.where(np.isfinite(off), off, 0.0)[idx]
    size = 1 + m + k
    forbid = np.zeros((size, size), dtype=bool)
    cost = np.zeros((size, size))
    # Rows: 0 the start (home), 1..m the last places (goals), then k places anywhere.
    # Columns: 0 the end (home), 1..m the first picks (starts), then k picks anywhere.
    gs = np.hypot(*(gl[:, None, :] - s[None, :, :]).transpose(2, 0, 1))
    cost[1:m + 1, 1:m + 1] = np.maximum(gs, sep[np.ix_(idx, idx)])
    cost[1:m + 1, m + 1:] = near[:, None]
    cost[m + 1:, 1:m + 1] = near[None, :]
    if scene.home is not None:
        h = np.array([scene.home.x, scene.home.y])
        cost[0, 1:m + 1] = np.hypot(*(s - h).T)
        cost[1:m + 1, 0] = np.hypot(*(gl - h).T)
    forbid[0, 0] = True
    skip, first, last = order
    forbid[1:m + 1, 1:m + 1] = before | skip | np.eye(m, dtype=bool)
    forbid[0, 1:m + 1] = first
    forbid[1:m + 1, 0] = last
    found = _assign(cost, forbid)
    if found is None:
        return None
    empty = found[0]
    if k > 0:
        # The k free places and picks pair up at the same points (below): a stronger relaxation.
        direct = cost[:m + 1, :m + 1]
        chain = np.zeros((m + 1, m + 1))
        chain[1:, 1:] = np.maximum(gs, near[:, None] + near[None, :])
        if scene.home is not None:
            chain[0, 1:], chain[1:, 0] = cost[0, 1:m + 1], cost[1:m + 1, 0]
        empty = max(empty, _chains(direct, forbid[:m + 1, :m + 1], chain, k))
    actions = m + k
    transitions = actions + 1 if scene.home is not None else actions - 1
    loaded = float(np.hypot(*(gl - s).T).sum())
    # Each carry and each transition may lose the tolerance at both of its ends.
    return loaded + empty - 2 * POINT_SLACK * (m + transitions)


def _chains(direct: NDArray[np.float64], forbid: NDArray[np.bool_], chain: NDArray[np.float64],
            k: int, rounds: int = 30) -> float:
    """Empty travel >= the cheapest assignment of the start and the last places (rows) to the
    first picks and the end (columns) in which each pair is either *direct* (consecutive:
    ``direct`` cost, ``forbid`` applies) or a *chain* through free places and picks (``chain``
    cost, no order): at most ``k`` chains. The Lagrangian dual of that budget, maximised by
    bisection over its multiplier; every multiplier gives a bound (``docs/bounds.md``)."""
    d = np.where(forbid, np.inf, direct)
    best = 0.0
    lo, hi = 0.0, float(2 * chain.max() + 1.0)
    lam = 0.0
    for _ in range(rounds):
        use = chain + lam < d
        c = np.where(use, chain + lam, d)
        found = _assign(np.where(np.isfinite(c), c, 0.0), ~np.isfinite(c))
        if found is None:
            return best
        value, cols = found
        used = int(use[np.arange(len(cols)), cols].sum())
        # min over assignments of cost + lam * (chains - k): a lower bound for every lam >= 0.
        best = max(best, value - lam * k)
        if used <= k and lam == 0.0:
            return best
        if used > k:
            lo = lam
        else:
            hi = lam
        lam = 0.5 * (lo + hi) if hi < 2 * chain.max() + 1.0 or used <= k else max(2 * lam, 1.0)
    return best


def _fewest_actions(g: nx.DiGraph, m: int) -> int | None:
    """``m + |minimum FVS|`` of ``g``, or None when the set is not proven minimum in time."""
    fvs = minimum_fvs(g, 2.0)
    return m + fvs.size if fvs.optimal else None


def _shortest_sequence(starts: np.ndarray, goals: np.ndarray, preds: list[list[int]],
                       broken: list[int],
                       home: np.ndarray | None) -> tuple[float, list[tuple[str, int]]]:
    """Held-Karp over the events of one broken set (docs/bounds.md): the length and the
    events in order (local object indices)."""
    m = len(starts)
    # Events 0..m-1: D_i (direct) or G_i (broken: last place); events m..: S_i of broken ones.
    extra = {b: m + t for t, b in enumerate(broken)}
    n_ev = m + len(broken)
    is_broken = np.isin(np.arange(m), broken)
    entry = np.vstack([np.where(is_broken[:, None], goals, starts), starts[broken]])
    leave = np.vstack([goals, starts[broken]])
    inner = np.zeros(n_ev)
    inner[:m] = np.where(is_broken, 0.0, np.hypot(*(goals - starts).T))
    pred = np.zeros(n_ev, dtype=np.int64)
    for i in range(m):
        mask = 0
        # i's last place (D_i or G_i) follows the first pick of every predecessor j ...
        for j in preds[i]:
            mask |= 1 << extra.get(j, j)
        # ... and a broken object's own first pick.
        if i in extra:
            mask |= 1 << extra[i]
        pred[i] = mask
    trans = np.hypot(*(leave[:, None, :] - entry[None, :, :]).transpose(2, 0, 1)) + inner[None, :]
    size = 1 << n_ev
    dp = np.full((size, n_ev), np.inf)
    parent = np.full((size, n_ev), -1, dtype=np.int8)
    first = inner + (0.0 if home is None else np.hypot(*(entry - home).T))
    for e in range(n_ev):
        if pred[e] == 0:
            dp[1 << e, e] = first[e]
    masks = np.arange(size, dtype=np.int64)
    popcount = np.zeros(size, dtype=np.int64)
    for b in range(n_ev):
        popcount += (masks >> b) & 1
    for layer in range(1, n_ev):
        cur = masks[popcount == layer]
        vals = dp[cur]
        reach = np.isfinite(vals).any(axis=1)
        cur, vals = cur[reach], vals[reach]
        for e in range(n_ev):
            ok = ((cur >> e) & 1 == 0) & ((cur & pred[e]) == pred[e])
            if not ok.any():
                continue
            total = vals[ok] + trans[:, e][None, :]
            arg = total.argmin(axis=1)
            cand = total[np.arange(len(arg)), arg]
            new = cur[ok] | (1 << e)
            better = cand < dp[new, e]
            dp[new[better], e] = cand[better]
            parent[new[better], e] = arg[better]
    last = dp[size - 1]
    if home is not None:
        last = last + np.hypot(*(leave - home).T)
    e = int(last.argmin())
    value = float(last[e])
    order: list[tuple[str, int]] = []
    mask = size - 1
    while e >= 0:
        if e >= m:
            order.append(("S", broken[e - m]))
        else:
            order.append(("G" if is_broken[e] else "D", e))
        prev = int(parent[mask, e])
        mask ^= 1 << e
        e = prev
    order.reverse()
    return value, order
