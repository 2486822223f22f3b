"""What the dependency planner derives once from a scene, and its fast placement tests.

:class:`Instance` holds the scene's arrays and caches; :func:`pair_conflicts`,
:func:`conflict_matrix` and :func:`placeable` decide placements by the placement rule
(:mod:`rearrange.placement`), with cheap sure-conflict and sure-free shortcuts first. Objects
that start at their goal are fixed footprints like obstacles.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.bounds import dependency_graph
from rearrange.geometry import ANGLE_TOL, POS_TOL, Circle, Ellipse, Layout, Rectangle, angle_diff
from rearrange.placement import Footprints, conflicts, same_pose
from rearrange.scene import Scene

#: Most numbers kept by each per-object cache of :class:`Instance` (16 MB of float64).
CACHE_ENTRIES = 2_000_000
#: A move: object index and place pose ``(x, y, theta)``.
Move = tuple[int, tuple[float, float, float]]
#: Buffer poses closer than this to a start or goal pose (position; angle in degrees) are not
#: used: :func:`rearrange.planners.common.build_plan` would read them as that pose.
SAME_POSE = 100 * POS_TOL


def pose_tuple(p: Sequence[float]) -> tuple[float, float, float]:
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
    _empty: Layout | None = field(init=False, default=None)
    radius: NDArray[np.float64] = field(init=False)
    inner: NDArray[np.float64] = field(init=False)
    kinds: NDArray[np.int8] = field(init=False)
    axes: NDArray[np.float64] = field(init=False)
    round_shape: NDArray[np.bool_] = field(init=False)
    circle_radius: NDArray[np.float64] = field(init=False)
    #: Per object: 0 circle, 1 ellipse, 2 rectangle, 3 polygon (how :func:`boxes` bounds it),
    #: and the half-axes of the first three (the radius twice for a circle).
    box_kind: NDArray[np.int8] = field(init=False)
    half_axes: NDArray[np.float64] = field(init=False)
    _cache: dict[tuple[int, tuple[float, float, float]], shapely.Polygon] = field(
        init=False, default_factory=dict)
    # Orders found by :func:`reorder`, by schedule.
    _orders: dict[tuple[Move, ...], tuple[Move, ...]] = field(init=False, default_factory=dict)
    # Rows of :func:`deep_limit` over every object, by object (bounded: see there).
    _deep: dict[int, NDArray[np.float64]] = field(init=False, default_factory=dict)
    #: :meth:`rearrange.geometry.Rules.buffer_box` of the scene (the rules are frozen).
    buffer_box: tuple[float, float, float, float] = field(init=False)
    #: :func:`~rearrange.bounds.fvs.reduced_greedy_fvs` of ``graph`` once computed (``[set]``).
    reduced_fvs: list[frozenset[int]] = field(init=False, default_factory=list)
    #: ``others[k]``: every object index but ``k``, built on first use.
    _others: dict[int, NDArray[np.intp]] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        sc = self.scene
        self.n = sc.n
        self.starts = sc.starts
        self.goals = sc.goals
        self.misplaced = np.flatnonzero(sc.misplaced)
        self.home = None if sc.home is None else (sc.home.x, sc.home.y)
        self.graph = dependency_graph(sc)
        self.static = np.flatnonzero(~sc.misplaced)
        self.radius = np.array([b.radius for b in sc.bodies], dtype=float)
        self.inner = np.array([b.inner_radius for b in sc.bodies], dtype=float)
        self.kinds = np.array([b.kind for b in sc.bodies], dtype=np.int8)
        self.axes = np.array([b.axes for b in sc.bodies], dtype=float).reshape(-1, 2)
        # A circle looks the same at every heading; turning it at a buffer gains nothing.
        self.round_shape = np.array([o.shape.type == "circle" for o in sc.objects], dtype=bool)
        # Half-extent of a circle's exact box at every heading (NaN for other shapes).
        self.circle_radius = np.array([o.shape.radius if isinstance(o.shape, Circle) else np.nan
                                       for o in sc.objects], dtype=float)
        self.buffer_box = sc.rules.buffer_box()
        kind = {Circle: 0, Ellipse: 1, Rectangle: 2}
        self.box_kind = np.array([kind.get(type(o.shape), 3) for o in sc.objects], dtype=np.int8)
        self.half_axes = np.array(
            [(o.shape.radius, o.shape.radius) if isinstance(o.shape, Circle)
             else (o.shape.width / 2, o.shape.height / 2)
             if isinstance(o.shape, Ellipse | Rectangle) else (np.nan, np.nan)
             for o in sc.objects], dtype=float).reshape(-1, 2)

    @property
    def empty(self) -> Layout:
        """The scene's layout with every object lifted (obstacles and regions only; built on
        first use: scenes without obstacles never need it)."""
        if self._empty is None:
            self._empty = self.scene.layout()
            for k in range(self.n):
                self._empty.lift(k)
        return self._empty

    def others(self, k: int) -> NDArray[np.intp]:
        """Every object index but ``k`` (cached; do not modify)."""
        out = self._others.get(k)
        if out is None:
            if (len(self._others) + 1) * self.n > CACHE_ENTRIES:
                self._others.clear()
            out = np.delete(np.arange(self.n), k)
            self._others[k] = out
        return out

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
        key = (k, pose_tuple(pose))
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
            near_x = np.abs(poses[:, 0] - ref[0]) <= SAME_POSE
            if not near_x.any():
                continue
            close = np.flatnonzero(near_x & (np.abs(poses[:, 1] - ref[1]) <= SAME_POSE))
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
    quad = near[(inst.box_kind[obj_a[near]] == 2) & (inst.box_kind[obj_b[near]] == 2)]
    if len(quad):
        # Rectangle pairs clearly apart or clearly overlapping are settled by their separating
        # axes (what the shapely predicates below would say); the rest go to those predicates.
        sep, tol = quad_separation(geom_a[quad], geom_b[quad])
        apart, overlap = sep > c + tol, sep < -tol
        out[quad[overlap]] = True
        settled = np.zeros(len(obj_a), dtype=bool)
        settled[quad[apart | overlap]] = True
        near = near[~settled[near]]
    if len(near):
        # ``fast``: polygon pairs conflict on any interior overlap, which may only refuse a
        # placement the validator would accept, never the reverse; curves are exact.
        out[near] = conflicts(inst.prints(obj_a[near], pose_a[near], geom_a[near]),
                              inst.prints(obj_b[near], pose_b[near], geom_b[near]), c, fast=True)
    return out


def quad_separation(geom_a: NDArray[np.object_], geom_b: NDArray[np.object_]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(sep, tol)`` per pair of convex quadrilaterals (rectangle footprints): ``sep`` is the
    largest gap between their projections on the unit normals of their eight edges. Beyond
    ``tol`` (far above its rounding error) it decides the shapely predicates: ``sep > d + tol``
    means apart by more than ``d`` (a gap on an axis is a lower bound on the distance),
    ``sep < -tol`` that the interiors overlap (convex sets without a separating edge normal
    intersect, and still do when both shrink by ``tol / 2``). Pairs not of four vertices each
    get ``sep`` NaN (never decided)."""
    n = len(geom_a)
    sep = np.full(n, np.nan)
    tol = np.zeros(n)
    if not n:
        return sep, tol
    ok = np.flatnonzero((shapely.get_num_coordinates(geom_a) == 5)
                        & (shapely.get_num_coordinates(geom_b) == 5))
    if not len(ok):
        return sep, tol
    pa = shapely.get_coordinates(geom_a[ok]).reshape(-1, 5, 2)
    pb = shapely.get_coordinates(geom_b[ok]).reshape(-1, 5, 2)
    # Vertices (x, y: (n, 8)) of both, and the unit normals of the eight edges (closed rings:
    # vertex i + 1 follows vertex i).
    x = np.concatenate([pa[:, :4, 0], pb[:, :4, 0]], axis=1)
    y = np.concatenate([pa[:, :4, 1], pb[:, :4, 1]], axis=1)
    ex = np.concatenate([pa[:, 1:, 0] - pa[:, :4, 0], pb[:, 1:, 0] - pb[:, :4, 0]], axis=1)
    ey = np.concatenate([pa[:, 1:, 1] - pa[:, :4, 1], pb[:, 1:, 1] - pb[:, :4, 1]], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):  # a zero edge: NaN, undecided
        length = np.hypot(ex, ey)
        nx_, ny_ = ey / length, -ex / length
    # Projections of each vertex on every axis, (n, 8) each; min and max over four by
    # element-wise chains (reductions over a short axis are slow in numpy).
    pv = [nx_ * x[:, v:v + 1] + ny_ * y[:, v:v + 1] for v in range(8)]
    lo_a = np.minimum(np.minimum(pv[0], pv[1]), np.minimum(pv[2], pv[3]))
    hi_a = np.maximum(np.maximum(pv[0], pv[1]), np.maximum(pv[2], pv[3]))
    lo_b = np.minimum(np.minimum(pv[4], pv[5]), np.minimum(pv[6], pv[7]))
    hi_b = np.maximum(np.maximum(pv[4], pv[5]), np.maximum(pv[6], pv[7]))
    gap = np.maximum(lo_b - hi_a, lo_a - hi_b)
    sep[ok] = gap.max(axis=1)
    tol[ok] = 1e-9 * (1.0 + np.maximum(np.abs(x).max(axis=1), np.abs(y).max(axis=1)))
    return sep, tol


