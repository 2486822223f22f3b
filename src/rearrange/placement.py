"""The placement rule (contract, "A valid plan", rule 2): when two footprints conflict.

Two footprints *conflict* when their intersection area exceeds :data:`OVERLAP_TOL` of the smaller
true area or, with a positive clearance, when their distance is below the clearance. This module
decides that for the true shapes: polygons (rectangles included) exactly with shapely, discs and
ellipses analytically where a closed form exists (disc-disc lens, disc or ellipse against a
polygon by the exact circle-polygon area after an affine map), and ellipse-curve pairs by
inscribed and circumscribed polygons refined until the answer is decided (undecided after the
finest level counts as a conflict). How and why: ``docs/placement.md``.

It works on :class:`Footprints`, aligned arrays that :class:`rearrange.geometry.Body` builds; it
imports nothing else of the package, so every module can use it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

#: Relative intersection area above which two footprints overlap (contract, "A valid plan").
OVERLAP_TOL = 1e-6
#: Position tolerance of "the object is at this pose" (contract).
POS_TOL = 1e-3
#: Angle tolerance in degrees of "the object is at this pose" (contract).
ANGLE_TOL = 1e-3
#: Absolute slack of the clearance test: round-off only.
CLEARANCE_EPS = 1e-12

#: Footprint kinds: an exact polygon (rectangles, polygons), a disc, an ellipse.
POLYGON, CIRCLE, ELLIPSE = 0, 1, 2
#: Vertices of the polygons that bracket an ellipse, coarse to fine (:func:`conflicts`).
REFINE_VERTICES = (64, 256, 1024, 4096, 16384)
#: From this bracket on, distances are taken between the parts of the polygons near each other
#: (:func:`_near_parts`), found with brackets of ``CLIP_COARSE`` vertices.
CLIP_FROM = 4096
CLIP_COARSE = 256


def angle_diff(a: float, b: float) -> float:
    """Smallest absolute difference between two angles in degrees, in ``[0, 180]``."""
    d = (a - b) % 360.0
    return min(d, 360.0 - d)


def same_pose(a: Sequence[float] | NDArray[np.float64], b: Sequence[float] | NDArray[np.float64]
              ) -> bool:
    """Are poses ``a`` and ``b`` (x, y, theta) the same within the contract's tolerances?"""
    return (abs(float(a[0]) - float(b[0])) <= POS_TOL
            and abs(float(a[1]) - float(b[1])) <= POS_TOL
            and angle_diff(float(a[2]), float(b[2])) <= ANGLE_TOL)


@dataclass(frozen=True, eq=False)
class Footprints:
    """``k`` placed shapes as aligned arrays.

    ``kind`` (:data:`POLYGON`, :data:`CIRCLE`, :data:`ELLIPSE`), ``pose`` ``(k, 3)`` (x, y,
    theta in degrees), ``axes`` ``(k, 2)`` semi-axes of curves (local x, y), ``area`` the true
    area, ``geom`` shapely polygons: the exact footprint of a polygon kind, a polygon
    *containing* a curve (so a broad phase on ``geom`` never misses a conflict).
    """

    kind: NDArray[np.int8]
    pose: NDArray[np.float64]
    axes: NDArray[np.float64]
    area: NDArray[np.float64]
    geom: NDArray[np.object_]

    def __len__(self) -> int:
        return len(self.kind)

    def take(self, idx: NDArray[np.intp] | list[int]) -> Footprints:
        """The footprints at ``idx``."""
        i = np.asarray(idx, dtype=np.intp)
        return Footprints(self.kind[i], self.pose[i].reshape(-1, 3), self.axes[i].reshape(-1, 2),
                          self.area[i], self.geom[i])

    @staticmethod
    def concat(parts: list[Footprints]) -> Footprints:
        """One batch of every footprint of ``parts``, in order."""
        if not parts:
            return EMPTY
        return Footprints(np.concatenate([p.kind for p in parts]),
                          np.concatenate([p.pose for p in parts]).reshape(-1, 3),
                          np.concatenate([p.axes for p in parts]).reshape(-1, 2),
                          np.concatenate([p.area for p in parts]),
                          np.concatenate([p.geom for p in parts]))


