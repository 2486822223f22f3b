"""A proven lower bound on the tool path of any plan with a given number of actions.

The contract's ``direct_path`` bounds only the loaded path. This bound adds the empty travel
that every plan must make, for plans with at most ``actions`` actions (by default the fewest
possible, the action bound), and so tells how far a plan's path is from the best possible one
without knowing the optimum.

Why it is a lower bound. Take any valid plan with ``A`` actions, ``m`` misplaced objects.

- Every misplaced object ``i`` has a *first pick* at its start ``s_i`` and a *last place* at its
  goal ``g_i``. Objects moved once go straight from ``s_i`` to ``g_i`` (a *direct* object, one
  event ``D_i`` costing ``|s_i - g_i|``); objects moved more than once are *broken* (two events
  ``S_i`` before ``G_i``). A plan has at least ``m + (number broken)`` actions, so at most
  ``A - m`` objects are broken (objects already at their goal that a plan moves only use up
  actions).
- Dropping every other point of the tool path (buffer poses, moves of other objects) shortens it
  by the triangle inequality, so the path is at least the length of the polyline through the
  events in their order: ``D_i`` entered at ``s_i`` and left at ``g_i``, ``S_i`` at ``s_i``,
  ``G_i`` at ``g_i`` (plus the home pose at both ends when the scene has one).
- Edge ``j -> i`` of the dependency graph (``i``'s goal covers ``j``'s start): ``j``'s first pick
  comes before ``i``'s last place. Direct objects are picked and placed in one action, so no
  cycle consists of direct objects only: the broken objects form a feedback vertex set.

The bound is the shortest such event sequence, minimised over the broken sets: Held-Karp over
subsets of events with these precedences (vectorised per subset size), exact, for scenes where
``m + (A - m)`` events fit ``max_events``; larger scenes get no bound (``None``). More broken
objects never lengthen the shortest sequence (a broken object's two events can sit side by side),
so only feedback vertex sets of exactly ``min(A - m, m)`` objects are tried.

It ignores where buffers can be (a buffer visit is free), the footprints of everything else and
the order constraints of buffers, so real plans are longer; how much longer is what it measures.
It is never below ``direct_path`` (the loaded travel alone), which it is raised to if need be.

Tolerances. The validator accepts a pick or place within ``POS_TOL`` per coordinate and
``ANGLE_TOL`` of the intended pose (contract, "A valid plan"), so a plan may place an object a
hair off its goal and thereby avoid an overlap that is smaller than that hair. The bound
therefore uses only the precedences that hold for *every* tolerated goal pose (the goal
footprint shrunk by the largest displacement the tolerances allow still conflicts with the
start; with a clearance, the distance plus that displacement stays below it), and subtracts the
length the tolerances can take off every segment of the sequence. Both changes only lower it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import networkx as nx
import numpy as np

from rearrange.bounds import dependency_graph, is_acyclic_without, minimum_fvs
from rearrange.placement import (
    ANGLE_TOL,
    CIRCLE,
    ELLIPSE,
    POLYGON,
    POS_TOL,
    Footprints,
    conflicts,
    curve_coords,
    polygons,
)
from rearrange.scene import Scene

#: Most events (misplaced objects + broken objects) the exact bound handles (2^E subsets).
MAX_EVENTS = 16
#: Most broken sets tried; beyond it no bound is given.
MAX_SETS = 400
#: Most Held-Karp table rows over all broken sets (sets x 2^events): about a second here.
MAX_WORK = 1 << 23
#: How far a tolerated pick or place point can be from the intended one (both coordinates).
POINT_SLACK = float(np.hypot(POS_TOL, POS_TOL))


def robust_graph(scene: Scene) -> nx.DiGraph:
    """The dependency graph (:func:`rearrange.bounds.dependency_graph`) restricted to the edges
    ``j -> i`` that hold for every goal pose of ``i`` the validator accepts (module docstring,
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

    ``broken`` is a broken set that attains it (objects the cheapest relaxed sequence moves more
    than once); ``sets`` how many broken sets were compared.
    """

    value: float
    actions: int
    broken: frozenset[int]
    sets: int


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
    """The shortest relaxed event sequence (module docstring) of every broken set of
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
    """The lower bound of the module docstring for plans with at most ``actions`` actions
    (default: the fewest possible, ``n_misplaced + |minimum FVS|``), or None when the scene is
    too large for it (more than ``max_events`` events, ``max_sets`` broken sets, or
    :data:`MAX_WORK` table rows in all) or when no plan has that few actions.
    """
    if {"class", "no-goal"} & scene.variants:
        return None  # its relaxation assumes one fixed goal per object (docs/variants.md)
    m = int(scene.misplaced.sum())
    g = robust_graph(scene) if graph is None and m else graph
    if actions is None and m:
        actions = _fewest_actions(g, m)
        if actions is None:
            return None
    plans = relaxed_plans(scene, actions, g, max_events, max_sets)
    if not plans:
        return None
    # Each segment of a sequence can lose the tolerance at both of its ends (module docstring):
    # D events have one segment inside, and consecutive events (and the home legs) one between.
    def slack(rp: RelaxedPlan) -> float:
        inside = sum(kind == "D" for kind, _ in rp.events)
        between = len(rp.events) - 1 + (2 if scene.home is not None else 0)
        return 2 * POINT_SLACK * (inside + between)

    best = min(plans, key=lambda rp: rp.value - slack(rp))
    # A free buffer visit can make the relaxed sequence shorter than the loaded travel alone,
    # which every plan has (each carry up to the tolerances at its ends).
    idx = np.flatnonzero(scene.misplaced)
    direct = float(np.maximum(np.hypot(*(scene.goals[idx, :2] - scene.starts[idx, :2]).T)
                              - 2 * POINT_SLACK, 0.0).sum())
    return PathBound(max(best.value - slack(best), direct), m if actions is None else actions,
                     best.broken, len(plans))


def _fewest_actions(g: nx.DiGraph, m: int) -> int | None:
    """``m + |minimum FVS|`` of ``g``, or None when the set is not proven minimum in time."""
    fvs = minimum_fvs(g, 2.0)
    return m + fvs.size if fvs.optimal else None


def _shortest_sequence(starts: np.ndarray, goals: np.ndarray, preds: list[list[int]],
                       broken: list[int],
                       home: np.ndarray | None) -> tuple[float, list[tuple[str, int]]]:
    """Held-Karp over the events of one broken set (module docstring): the length and the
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