def boxes(inst: Instance, obj: NDArray[np.intp], poses: NDArray[np.float64]) -> NDArray[np.float64]:
    """Exact axis-aligned bounds ``(m, 4)`` of objects ``obj`` at ``poses``."""
    if inst.round_shape[obj].all():
        # A circle's box does not turn with it: one vectorised expression for all of them.
        h = inst.circle_radius[obj][:, None]
        out = np.empty((len(poses), 4))
        np.subtract(poses[:, :2], h, out=out[:, :2])
        np.add(poses[:, :2], h, out=out[:, 2:])
        return out
    bodies = inst.scene.bodies
    return np.array([bodies[int(k)].box(float(p[0]), float(p[1]), float(p[2]))
                     for k, p in zip(obj, poses, strict=True)], dtype=float).reshape(-1, 4)


def fast_boxes(inst: Instance, obj: NDArray[np.intp],
               poses: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`boxes` in numpy for circles, ellipses and rectangles (polygons by :func:`boxes`):
    the same formulas, equal up to the last bits of numpy's cosine, so callers that need
    :func:`boxes` exactly decide pairs within a rounding margin with it (:func:`_boxes_meet`)."""
    kind = inst.box_kind[obj]
    a, b = inst.half_axes[obj, 0], inst.half_axes[obj, 1]
    t = np.radians(poses[:, 2])
    c, s = np.abs(np.cos(t)), np.abs(np.sin(t))
    hx = np.where(kind == 0, a, np.where(kind == 1, np.sqrt((a * c) ** 2 + (b * s) ** 2),
                                         a * c + b * s))
    hy = np.where(kind == 0, a, np.where(kind == 1, np.sqrt((a * s) ** 2 + (b * c) ** 2),
                                         a * s + b * c))
    out = np.column_stack([poses[:, 0] - hx, poses[:, 1] - hy, poses[:, 0] + hx,
                           poses[:, 1] + hy])
    poly = np.flatnonzero(kind == 3)
    if len(poly):
        out[poly] = boxes(inst, obj[poly], poses[poly])
    return out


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
    # Only the objects some pair names (in a large scene a few of thousands).
    near, back = np.unique(fi, return_inverse=True)
    ob = fast_boxes(inst, obj[near], poses[near])
    a, b = cb[inv], ob[back]
    # The boxes meet when every one of these four margins is positive. Numpy's boxes may
    # differ from :func:`boxes` in the last bits: pairs whose least margin is within far more
    # than that of zero are decided again with :func:`boxes` itself, so the answer is its own.
    margin = np.minimum(np.minimum(b[:, 2] + c - a[:, 0], a[:, 2] + c - b[:, 0]),
                        np.minimum(b[:, 3] + c - a[:, 1], a[:, 3] + c - b[:, 1]))
    meet = margin > 0
    tol = 1e-9 * (1.0 + float(np.abs(ob).max()) + float(np.abs(cb).max()) + c)
    close = np.flatnonzero(np.abs(margin) <= tol)
    if len(close):
        ex = boxes(inst, obj[fi[close]], poses[fi[close]])
        ac = a[close]
        meet[close] = ((ac[:, 0] < ex[:, 2] + c) & (ex[:, 0] < ac[:, 2] + c)
                       & (ac[:, 1] < ex[:, 3] + c) & (ex[:, 1] < ac[:, 3] + c))
    return meet


def deep_limit(inst: Instance, k: int, obj: NDArray[np.intp]) -> NDArray[np.float64]:
    """Per other object: centre distances below this conflict for sure (inner discs overlap by
    more than a thousandth of a radius; ``-inf`` when either shape has no inner disc)."""
    row = inst._deep.get(k)
    if row is None:
        rk, rin = inst.inner[k], inst.inner
        lim = rk + rin - 1e-3 * np.minimum(rk, rin)
        row = np.where((rin > 0) & (rk > 0), lim, -np.inf)
        if (len(inst._deep) + 1) * inst.n > CACHE_ENTRIES:
            inst._deep.clear()
        inst._deep[k] = row
    return row[obj]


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
    elif rules.regions is not None:
        ok = rules.in_buffer_box(body.bounds(cand))  # the regions' rule: in _obstacles
    elif inst.round_shape[k]:
        # A circle's box does not turn with it; built by rows (contiguous), read as columns.
        h = float(inst.circle_radius[k])
        x, y = np.ascontiguousarray(cand[:, 0]), np.ascontiguousarray(cand[:, 1])
        box = np.empty((4, len(cand)))
        np.subtract(x, h, out=box[0])
        np.subtract(y, h, out=box[1])
        np.add(x, h, out=box[2])
        np.add(y, h, out=box[3])
        ok = rules.inside(box.T)
    else:
        ok = rules.inside(body.bounds(cand))
    if not ok.any() or not len(obj):
        return _obstacles(inst, k, cand, ok)
    if not inst.round_shape[k] or rules.regions is not None:
        x, y = np.ascontiguousarray(cand[:, 0]), np.ascontiguousarray(cand[:, 1])
    if len(obj) >= GRID_FROM:
        bad, qi, fi, dist = _grid_pairs(inst, k, x, y, ok, obj, poses)
    else:
        bad, qi, fi, dist = _dense_pairs(inst, k, x, y, ok, obj, poses)
    if bad.all():
        return _obstacles(inst, k, cand, ~bad)
    meet = _boxes_meet(inst, k, cand, obj, poses, qi, fi)
    qi, fi, dist = qi[meet], fi[meet], dist[meet]
    if len(qi):
        need = np.unique(qi)
        fp = np.empty(len(cand), dtype=object)
        fp[need] = body.footprints(cand[need])
        # Two rounds: each candidate against its nearest neighbour first (in a crowd that one
        # usually conflicts), then the survivors against the rest.
        order = np.lexsort((dist, qi))
        first = order[np.r_[True, qi[order][1:] != qi[order][:-1]]]
        rest = np.ones(len(qi), dtype=bool)
        rest[first] = False
        for part in (first, None):
            if part is None:
                part = np.flatnonzero(rest & ~bad[qi])
            if not len(part):
                continue
            hit = pair_conflicts(inst, np.full(len(part), k, dtype=np.intp), cand[qi[part]],
                                 fp[qi[part]], obj[fi[part]], poses[fi[part]], geoms[fi[part]])
            bad[qi[part[hit]]] = True
    return _obstacles(inst, k, cand, ~bad)


#: :func:`placeable` finds the objects near its candidates with a grid from this many objects
#: on (:func:`_grid_pairs`); below, with dense distance matrices (:func:`_dense_pairs`).
GRID_FROM = 256


def _dense_pairs(
    inst: Instance, k: int, x: NDArray[np.float64], y: NDArray[np.float64],
    ok: NDArray[np.bool_], obj: NDArray[np.intp], poses: NDArray[np.float64],
) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """For :func:`placeable`: ``bad`` (candidates not ``ok`` or in deep overlap with an
    object) and the pairs ``(candidate, object)`` of the other candidates whose outer discs
    meet, with their squared centre distances; by dense matrices over all objects."""
    c = inst.scene.clearance
    # In a crowd most candidates conflict deeply with some object: one matrix product settles
    # those before any pair is looked at on its own (deep overlaps imply that the outer discs
    # and the boxes meet). Squared distances as |s|^2 + |p|^2 - 2 s.p, with the limit lowered
    # by far more than their rounding error, so a pair called deep here is deep; a deep pair
    # missed by the margin goes to the exact tests, which find its conflict. Objects are
    # rows (``[-2 p, |p|^2 - limit^2] @ [s; 1]``), so "any object" is element-wise.
    cc = x * x
    cc += y * y
    pxy = poses[:, :2]
    pp = np.einsum("ij,ij->i", pxy, pxy)
    deep = deep_limit(inst, k, obj)
    tol = 1e-9 * (float(cc.max()) + float(pp.max()) + 1.0)
    lhs_a = np.empty((len(obj), 3))
    np.multiply(pxy, -2.0, out=lhs_a[:, :2])
    # No deep limit: a huge finite term, not inf (a BLAS kernel's zero padding times inf is a
    # NaN and a RuntimeWarning on the user's screen).
    lhs_a[:, 2] = pp - np.where(deep > 0, deep * deep - tol, -1e300)
    rhs = np.empty((3, len(x)))
    rhs[0], rhs[1], rhs[2] = x, y, 1.0
    np.negative(cc, out=cc)
    # (A pair without a deep limit has 1e300 in its row: never bad.)
    bad: NDArray[np.bool_] = np.asarray((lhs_a @ rhs < cc).any(axis=0))
    bad |= ~ok
    live = np.flatnonzero(~bad)
    if not len(live):
        e = np.zeros(0, dtype=np.intp)
        return bad, e, e, np.zeros(0)
    dx = x[live, None] - poses[None, :, 0]
    dy = y[live, None] - poses[None, :, 1]
    d2l = dx * dx + dy * dy
    reach = inst.radius[k] + inst.radius[obj] + c
    li, fi = np.nonzero(d2l < reach * reach)
    return bad, live[li], fi, d2l[li, fi]


def _grid_pairs(
    inst: Instance, k: int, x: NDArray[np.float64], y: NDArray[np.float64],
    ok: NDArray[np.bool_], obj: NDArray[np.intp], poses: NDArray[np.float64],
) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """:func:`_dense_pairs` for many objects: the objects are binned in square cells as wide
    as the longest reach (``k``'s radius + the largest other radius + the clearance), so every
    object whose outer disc meets a candidate's lies in the 3 x 3 cells around it; only those
    pairs are measured. Deep overlaps are found among them (squared distance below the deep
    limit's square, lowered far beyond rounding). The same ``bad`` candidates and the same
    pairs as the dense matrices, up to deep pairs near the margin, which both leave to the
    exact tests (where they conflict), so :func:`placeable` answers the same."""
    c = inst.scene.clearance
    rk = float(inst.radius[k])
    rad = inst.radius[obj]
    # A little wider than the reach, so that rounding in the cell index never puts an object
    # within reach two cells away.
    cell = (rk + float(rad.max()) + c) * (1.0 + 1e-9) + 1e-9
    e = np.zeros(0, dtype=np.intp)
    q_ok = np.flatnonzero(ok)
    bad = ~ok
    if not len(q_ok) or not cell > 0:
        return bad, e, e, np.zeros(0)
    owner, fi = cell_pairs(x[q_ok], y[q_ok], poses[:, 0], poses[:, 1], cell)
    if not len(owner):
        return bad, e, e, np.zeros(0)
    owner = q_ok[owner]
    dx = x[owner] - poses[fi, 0]
    dy = y[owner] - poses[fi, 1]
    d2 = dx * dx + dy * dy
    reach = rk + rad[fi] + c
    close = d2 < reach * reach
    qi, fi, d2 = owner[close], fi[close], d2[close]
    lim = deep_limit(inst, k, obj)[fi]
    deep = d2 < np.where(lim > 0, lim * lim * (1.0 - 1e-9), -np.inf)
    bad[qi[deep]] = True
    keep = ~bad[qi]
    return bad, qi[keep], fi[keep], d2[keep]


def cell_pairs(qx: NDArray[np.float64], qy: NDArray[np.float64], px: NDArray[np.float64],
               py: NDArray[np.float64], cell: float) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Pairs ``(query, point)`` whose square cells of side ``cell`` (on a common grid) are the
    same or adjacent: every pair closer than ``cell`` along both axes is among them (cells a
    little wider than the distance of interest keep rounding in the index harmless). Sorted
    by query, then by cell; within a cell by point index."""
    e = np.zeros(0, dtype=np.intp)
    if not len(qx) or not len(px):
        return e, e
    x0 = min(float(px.min()), float(qx.min())) - cell
    y0 = min(float(py.min()), float(qy.min())) - cell
    ox = np.floor((px - x0) / cell).astype(np.int64)
    oy = np.floor((py - y0) / cell).astype(np.int64)
    cx = np.floor((qx - x0) / cell).astype(np.int64)
    cy = np.floor((qy - y0) / cell).astype(np.int64)
    rows = int(max(int(oy.max()), int(cy.max()))) + 3
    key = ox * rows + oy
    order = np.argsort(key, kind="stable")
    skey = key[order]
    # The nine neighbour cells of every query, and the points in each (a range of ``order``).
    shift = (np.arange(-1, 2)[:, None] * rows + np.arange(-1, 2)[None, :]).ravel()
    want = (cx * rows + cy)[:, None] + shift[None, :]
    lo = np.searchsorted(skey, want, side="left").ravel()
    hi = np.searchsorted(skey, want, side="right").ravel()
    count = hi - lo
    total = int(count.sum())
    if not total:
        return e, e
    owner = np.repeat(np.repeat(np.arange(len(qx)), 9), count)
    start = np.repeat(lo - (np.cumsum(count) - count), count)
    return owner.astype(np.intp), order[start + np.arange(total)].astype(np.intp)


def _obstacles(inst: Instance, k: int, cand: NDArray[np.float64],
               ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``ok`` with the candidates that conflict with an obstacle cleared."""
    rules = inst.scene.rules
    if (len(rules.obstacles) or rules.regions is not None) and ok.any():
        idx = np.flatnonzero(ok)
        ok[idx] = inst.empty.free_mask(k, cand[idx])
    return ok