EMPTY = Footprints(np.zeros(0, np.int8), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0),
                   np.zeros(0, dtype=object))


def polygons(shape_coords: NDArray[np.float64], pose: NDArray[np.float64]) -> NDArray[np.object_]:
    """Polygons of the local outline ``shape_coords`` ``(m, 2)`` at ``pose`` ``(k, 3)``."""
    t = np.radians(pose[:, 2])
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    px, py = shape_coords[None, :, 0], shape_coords[None, :, 1]
    out = np.empty((len(pose), len(shape_coords), 2))
    out[:, :, 0] = px * c - py * s + pose[:, 0:1]
    out[:, :, 1] = px * s + py * c + pose[:, 1:2]
    return np.asarray(shapely.polygons(out), dtype=object)


def curve_coords(a: float, b: float, m: int, outer: bool) -> NDArray[np.float64]:
    """Local outline of the polygon inscribed in (``outer``: circumscribing) the ellipse with
    semi-axes ``a``, ``b``, ``m`` vertices, counter-clockwise."""
    t = np.linspace(0.0, 2 * math.pi, m, endpoint=False)
    f = 1.0 / math.cos(math.pi / m) if outer else 1.0
    return np.column_stack([f * a * np.cos(t), f * b * np.sin(t)])


def _curve_polys(p: Footprints, m: int, outer: bool) -> NDArray[np.object_]:
    """Polygons bracketing each (curve) footprint of ``p`` with ``m`` vertices."""
    t = np.linspace(0.0, 2 * math.pi, m, endpoint=False)
    f = 1.0 / math.cos(math.pi / m) if outer else 1.0
    lx = f * p.axes[:, 0:1] * np.cos(t)[None, :]
    ly = f * p.axes[:, 1:2] * np.sin(t)[None, :]
    th = np.radians(p.pose[:, 2])[:, None]
    c, s = np.cos(th), np.sin(th)
    out = np.empty((len(p), m, 2))
    out[:, :, 0] = lx * c - ly * s + p.pose[:, 0:1]
    out[:, :, 1] = lx * s + ly * c + p.pose[:, 1:2]
    return np.asarray(shapely.polygons(out), dtype=object)


