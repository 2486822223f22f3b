"""Schedules of the dependency planner: moves, the stays they create and their order constraints.

A *schedule* is the planner's working form of a plan: a list of moves ``(object index, place
pose)`` executed from the start poses, as :func:`rearrange.planners.common.build_plan` takes them.
Every move ends one *stay* of its object (the pose it is picked at) and begins the next one. Two
stays of different objects whose footprints conflict (the placement rule, clearance included)
must never be on the plane at the same time, so in a valid schedule one of them ends before the
other begins: an order constraint "the move that lifts the first comes before the move that
places the second". With each object's own moves kept in sequence these constraints form a DAG
over the moves, and every order that respects the DAG is valid as well: poses do not change, so
no placement can start to fail. That is what lets the planner reorder moves (:func:`reorder`,
:func:`perturb`), move buffer poses (:func:`relocate`), drop buffer visits (:func:`collapse`)
and merge two visits into one (:func:`merge_visits`) with cheap checks;
:func:`rearrange.simulate.simulate` confirms every result that is kept. Placement tests are
made cheap by :func:`pair_conflicts`; :func:`fvs_bits` finds feedback vertex sets of small
graphs given as bit sets (the walk and the candidate search use both).

Objects that start at their goal are never moved: they are fixed footprints like obstacles (no
start or goal footprint can conflict with them in a well-formed scene, so only buffer poses have
to avoid them).
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.geometry import ANGLE_TOL, POS_TOL, Circle, Layout, angle_diff
from rearrange.metrics import dependency_graph, tool_path
from rearrange.placement import Footprints, conflicts, same_pose
from rearrange.planners import tour
from rearrange.scene import Scene

#: A move: object index and place pose ``(x, y, theta)``.
Move = tuple[int, tuple[float, float, float]]
#: Buffer poses closer than this to a start or goal pose (position; angle in degrees) are not
#: used: :func:`rearrange.planners.common.build_plan` would read them as that pose.
SAME_POSE = 100 * POS_TOL
#: Largest schedule ordered exactly by Held-Karp in :func:`reorder` (``tour.held_karp``; about
#: 5 ms at 12 moves, 0.2 s at 15).
EXACT_MOVES = 12
#: Acyclicity checks the exact feedback vertex set search may spend before going greedy.
EXACT_FVS_CHECKS = 2000
#: Normal-sampling scales around each attractor of a buffer pose, in units of the object's radius.
RING_SCALES = (0.3, 1.0, 2.5)


def _pose(p: Sequence[float]) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


@dataclass(eq=False)
class Instance:
    """What the dependency planner derives once from a scene (indices are object indices)."""

    scene: Scene
    n: int = field(init=False)
    starts: NDArray[np.float64] = field(init=False)
    goals: NDArray[np.float64] = field(init=False)
    misplaced: NDArray[np.intp] = field(init=False)
    home: tuple[float, float] | None = field(init=False)
    graph: nx.DiGraph = field(init=False)
    static: NDArray[np.intp] = field(init=False)
    empty: Layout = field(init=False)
    radius: NDArray[np.float64] = field(init=False)
    inner: NDArray[np.float64] = field(init=False)
    kinds: NDArray[np.int8] = field(init=False)
    axes: NDArray[np.float64] = field(init=False)
    round_shape: NDArray[np.bool_] = field(init=False)
    circle_radius: NDArray[np.float64] = field(init=False)
    _cache: dict[tuple[int, tuple[float, float, float]], shapely.Polygon] = field(
        init=False, default_factory=dict)
    # Orders found by :func:`reorder`, by schedule.
    _orders: dict[tuple[Move, ...], tuple[Move, ...]] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        sc = self.scene
        self.n = sc.n
        self.starts = sc.starts
        self.goals = sc.goals
        self.misplaced = np.flatnonzero(sc.misplaced)
        self.home = None if sc.home is None else (sc.home.x, sc.home.y)
        self.graph = dependency_graph(sc)
        self.static = np.flatnonzero(~sc.misplaced)
        self.empty = sc.layout()
        for k in range(sc.n):
            self.empty.lift(k)
        self.radius = np.array([b.radius for b in sc.bodies], dtype=float)
        self.inner = np.array([b.inner_radius for b in sc.bodies], dtype=float)
        self.kinds = np.array([b.kind for b in sc.bodies], dtype=np.int8)
        self.axes = np.array([b.axes for b in sc.bodies], dtype=float).reshape(-1, 2)
        # A circle looks the same at every heading; turning it at a buffer gains nothing.
        self.round_shape = np.array([o.shape.type == "circle" for o in sc.objects], dtype=bool)
        # Half-extent of a circle's exact box at every heading (NaN for other shapes).
        self.circle_radius = np.array([o.shape.radius if isinstance(o.shape, Circle) else np.nan
                                       for o in sc.objects], dtype=float)

    def is_goal(self, k: int, pose: Sequence[float]) -> bool:
        """Is ``pose`` object ``k``'s goal (contract tolerances)?"""
        g = self.goals[k]
        return same_pose(pose, g)

    def footprint(self, k: int, pose: Sequence[float]) -> shapely.Polygon:
        """Footprint of object ``k`` at ``pose`` (the scene's own polygon for start and goal)."""
        if self.is_goal(k, pose):
            return self.scene.goal_footprints[k]
        if same_pose(pose, self.starts[k]):
            return self.scene.start_footprints[k]
        key = (k, _pose(pose))
        geom = self._cache.get(key)
        if geom is None:
            geom = shapely.polygons(self.scene.bodies[k].outline(*key[1]))
            if len(self._cache) > 200_000:
                self._cache.clear()
            self._cache[key] = geom
        return geom

    def prints(self, obj: NDArray[np.intp], poses: NDArray[np.float64],
               geoms: NDArray[np.object_]) -> Footprints:
        """Objects ``obj`` at ``poses`` with polygons ``geoms``, for the placement rule."""
        return Footprints(self.kinds[obj], poses.reshape(-1, 3), self.axes[obj],
                          self.scene.areas[obj], geoms)

    def buffer_thetas(self, k: int) -> list[float]:
        """Headings tried for a buffer pose of ``k``: start and goal heading (one for a circle)."""
        s, g = float(self.starts[k, 2]), float(self.goals[k, 2])
        if self.round_shape[k] or angle_diff(s, g) <= ANGLE_TOL:
            return [s]
        return [s, g]

    def usable_buffer(self, k: int, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which candidate buffer poses are not (nearly) ``k``'s start or goal pose."""
        ok = np.ones(len(poses), dtype=bool)
        for ref in (self.starts[k], self.goals[k]):
            close = np.flatnonzero((np.abs(poses[:, 0] - ref[0]) <= SAME_POSE)
                                   & (np.abs(poses[:, 1] - ref[1]) <= SAME_POSE))
            if len(close):
                t = np.abs((poses[close, 2] - ref[2] + 180.0) % 360.0 - 180.0)
                ok[close[t <= SAME_POSE]] = False
        return ok


def pair_conflicts(
    inst: Instance,
    obj_a: NDArray[np.intp], pose_a: NDArray[np.float64], geom_a: NDArray[np.object_],
    obj_b: NDArray[np.intp], pose_b: NDArray[np.float64], geom_b: NDArray[np.object_],
) -> NDArray[np.bool_]:
    """Element-wise: does object ``obj_a[i]`` at ``pose_a[i]`` (footprint ``geom_a[i]``)
    conflict with ``obj_b[i]`` at ``pose_b[i]`` (placement rule, clearance included)?

    Made cheap for crowded planes: a pair whose discs about the pose origins (inner radii)
    overlap by more than a thousandth of a radius conflicts for sure (its intersection area is
    far above the contract's 1e-6 of the smaller area), a pair whose outer discs are apart (by
    the clearance) is free for sure, and only the pairs in between are tested with shapely
    predicates. The answer errs only towards "conflict" (see the comment below), so every
    placement judged free here passes :func:`rearrange.simulate.apply`.
    """
    out = np.zeros(len(obj_a), dtype=bool)
    if not len(obj_a):
        return out
    c = inst.scene.clearance
    d = np.hypot(pose_a[:, 0] - pose_b[:, 0], pose_a[:, 1] - pose_b[:, 1])
    ra, rb = inst.inner[obj_a], inst.inner[obj_b]
    deep = (d < ra + rb - 1e-3 * np.minimum(ra, rb)) & (ra > 0) & (rb > 0)
    out |= deep
    near = np.flatnonzero((d < inst.radius[obj_a] + inst.radius[obj_b] + c) & ~deep)
    if len(near):
        # ``fast``: polygon pairs conflict on any interior overlap, which may only refuse a
        # placement the validator would accept, never the reverse; curves are exact.
        out[near] = conflicts(inst.prints(obj_a[near], pose_a[near], geom_a[near]),
                              inst.prints(obj_b[near], pose_b[near], geom_b[near]), c, fast=True)
    return out


def boxes(inst: Instance, obj: NDArray[np.intp], poses: NDArray[np.float64]) -> NDArray[np.float64]:
    """Exact axis-aligned bounds ``(m, 4)`` of objects ``obj`` at ``poses``."""
    if inst.round_shape[obj].all():
        # A circle's box does not turn with it: one vectorised expression for all of them.
        h = inst.circle_radius[obj]
        return np.column_stack([poses[:, 0] - h, poses[:, 1] - h, poses[:, 0] + h,
                                poses[:, 1] + h]).reshape(-1, 4)
    bodies = inst.scene.bodies
    return np.array([bodies[int(k)].box(float(p[0]), float(p[1]), float(p[2]))
                     for k, p in zip(obj, poses, strict=True)], dtype=float).reshape(-1, 4)


def _boxes_meet(
    inst: Instance, k: int, cand: NDArray[np.float64], obj: NDArray[np.intp],
    poses: NDArray[np.float64], qi: NDArray[np.intp], fi: NDArray[np.intp],
) -> NDArray[np.bool_]:
    """Which pairs ``(cand[qi], obj[fi] at poses[fi])`` have bounding boxes that meet (by the
    clearance); pairs of circles whose outer discs meet always do, so they skip the test."""
    if not len(qi) or (inst.round_shape[k] and inst.round_shape[obj].all()):
        return np.ones(len(qi), dtype=bool)
    c = inst.scene.clearance
    rows, inv = np.unique(qi, return_inverse=True)
    cb = inst.scene.bodies[k].bounds(cand[rows])
    ob = boxes(inst, obj, poses)
    a, b = cb[inv], ob[fi]
    return ((a[:, 0] < b[:, 2] + c) & (b[:, 0] < a[:, 2] + c)
            & (a[:, 1] < b[:, 3] + c) & (b[:, 1] < a[:, 3] + c))


def deep_limit(inst: Instance, k: int, obj: NDArray[np.intp]) -> NDArray[np.float64]:
    """Per other object: centre distances below this conflict for sure (inner discs overlap by
    more than a thousandth of a radius; ``-inf`` when either shape has no inner disc)."""
    rk, rin = inst.inner[k], inst.inner[obj]
    lim = rk + rin - 1e-3 * np.minimum(rk, rin)
    return np.where((rin > 0) & (rk > 0), lim, -np.inf)


def _near_pairs(
    inst: Instance, k: int, cand: NDArray[np.float64], obj: NDArray[np.intp],
    poses: NDArray[np.float64],
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
    """Pairs ``(candidate, other)`` that may conflict (outer discs and bounding boxes meet),
    and which of them conflict for sure (inner discs deeply overlap)."""
    c = inst.scene.clearance
    d = np.hypot(cand[:, None, 0] - poses[None, :, 0], cand[:, None, 1] - poses[None, :, 1])
    qi, fi = np.nonzero(d < inst.radius[k] + inst.radius[obj] + c)
    meet = _boxes_meet(inst, k, cand, obj, poses, qi, fi)
    qi, fi = qi[meet], fi[meet]
    deep = d[qi, fi] < deep_limit(inst, k, obj)[fi]
    return qi, fi, deep


def conflict_matrix(
    inst: Instance,
    k: int,
    cand: NDArray[np.float64],
    obj: NDArray[np.intp],
    poses: NDArray[np.float64],
    geoms: NDArray[np.object_],
) -> NDArray[np.bool_]:
    """``(q, m)``: does object ``k`` at candidate pose ``cand[a]`` conflict with the footprint
    ``geoms[b]`` of object ``obj[b]`` at ``poses[b]`` (:func:`pair_conflicts`)? Only pairs
    whose outer discs and bounding boxes meet are tested, and candidate footprints are built
    only where a test needs them."""
    out = np.zeros((len(cand), len(obj)), dtype=bool)
    if not len(cand) or not len(obj):
        return out
    qi, fi, deep = _near_pairs(inst, k, cand, obj, poses)
    out[qi[deep], fi[deep]] = True
    qi, fi = qi[~deep], fi[~deep]
    if len(qi):
        need = np.unique(qi)
        fp = np.empty(len(cand), dtype=object)
        fp[need] = inst.scene.bodies[k].footprints(cand[need])
        out[qi, fi] = pair_conflicts(inst, np.full(len(qi), k, dtype=np.intp), cand[qi], fp[qi],
                                     obj[fi], poses[fi], geoms[fi])
    return out


def placeable(
    inst: Instance,
    k: int,
    cand: NDArray[np.float64],
    obj: NDArray[np.intp],
    poses: NDArray[np.float64],
    geoms: NDArray[np.object_],
) -> NDArray[np.bool_]:
    """Which candidate poses ``cand`` of object ``k`` obey the placement rule against the
    footprints ``geoms`` of objects ``obj`` at ``poses``, the workspace and the obstacles (the
    rule of :meth:`rearrange.geometry.Layout.free_mask`, tested as in :func:`conflict_matrix`;
    candidates that surely conflict are dropped before any shapely test)."""
    body = inst.scene.bodies[k]
    rules = inst.scene.rules
    if not len(cand):
        ok = np.zeros(0, dtype=bool)
    elif inst.round_shape[k]:
        ok = rules.inside(boxes(inst, np.full(len(cand), k, dtype=np.intp), cand))
    else:
        ok = rules.inside(body.bounds(cand))
    if not ok.any() or not len(obj):
        return _obstacles(inst, k, cand, ok)
    idx = np.flatnonzero(ok)
    sub = cand[idx]
    c = inst.scene.clearance
    # In a crowd most candidates conflict deeply with some object: one matrix product settles
    # those before any pair is looked at on its own (deep overlaps imply that the outer discs
    # and the boxes meet). Squared distances as |s|^2 + |p|^2 - 2 s.p, with the limit lowered
    # by far more than their rounding error, so a pair called deep here is deep; a deep pair
    # missed by the margin goes to the exact tests below, which find its conflict.
    xy, pxy = sub[:, :2], poses[:, :2]
    cc = np.einsum("ij,ij->i", xy, xy)
    pp = np.einsum("ij,ij->i", pxy, pxy)
    deep = deep_limit(inst, k, obj)
    tol = 1e-9 * (float(cc.max()) + float(pp.max()) + 1.0)
    deep2 = np.where(deep > 0, deep * deep - tol, -np.inf)
    lhs = xy @ (-2.0 * pxy.T)
    lhs += pp - deep2
    bad: NDArray[np.bool_] = np.asarray(lhs.min(axis=1) < -cc)
    live = np.flatnonzero(~bad)
    dx = sub[live, None, 0] - poses[None, :, 0]
    dy = sub[live, None, 1] - poses[None, :, 1]
    d2 = dx * dx + dy * dy
    reach = inst.radius[k] + inst.radius[obj] + c
    li, fi = np.nonzero(d2 < reach * reach)
    qi = live[li]
    meet = _boxes_meet(inst, k, sub, obj, poses, qi, fi)
    li, qi, fi = li[meet], qi[meet], fi[meet]
    if len(qi):
        need = np.unique(qi)
        fp = np.empty(len(idx), dtype=object)
        fp[need] = body.footprints(sub[need])
        # Two rounds: each candidate against its nearest neighbour first (in a crowd that one
        # usually conflicts), then the survivors against the rest.
        dist = d2[li, fi]
        order = np.lexsort((dist, qi))
        first = order[np.r_[True, qi[order][1:] != qi[order][:-1]]]
        rest = np.ones(len(qi), dtype=bool)
        rest[first] = False
        for part in (first, None):
            if part is None:
                part = np.flatnonzero(rest & ~bad[qi])
            if not len(part):
                continue
            hit = pair_conflicts(inst, np.full(len(part), k, dtype=np.intp), sub[qi[part]],
                                 fp[qi[part]], obj[fi[part]], poses[fi[part]], geoms[fi[part]])
            bad[qi[part[hit]]] = True
    ok[idx[bad]] = False
    return _obstacles(inst, k, cand, ok)


def _obstacles(inst: Instance, k: int, cand: NDArray[np.float64],
               ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``ok`` with the candidates that conflict with an obstacle cleared."""
    if len(inst.scene.rules.obstacles) and ok.any():
        idx = np.flatnonzero(ok)
        ok[idx] = inst.empty.free_mask(k, cand[idx])
    return ok


@dataclass(frozen=True, eq=False)
class Timeline:
    """Per move ``t`` of a schedule: object, pick and place pose, and its object's neighbours.

    ``prev[t]`` is the object's previous move (-1: it is picked at its start) and ``next[t]``
    its next move (``len``: it stays for good, which is the goal).
    """

    obj: NDArray[np.intp]
    pick: NDArray[np.float64]
    place: NDArray[np.float64]
    prev: NDArray[np.intp]
    next: NDArray[np.intp]

    def __len__(self) -> int:
        return len(self.obj)


def timeline(inst: Instance, moves: Sequence[Move]) -> Timeline:
    """The :class:`Timeline` of ``moves``."""
    m = len(moves)
    obj = np.array([k for k, _ in moves], dtype=np.intp)
    place = np.array([p for _, p in moves], dtype=float).reshape(m, 3)
    pick = np.empty((m, 3))
    prev = np.full(m, -1, dtype=np.intp)
    nxt = np.full(m, m, dtype=np.intp)
    last: dict[int, int] = {}
    for t, k in enumerate(obj.tolist()):
        if k in last:
            p = last[k]
            prev[t], nxt[p] = p, t
            pick[t] = place[p]
        else:
            pick[t] = inst.starts[k]
        last[k] = t
    return Timeline(obj, pick, place, prev, nxt)


def path_length(inst: Instance, moves: Sequence[Move]) -> float:
    """Tool path of ``moves`` (contract, "Metrics"), home legs included when there is a home."""
    if not moves:
        return 0.0
    tl = timeline(inst, moves)
    loaded, empty = tool_path(tl.pick, tl.place, inst.home)
    return loaded + empty


def cost_key(inst: Instance, moves: Sequence[Move]) -> tuple[int, float]:
    """What the planner minimises, lexicographically: actions first, then tool path."""
    return (len(moves), path_length(inst, moves))


@dataclass(frozen=True, eq=False)
class Stays:
    """Every stay of a schedule: object, pose, footprint, first and last move.

    A stay begins with the move that places the object (-1 for its start) and ends with the move
    that picks it up again (the schedule's length for a stay that lasts: the goal).
    """

    obj: NDArray[np.intp]
    pose: NDArray[np.float64]
    geom: NDArray[np.object_]
    begin: NDArray[np.intp]
    end: NDArray[np.intp]


def stays(inst: Instance, moves: Sequence[Move], tl: Timeline | None = None) -> Stays:
    """The :class:`Stays` of ``moves``: start stays of moved objects, then one per move."""
    tl = timeline(inst, moves) if tl is None else tl
    m = len(tl)
    first = tl.prev < 0
    moved = tl.obj[first]
    obj = np.concatenate([moved, tl.obj])
    pose = np.vstack([inst.starts[moved].reshape(-1, 3), tl.place.reshape(-1, 3)])
    begin = np.concatenate([np.full(len(moved), -1, dtype=np.intp), np.arange(m, dtype=np.intp)])
    end = np.concatenate([np.flatnonzero(first).astype(np.intp), tl.next])
    geom = np.array([inst.scene.start_footprints[k] for k in moved.tolist()]
                    + [inst.footprint(int(k), p) for k, p in zip(tl.obj, tl.place, strict=True)],
                    dtype=object)
    return Stays(obj, pose, geom, begin, end)


def conflict_pairs(inst: Instance, st: Stays) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Pairs ``(a, b)``, ``a < b``, of stays of different objects whose footprints conflict."""
    if len(st.obj) < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    tree = shapely.STRtree(st.geom)
    c = inst.scene.clearance
    if c > 0:
        a, b = tree.query(st.geom, predicate="dwithin", distance=c)
    else:
        a, b = tree.query(st.geom, predicate="intersects")
    keep = (a < b) & (st.obj[a] != st.obj[b])
    a, b = a[keep], b[keep]
    bad = pair_conflicts(inst, st.obj[a], st.pose[a], st.geom[a], st.obj[b], st.pose[b],
                         st.geom[b])
    return a[bad], b[bad]


def constraints(inst: Instance, moves: Sequence[Move]) -> list[tuple[int, int]] | None:
    """Order constraints ``(s, t)``: move ``s`` must come before move ``t`` (module docstring).

    None when the schedule is invalid: two conflicting stays are on the plane together.
    """
    tl = timeline(inst, moves)
    st = stays(inst, moves, tl)
    a, b = conflict_pairs(inst, st)
    out = [(int(p), int(t)) for p, t in zip(tl.prev, range(len(tl)), strict=True) if p >= 0]
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        if st.end[x] <= st.begin[y]:
            out.append((int(st.end[x]), int(st.begin[y])))
        elif st.end[y] <= st.begin[x]:
            out.append((int(st.end[y]), int(st.begin[x])))
        else:
            return None
    return out


def reorder(inst: Instance, moves: Sequence[Move], time_limit: float) -> list[Move]:
    """The best order of ``moves`` found under their order constraints (positions unchanged).

    Empty travel between moves is an asymmetric open path with precedences (:mod:`tour`):
    Held-Karp up to :data:`EXACT_MOVES` moves, else Or-opt and 2-opt from the given order.
    Never worse than ``moves``.
    """
    if len(moves) < 2 or time_limit <= 0:
        return list(moves)
    key = tuple(moves)
    known = inst._orders.get(key)
    if known is not None:
        return list(known)
    cons = constraints(inst, moves)
    if cons is None:
        return list(moves)
    tl = timeline(inst, moves)
    prob = tour.Problem.from_points(tl.pick, tl.place, inst.home, inst.home, cons)
    t0 = time.perf_counter()
    if len(moves) <= EXACT_MOVES:
        order = tour.held_karp(prob).order
    else:
        order = tour.local_search(prob, tuple(range(len(moves))), time_limit).order
    out = [moves[t] for t in order]
    # The anytime loop reorders the same schedule now and then; an order found before its
    # time limit ran out is what a new search would find too, so it is kept.
    if time.perf_counter() - t0 < time_limit:
        if len(inst._orders) > 2_000:
            inst._orders.clear()
        inst._orders[key] = tuple(out)
    return out


def perturb(
    inst: Instance, moves: Sequence[Move], rng: np.random.Generator, strength: int
) -> list[Move]:
    """``strength`` random relocations of single moves to other positions their constraints
    allow (the kick of an iterated local search)."""
    cons = constraints(inst, moves)
    if cons is None or len(moves) < 3:
        return list(moves)
    m = len(moves)
    order = list(range(m))
    before: list[list[int]] = [[] for _ in range(m)]
    after: list[list[int]] = [[] for _ in range(m)]
    for s, t in cons:
        before[t].append(s)
        after[s].append(t)
    for _ in range(strength):
        pos = {v: i for i, v in enumerate(order)}
        v = int(rng.integers(m))
        lo = max((pos[u] for u in before[v]), default=-1) + 1
        hi = min((pos[u] for u in after[v]), default=m)
        i = pos[v]
        order.pop(i)
        # Positions lo..hi-1 of the old order stay legal once v is out.
        hi -= 1
        j = int(rng.integers(lo, hi + 1))
        order.insert(j, v)
    return [moves[t] for t in order]


def _weiszfeld(points: NDArray[np.float64], iterations: int = 30) -> NDArray[np.float64]:
    """Geometric median of ``points`` (the pose minimising the sum of distances to them)."""
    x = points.mean(axis=0)
    for _ in range(iterations):
        d = np.hypot(*(points - x).T)
        if np.any(d < 1e-9):
            return points[int(np.argmin(d))].copy()
        w = 1.0 / d
        x = (points * w[:, None]).sum(axis=0) / w.sum()
    return np.asarray(x)


def detour_points(tl: Timeline, t: int) -> NDArray[np.float64]:
    """The positions whose distance to move ``t``'s place pose is part of the tool path.

    Move ``t`` places its object at ``x``, picked again by move ``e = next[t]``: the path has
    ``pick_t -> x``, ``x -> pick_{t+1}`` (unless ``t + 1 = e``), ``place_{e-1} -> x`` and
    ``x -> place_e``.
    """
    e = int(tl.next[t])
    pts = [tl.pick[t, :2]]
    if t + 1 != e and t + 1 < len(tl):
        pts.append(tl.pick[t + 1, :2])
    if e < len(tl):
        if e - 1 != t:
            pts.append(tl.place[e - 1, :2])
        pts.append(tl.place[e, :2])
    return np.array(pts, dtype=float)


def sample_around(
    rng: np.random.Generator,
    attractors: NDArray[np.float64],
    scale: float,
    thetas: Sequence[float],
    per: int,
    bounds: tuple[float, float, float, float],
    uniform: int = 0,
) -> NDArray[np.float64]:
    """Candidate poses: normal around each attractor at :data:`RING_SCALES` times ``scale``
    (``per`` each), plus ``uniform`` over ``bounds``; headings drawn from ``thetas``."""
    att = np.asarray(attractors, dtype=float).reshape(-1, 2)
    # One draw for every attractor and ring: the generator fills the array in C order, so this
    # gives exactly the numbers of one call per attractor and ring, in that order.
    rings = np.asarray(RING_SCALES, dtype=float) * scale
    xy = rng.normal(att[:, None, None, :], rings[None, :, None, None],
                    size=(len(att), len(rings), per, 2)).reshape(-1, 2)
    if uniform:
        xy = np.vstack([xy, rng.uniform(bounds[:2], bounds[2:], size=(uniform, 2))])
    heading = np.asarray(thetas, dtype=float)
    # A draw from a single heading takes nothing from the generator: skip it.
    th = (np.full(len(xy), heading[0]) if len(heading) == 1
          else heading[rng.integers(0, len(heading), size=len(xy))])
    return np.column_stack([xy, th])


def _alive(st: Stays, lo: int, hi: int, k: int) -> NDArray[np.intp]:
    """Stays of objects other than ``k`` on the plane at some moment in ``[lo, hi)``."""
    return np.flatnonzero((st.obj != k) & (st.begin < hi) & (st.end > lo))


def relocate(
    inst: Instance, moves: Sequence[Move], rng: np.random.Generator, samples: int = 96
) -> list[Move]:
    """Move every buffer pose to the free spot that shortens the tool path most (if any).

    For a buffer move ``t`` (object ``k``, picked again at ``e``), candidates are sampled around
    the geometric median of :func:`detour_points` and around each of them; a candidate is
    admissible when it is inside the workspace and conflicts with no obstacle, fixed object and
    no stay of another object that is on the plane during ``[t, e)``, so the schedule stays valid
    without reordering. Rotating at the buffer is allowed (start or goal heading).
    """
    out = list(moves)
    tl = timeline(inst, out)
    r = inst.scene.rules
    bounds = (r.xmin, r.ymin, r.xmax, r.ymax)
    for t in range(len(out)):
        k, place = out[t]
        if inst.is_goal(k, place):
            continue
        st = stays(inst, out, tl)
        e = int(tl.next[t])
        pts = detour_points(tl, t)
        cur = np.asarray(place[:2])
        base = float(np.hypot(*(pts - cur).T).sum())
        attract = np.vstack([_weiszfeld(pts), pts, cur[None, :]])
        cand = sample_around(rng, attract, float(inst.radius[k]), inst.buffer_thetas(k),
                             max(1, samples // (len(attract) * len(RING_SCALES))), bounds)
        cand = cand[inst.usable_buffer(k, cand)]
        if not len(cand):
            continue
        cost = np.hypot(cand[:, None, 0] - pts[None, :, 0], cand[:, None, 1] - pts[None, :, 1])
        total = cost.sum(axis=1)
        better = total < base - 1e-9
        if not better.any():
            continue
        cand, total = cand[better], total[better]
        alive = _alive(st, t, e, k)
        obj = np.concatenate([st.obj[alive], inst.static])
        poses = np.vstack([st.pose[alive].reshape(-1, 3), inst.starts[inst.static].reshape(-1, 3)])
        geoms = np.concatenate([st.geom[alive], inst.scene.start_footprints[inst.static]])
        ok = placeable(inst, k, cand, obj, poses, geoms)
        if ok.any():
            best = cand[ok][int(np.argmin(total[ok]))]
            out[t] = (k, _pose(best))
            tl = timeline(inst, out)
    return out


def _stay_conflicts(inst: Instance, st: Stays, i: int) -> NDArray[np.intp]:
    """Stays of other objects whose footprint conflicts with stay ``i``'s."""
    k = int(st.obj[i])
    others = np.flatnonzero(st.obj != k)
    if not len(others):
        return others
    hit = pair_conflicts(inst, np.full(len(others), k, dtype=np.intp),
                         np.repeat(st.pose[i:i + 1], len(others), axis=0),
                         np.repeat(st.geom[i:i + 1], len(others)),
                         st.obj[others], st.pose[others], st.geom[others])
    return others[hit]


def collapse(inst: Instance, moves: Sequence[Move]) -> list[Move]:
    """Drop buffer visits that are not needed, repeatedly (fewer actions, shorter path).

    A buffer stay ``B`` of object ``k`` sits between its previous stay ``P`` (begun at move
    ``b0``, -1 for the start) and its next stay ``N`` (ended at move ``e1``; the length of the
    schedule for the goal). Dropping ``B`` means one move ``P -> N`` at some slot ``tau``
    instead of the two moves into and out of ``B``: ``P`` then lasts until ``tau`` and ``N``
    from ``tau`` on. Every other stay conflicting with ``P`` must begin at or after ``tau`` (or
    have ended before ``b0``), every one conflicting with ``N`` must end before ``tau`` (or
    begin after ``e1``): an interval of slots, of which the one with the shortest tool path is
    taken. This turns "to a buffer, later to the goal" into "straight to the goal" whenever the
    goal is free at some moment while the start is still needed by nobody.
    """
    out = list(moves)
    changed = True
    while changed:
        changed = False
        tl = timeline(inst, out)
        st = stays(inst, out, tl)
        m = len(out)
        n_start = int((tl.prev < 0).sum())
        for t in range(m):
            k, place = out[t]
            if inst.is_goal(k, place):
                continue
            e = int(tl.next[t])
            p = int(tl.prev[t])
            before = n_start + p if p >= 0 else int(
                np.flatnonzero((st.obj == k) & (st.begin < 0))[0])
            after = n_start + e
            b0, e1 = int(st.begin[before]), int(st.end[after])
            lo, hi = b0 + 1, e1
            for s_ in _stay_conflicts(inst, st, before).tolist():
                if st.end[s_] > b0:
                    hi = min(hi, int(st.begin[s_]))
            for s_ in _stay_conflicts(inst, st, after).tolist():
                if st.begin[s_] < e1:
                    lo = max(lo, int(st.end[s_]) + 1)
            if lo > hi:
                continue
            rest = [i for i in range(m) if i not in (t, e)]
            best: list[Move] | None = None
            best_len = math.inf
            for tau in range(lo, hi + 1):
                cand = ([out[i] for i in rest if i < tau] + [out[e]]
                        + [out[i] for i in rest if i >= tau])
                length = path_length(inst, cand)
                if length < best_len:
                    best, best_len = cand, length
            if best is not None:
                out = best
                changed = True
                break
    return out


def merge_visits(
    inst: Instance, moves: Sequence[Move], rng: np.random.Generator, samples: int = 96
) -> list[Move]:
    """Turn two buffer visits in a row of one object into one, where a single pose fits.

    Object ``k`` placed at buffer ``B1`` by move ``t1``, moved on to buffer ``B2`` by ``t2`` and
    picked from there by ``e``: a pose ``x`` that conflicts with no stay of another object on
    the plane during ``[t1, e)`` (sampled like :func:`relocate`, around the points of the
    detour) replaces both, and move ``t2`` is dropped: one action fewer.
    """
    out = list(moves)
    r = inst.scene.rules
    bounds = (r.xmin, r.ymin, r.xmax, r.ymax)
    t1 = 0
    while t1 < len(out):
        k, place = out[t1]
        tl = timeline(inst, out)
        t2 = int(tl.next[t1])
        if inst.is_goal(k, place) or t2 >= len(out) or inst.is_goal(*out[t2]):
            t1 += 1
            continue
        e = int(tl.next[t2])
        st = stays(inst, out, tl)
        pts = np.array([tl.pick[t1, :2], tl.place[e, :2]])
        cand = sample_around(rng, np.vstack([_weiszfeld(pts), pts, tl.place[[t1, t2], :2]]),
                             float(inst.radius[k]), inst.buffer_thetas(k),
                             max(1, samples // (5 * len(RING_SCALES))), bounds,
                             uniform=samples // 2)
        cand = cand[inst.usable_buffer(k, cand)]
        alive = _alive(st, t1, e, k)
        obj = np.concatenate([st.obj[alive], inst.static])
        poses = np.vstack([st.pose[alive].reshape(-1, 3), inst.starts[inst.static].reshape(-1, 3)])
        geoms = np.concatenate([st.geom[alive], inst.scene.start_footprints[inst.static]])
        ok = placeable(inst, k, cand, obj, poses, geoms)
        if ok.any():
            free = cand[ok]
            cost = np.hypot(*(free[:, None, :2] - pts[None, :, :]).transpose(2, 0, 1)).sum(1)
            out[t1] = (k, _pose(free[int(np.argmin(cost))]))
            out.pop(t2)
            continue
        t1 += 1
    return out


# ---- feedback vertex sets on bit sets -----------------------------------------------------------

def _core(out: Sequence[int], nodes: int) -> int:
    """The nodes of ``nodes`` left after repeatedly dropping those without an incoming or an
    outgoing edge inside the set (no cycle passes through them)."""
    while True:
        incoming = 0
        x = nodes
        while x:
            low = x & -x
            incoming |= out[low.bit_length() - 1]
            x ^= low
        incoming &= nodes
        keep = 0
        x = nodes
        while x:
            low = x & -x
            if incoming & low and out[low.bit_length() - 1] & nodes:
                keep |= low
            x ^= low
        if keep == nodes:
            return nodes
        nodes = keep


def _cycle(out: Sequence[int], core: int) -> int:
    """A cycle (bit set) inside ``core``, a non-empty set in which every node has an edge into
    the set and one from it: the shortest through the first node of ``core`` that lies on one
    (``core`` itself, which every FVS meets too, if there were none)."""
    for s in _bits(core):
        parent = {s: -1}
        frontier = [s]
        while frontier:
            nxt = []
            for v in frontier:
                succ = out[v] & core
                if succ >> s & 1:
                    cyc = 0
                    while v >= 0:
                        cyc |= 1 << v
                        v = parent[v]
                    return cyc
                for w in _bits(succ):
                    if w not in parent:
                        parent[w] = v
                        nxt.append(w)
            frontier = nxt
    return core


def _bits(x: int) -> list[int]:
    out = []
    while x:
        low = x & -x
        out.append(low.bit_length() - 1)
        x ^= low
    return out


def fvs_bits(out: Sequence[int], nodes: int, budget: int = EXACT_FVS_CHECKS) -> int:
    """A feedback vertex set (bit set) of the graph ``out`` (bit sets) restricted to ``nodes``:
    minimum when it is found within ``budget`` acyclicity checks (all sets of one size are
    tried before the next size), else greedy (largest ``in * out`` degree first).

    Cached: the walks and the candidate search ask for the same small graphs again and again.
    """
    return _fvs_bits(tuple(out), nodes, budget)


@functools.lru_cache(maxsize=1 << 16)
def _fvs_bits(out: tuple[int, ...], nodes: int, budget: int) -> int:
    """:func:`fvs_bits`, on hashable arguments."""
    core = _core(out, nodes)
    if not core:
        return 0
    members = [1 << v for v in _bits(core)]
    # Cycles seen so far: a set that misses one of them cannot be an FVS, so it is skipped
    # without an acyclicity check (the sets still come in the same order, and the budget
    # counts them all, so the answer is that of trying every one).
    cycles = [_cycle(out, core)]
    checks = 0
    for size in range(1, len(members) + 1):
        count = math.comb(len(members), size)
        if checks + count > budget:
            break
        checks += count
        for combo in itertools.combinations(members, size):
            mask = sum(combo)
            if not all(c & mask for c in cycles):
                continue
            left = _core(out, core & ~mask)
            if not left:
                return mask
            cycles.append(_cycle(out, left))
    chosen = 0
    while core:
        live = _bits(core)
        indeg = {v: sum(1 for u in live if out[u] >> v & 1) for v in live}
        best = max(live, key=lambda v: ((out[v] & core).bit_count() * indeg[v], -v))
        chosen |= 1 << best
        core = _core(out, core & ~(1 << best))
    return chosen


def fvs_size(out: Sequence[int], nodes: int) -> int:
    """Size of :func:`fvs_bits`."""
    return fvs_bits(out, nodes).bit_count()