def _unit_circle_poly_area(cx: NDArray[np.float64], cy: NDArray[np.float64],
                           axes: NDArray[np.float64], theta: NDArray[np.float64],
                           polys: NDArray[np.object_]) -> NDArray[np.float64]:
    """Exact area of ellipse ``i`` (centre, semi-axes, heading) intersected with polygon ``i``.

    The affine map that sends the ellipse to the unit disc sends the polygon to a polygon and
    scales every area by ``1 / (a b)``; the disc-polygon area is the sum over the polygon's edges
    of the disc's intersection with the triangle (centre, edge), each piece a triangle (inside
    the disc) or a sector (outside).
    """
    k = len(polys)
    if k == 0:
        return np.zeros(0)
    xy, which = shapely.get_coordinates(polys, return_index=True)
    # Rings are closed: an edge joins consecutive coordinates of the same polygon.
    same = which[1:] == which[:-1]
    p = xy[:-1][same]
    q = xy[1:][same]
    owner = which[:-1][same]
    t = np.radians(theta)[owner]
    c, s = np.cos(t), np.sin(t)
    ax, ay = axes[owner, 0], axes[owner, 1]

    def to_unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
        dx, dy = v[:, 0] - cx[owner], v[:, 1] - cy[owner]
        return np.column_stack([(dx * c + dy * s) / ax, (-dx * s + dy * c) / ay])

    p, q = to_unit(p), to_unit(q)
    d = q - p
    A = d[:, 0] ** 2 + d[:, 1] ** 2
    B = 2 * (p[:, 0] * d[:, 0] + p[:, 1] * d[:, 1])
    C = p[:, 0] ** 2 + p[:, 1] ** 2 - 1.0
    disc = B * B - 4 * A * C
    ok = (A > 0) & (disc > 0)
    root = np.sqrt(np.where(ok, disc, 0.0))
    safe = np.where(A > 0, A, 1.0)
    s1 = np.clip(np.where(ok, (-B - root) / (2 * safe), 0.0), 0.0, 1.0)
    s2 = np.clip(np.where(ok, (-B + root) / (2 * safe), 0.0), 0.0, 1.0)
    p1 = p + s1[:, None] * d
    p2 = p + s2[:, None] * d

    def cross(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    def angle(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.arctan2(cross(u, v), u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1])

    inside = np.where(ok, 0.5 * cross(p1, p2), 0.0)
    outside = np.where(ok, 0.5 * (angle(p, p1) + angle(p2, q)), 0.5 * angle(p, q))
    contrib = np.where(A > 0, inside + outside, 0.0)
    total = np.bincount(owner, weights=contrib, minlength=k)
    return np.abs(total) * axes[:, 0] * axes[:, 1]


def _segment_term(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``x - sin(x) cos(x)``, without cancellation for small ``x``."""
    small = x < 1e-2
    x2 = x * x
    series = x * x2 * (2.0 / 3.0 - x2 * (2.0 / 15.0 - x2 * (4.0 / 315.0)))
    return np.where(small, series, x - np.sin(x) * np.cos(x))


def lens_area(d: NDArray[np.float64], r1: NDArray[np.float64], r2: NDArray[np.float64]
              ) -> NDArray[np.float64]:
    """Exact intersection area of discs of radii ``r1``, ``r2`` with centres ``d`` apart."""
    d = np.asarray(d, dtype=float)
    out = np.zeros(d.shape)
    full = d <= np.abs(r1 - r2)
    out[full] = math.pi * np.minimum(r1, r2)[full] ** 2
    part = ~full & (d < r1 + r2)
    if part.any():
        dd, a, b = d[part], r1[part], r2[part]
        c1 = np.clip((dd * dd + a * a - b * b) / (2 * dd * a), -1.0, 1.0)
        c2 = np.clip((dd * dd + b * b - a * a) / (2 * dd * b), -1.0, 1.0)
        out[part] = a * a * _segment_term(np.arccos(c1)) + b * b * _segment_term(np.arccos(c2))
    return out


def _polygon_pairs(a: Footprints, b: Footprints, clearance: float, fast: bool
                   ) -> NDArray[np.bool_]:
    if clearance > 0:
        if fast:
            return np.asarray(shapely.dwithin(a.geom, b.geom, clearance), dtype=bool)
        return np.asarray(shapely.distance(a.geom, b.geom) < clearance - CLEARANCE_EPS, dtype=bool)
    if fast:
        # Any overlap of the interiors: refuses at most what the 1e-6 area tolerance allows.
        hit = np.asarray(shapely.intersects(a.geom, b.geom), dtype=bool)
        out = np.zeros(len(a), dtype=bool)
        idx = np.flatnonzero(hit)
        if len(idx):
            out[idx] = shapely.relate_pattern(a.geom[idx], b.geom[idx], "T********")
        return out
    inter = shapely.area(shapely.intersection(a.geom, b.geom))
    return np.asarray(inter > OVERLAP_TOL * np.minimum(a.area, b.area), dtype=bool)


def _circle_pairs(a: Footprints, b: Footprints, clearance: float) -> NDArray[np.bool_]:
    d = np.hypot(a.pose[:, 0] - b.pose[:, 0], a.pose[:, 1] - b.pose[:, 1])
    r1, r2 = a.axes[:, 0], b.axes[:, 0]
    if clearance > 0:
        return np.asarray(d - r1 - r2 < clearance - CLEARANCE_EPS, dtype=bool)
    return np.asarray(lens_area(d, r1, r2) > OVERLAP_TOL * np.minimum(a.area, b.area), dtype=bool)


def _curve_polygon_pairs(curve: Footprints, poly: Footprints, clearance: float,
                         undecided: bool) -> NDArray[np.bool_]:
    """A disc or ellipse ``curve[i]`` against the exact polygon ``poly[i]``."""
    if clearance > 0:
        circ = curve.kind == CIRCLE
        out = np.zeros(len(curve), dtype=bool)
        ci = np.flatnonzero(circ)
        if len(ci):
            centres = shapely.points(curve.pose[ci, :2])
            d = shapely.distance(centres, poly.geom[ci]) - curve.axes[ci, 0]
            out[ci] = d < clearance - CLEARANCE_EPS
        ei = np.flatnonzero(~circ)
        if len(ei):
            out[ei] = _bracketed(curve.take(ei), poly.take(ei), clearance, undecided)
        return out
    area = _unit_circle_poly_area(curve.pose[:, 0], curve.pose[:, 1], curve.axes,
                                  curve.pose[:, 2], poly.geom)
    return np.asarray(area > OVERLAP_TOL * np.minimum(curve.area, poly.area), dtype=bool)


def _bracket_level(a: Footprints, b: Footprints, clearance: float, m: int
                   ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """``(sure conflict, sure free)`` for ellipse ``a[i]`` against a curve or polygon ``b[i]``,
    from polygons of ``m`` vertices inscribed in and circumscribing the curves."""
    b_curve = b.kind != POLYGON
    if clearance > 0:
        a_in, a_out, b_in, b_out = _bracket_polys(a, b, b_curve, m)
        if m >= CLIP_FROM:
            a_in, a_out, b_in, b_out = _near_parts(a, b, b_curve, a_in, a_out, b_in, b_out)
        lo = shapely.distance(a_out, b_out)
        hi = shapely.distance(a_in, b_in)
        lim = clearance - CLEARANCE_EPS
        # A NaN (an empty clipped part) decides nothing: undecided.
        return np.asarray(hi < lim, dtype=bool), np.asarray(lo >= lim, dtype=bool)
    # The ellipse ``a`` is exact (mapped to the unit disc); ``b`` is bracketed when it is a curve.
    thr = OVERLAP_TOL * np.minimum(a.area, b.area)
    lo = np.zeros(len(a))
    hi = np.zeros(len(a))
    pi_ = np.flatnonzero(~b_curve)
    if len(pi_):
        ex = _unit_circle_poly_area(a.pose[pi_, 0], a.pose[pi_, 1], a.axes[pi_], a.pose[pi_, 2],
                                    b.geom[pi_])
        lo[pi_] = hi[pi_] = ex
    ci = np.flatnonzero(b_curve)
    if len(ci):
        sub = b.take(ci)
        args = (a.pose[ci, 0], a.pose[ci, 1], a.axes[ci], a.pose[ci, 2])
        lo[ci] = _unit_circle_poly_area(*args, _curve_polys(sub, m, False))
        hi[ci] = _unit_circle_poly_area(*args, _curve_polys(sub, m, True))
    return lo > thr, hi <= thr


def _bracket_polys(a: Footprints, b: Footprints, b_curve: NDArray[np.bool_], m: int
                   ) -> tuple[NDArray[np.object_], ...]:
    """Polygons of ``m`` vertices inscribed in and circumscribing ellipse ``a[i]`` and curve
    ``b[i]`` (a polygon ``b[i]`` is itself on both sides): ``a_in, a_out, b_in, b_out``."""
    a_in, a_out = _curve_polys(a, m, False), _curve_polys(a, m, True)
    b_in, b_out = b.geom.copy(), b.geom.copy()
    if b_curve.any():
        sub = b.take(np.flatnonzero(b_curve))
        b_in[b_curve] = _curve_polys(sub, m, False)
        b_out[b_curve] = _curve_polys(sub, m, True)
    return a_in, a_out, b_in, b_out


def _near_parts(a: Footprints, b: Footprints, b_curve: NDArray[np.bool_],
                *polys: NDArray[np.object_]) -> tuple[NDArray[np.object_], ...]:
    """The bracket polygons cut to where the closest points can be (GEOS distances of whole
    16,384-gons take seconds).

    ``h``, the distance between coarse inscribed polygons, is at least the true distance ``d``,
    so a closest pair ``(p, q)`` has ``p`` within ``h`` of ``b`` and ``q`` within ``h`` of ``a``:
    ``p`` lies in ``a_out`` cut to the ``h``-buffer of ``b``'s coarse circumscribed polygon, and
    so on. The distance between the cut circumscribed parts is then still at most ``d`` (a
    lower bound: they hold ``p`` and ``q``) and the distance between the cut inscribed parts at
    least ``d`` (an upper bound: they lie inside the shapes).
    """
    a_in, a_out, b_in, b_out = polys
    ca_in, ca_out, cb_in, cb_out = _bracket_polys(a, b, b_curve, CLIP_COARSE)
    h = shapely.distance(ca_in, cb_in) * (1 + 1e-9) + 1e-12
    # Mitred buffers contain the round ones (GEOS's round joins are inscribed arcs).
    near_b = shapely.buffer(cb_out, h, join_style="mitre", mitre_limit=5.0)
    near_a = shapely.buffer(ca_out, h, join_style="mitre", mitre_limit=5.0)
    return (shapely.intersection(a_in, near_b), shapely.intersection(a_out, near_b),
            shapely.intersection(b_in, near_a), shapely.intersection(b_out, near_a))


def _bracketed(a: Footprints, b: Footprints, clearance: float, undecided: bool = True
               ) -> NDArray[np.bool_]:
    """Ellipse ``a[i]`` against ``b[i]``: refine until decided; then ``undecided``."""
    out = np.full(len(a), undecided, dtype=bool)
    todo = np.arange(len(a))
    for m in REFINE_VERTICES:
        if not len(todo):
            break
        sure_hit, sure_free = _bracket_level(a.take(todo), b.take(todo), clearance, m)
        out[todo[sure_free]] = False
        out[todo[sure_hit]] = True
        todo = todo[~(sure_hit | sure_free)]
    return out


def conflicts(a: Footprints, b: Footprints, clearance: float, fast: bool = False,
              undecided: bool = True) -> NDArray[np.bool_]:
    """Element-wise: do ``a[i]`` and ``b[i]`` violate the placement rule?

    Exact for the true shapes (module docstring). ``fast=True`` lets polygon-polygon pairs
    with clearance 0 conflict on any interior overlap, a cheaper test that can only refuse a
    placement the exact rule would allow (for planners, never for the validator or the bounds).
    ``undecided`` is the answer for the ellipse pairs still undecided at the finest bracket
    (within about 1e-9 of the threshold): True refuses them (the validator, planners), False
    lets a lower bound ignore them.
    """
    n = len(a)
    out = np.zeros(n, dtype=bool)
    if n == 0:
        return out
    ka, kb = a.kind, b.kind
    pp = np.flatnonzero((ka == POLYGON) & (kb == POLYGON))
    if len(pp):
        out[pp] = _polygon_pairs(a.take(pp), b.take(pp), clearance, fast)
    cc = np.flatnonzero((ka == CIRCLE) & (kb == CIRCLE))
    if len(cc):
        out[cc] = _circle_pairs(a.take(cc), b.take(cc), clearance)
    # A curve against a polygon, whichever side the curve is on.
    for cur, pol, mask in ((a, b, (ka != POLYGON) & (kb == POLYGON)),
                           (b, a, (ka == POLYGON) & (kb != POLYGON))):
        idx = np.flatnonzero(mask)
        if len(idx):
            out[idx] = _curve_polygon_pairs(cur.take(idx), pol.take(idx), clearance, undecided)
    # An ellipse against a curve: the ellipse side first.
    for ell, oth, mask in ((a, b, (ka == ELLIPSE) & (kb != POLYGON)),
                           (b, a, (ka == CIRCLE) & (kb == ELLIPSE))):
        idx = np.flatnonzero(mask)
        if len(idx):
            out[idx] = _bracketed(ell.take(idx), oth.take(idx), clearance, undecided)
    return out


def near_pairs(a: Footprints, b: Footprints, clearance: float
               ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Broad phase: index pairs ``(i, j)`` whose ``geom`` polygons meet (within ``clearance``);
    every conflicting pair of ``a`` and ``b`` is among them."""
    if len(a) == 0 or len(b) == 0:
        e = np.zeros(0, dtype=np.intp)
        return e, e
    tree = shapely.STRtree(b.geom)
    if clearance > 0:
        qi, qj = tree.query(a.geom, predicate="dwithin", distance=clearance)
    else:
        qi, qj = tree.query(a.geom, predicate="intersects")
    return np.asarray(qi, dtype=np.intp), np.asarray(qj, dtype=np.intp)


def conflict_pairs(a: Footprints, b: Footprints, clearance: float, fast: bool = False,
                   undecided: bool = True) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """All index pairs ``(i, j)`` with ``a[i]`` and ``b[j]`` in conflict (broad + exact;
    ``fast``, ``undecided``: see :func:`conflicts`)."""
    qi, qj = near_pairs(a, b, clearance)
    if len(qi) == 0:
        return qi, qj
    bad = conflicts(a.take(qi), b.take(qj), clearance, fast, undecided)
    return qi[bad], qj[bad]


def _inside_area(a: Footprints, b: Footprints, m: int) -> tuple[NDArray[np.float64],
                                                                  NDArray[np.float64]]:
    """``(lower, upper)`` bounds of the area of ``a[i]`` that lies inside ``b[i]``: exact for
    every pair with a polygon or two discs, bracketed by ``m``-gons for two curves otherwise."""
    k = len(a)
    lo, hi = np.zeros(k), np.zeros(k)
    ka, kb = a.kind, b.kind
    pp = np.flatnonzero((ka == POLYGON) & (kb == POLYGON))
    if len(pp):
        lo[pp] = hi[pp] = shapely.area(shapely.intersection(a.geom[pp], b.geom[pp]))
    cc = np.flatnonzero((ka == CIRCLE) & (kb == CIRCLE))
    if len(cc):
        d = np.hypot(a.pose[cc, 0] - b.pose[cc, 0], a.pose[cc, 1] - b.pose[cc, 1])
        lo[cc] = hi[cc] = lens_area(d, a.axes[cc, 0], b.axes[cc, 0])
    for cur, pol, mask in ((a, b, (ka != POLYGON) & (kb == POLYGON)),
                           (b, a, (ka == POLYGON) & (kb != POLYGON))):
        idx = np.flatnonzero(mask)
        if len(idx):
            c = cur.take(idx)
            lo[idx] = hi[idx] = _unit_circle_poly_area(c.pose[:, 0], c.pose[:, 1], c.axes,
                                                       c.pose[:, 2], pol.geom[idx])
    ee = np.flatnonzero((ka != POLYGON) & (kb != POLYGON) & ~((ka == CIRCLE) & (kb == CIRCLE)))
    if len(ee):
        # ``b`` exact (mapped to the unit disc), ``a`` between its inscribed and circumscribed
        # m-gons: the inscribed one lies inside ``a``, ``a`` inside the circumscribed one.
        sa, sb = a.take(ee), b.take(ee)
        args = (sb.pose[:, 0], sb.pose[:, 1], sb.axes, sb.pose[:, 2])
        lo[ee] = _unit_circle_poly_area(*args, _curve_polys(sa, m, False))
        hi[ee] = np.minimum(_unit_circle_poly_area(*args, _curve_polys(sa, m, True)), sa.area)
    return lo, hi


def contained(a: Footprints, b: Footprints) -> NDArray[np.bool_]:
    """Element-wise: does ``a[i]`` lie entirely inside ``b[i]``? (a buffer zone, contract
    "Optional problem variants"). *Entirely* with the rule's tolerance: the part of ``a[i]``
    outside ``b[i]`` has an area of at most :data:`OVERLAP_TOL` of ``a[i]``'s true area. Exact
    like :func:`conflicts`; a pair of curves still undecided at the finest bracket is not
    contained (a placement is refused, never wrongly allowed)."""
    n = len(a)
    out = np.zeros(n, dtype=bool)
    todo = np.arange(n)
    for m in REFINE_VERTICES:
        if not len(todo):
            break
        sa, sb = a.take(todo), b.take(todo)
        lo, hi = _inside_area(sa, sb, m)
        thr = sa.area * (1.0 - OVERLAP_TOL)
        yes, no = lo >= thr, hi < thr
        out[todo[yes]] = True
        todo = todo[~(yes | no)]
    return out


def contained_in_any(a: Footprints, regions: Footprints) -> NDArray[np.bool_]:
    """Per footprint of ``a``: does it lie entirely inside at least one of ``regions``?"""
    out = np.zeros(len(a), dtype=bool)
    if len(a) == 0 or len(regions) == 0:
        return out
    # ``geom`` contains each true shape, so a contained footprint's polygon meets its region's.
    qi, qj = shapely.STRtree(regions.geom).query(a.geom, predicate="intersects")
    if len(qi):
        ok = contained(a.take(qi), regions.take(qj))
        out[np.unique(qi[ok])] = True
    return out
