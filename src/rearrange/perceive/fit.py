"""Footprints fitted to outlines: one shape for both views of an object, a pose in each.

Every candidate (circle, ellipse, rectangle, polygon) is fitted jointly to the object's outline in
the start and in the goal image: the sizes are shared, the poses are per view, and the residual is
the distance of each outline point from the shape's boundary (robust loss, so rounded corners of
a blurred image do not pull the fit). The simplest candidate whose error is close to the
polygon's is chosen (circle, then ellipse, then rectangle, then polygon).

Heading conventions (symmetric shapes get the heading closest to 0 among equivalent ones):
circle 0; rectangle and ellipse: ``width`` is the longer side or axis and ``theta`` lies in
(-90, 90]; a square (sides within 2 %) has ``width == height`` and ``theta`` in (-45, 45];
polygon: the local frame is the centroid and the principal axes of the start outline, its start
heading in (-90, 90], its goal heading whatever turns that polygon onto the goal outline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.optimize import least_squares

from rearrange.perceive.segment import principal_angle, region_moments

Points = NDArray[np.float64]
KINDS = ("circle", "ellipse", "rectangle", "polygon")


@dataclass(frozen=True)
class Fit:
    """One shape and its pose in each view (``(x, y, theta_degrees)``), with its error."""

    kind: str
    shape: dict[str, Any]
    poses: tuple[tuple[float, float, float], tuple[float, float, float]]
    error: float  # RMS distance of the outline points from the shape (worst 10 % left out)


def _local(p: Points, x: float, y: float, t: float) -> tuple[Points, Points]:
    c, s = math.cos(t), math.sin(t)
    dx, dy = p[:, 0] - x, p[:, 1] - y
    return dx * c + dy * s, -dx * s + dy * c


def _rect_dist(u: Points, v: Points, hw: float, hh: float) -> Points:
    qx, qy = np.abs(u) - hw, np.abs(v) - hh
    outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
    inside = np.minimum(np.maximum(qx, qy), 0)
    return outside + inside


def _ellipse_dist(u: Points, v: Points, a: float, b: float) -> Points:
    rho = np.sqrt((u / a) ** 2 + (v / b) ** 2) + 1e-12
    grad = np.sqrt((u / a**2) ** 2 + (v / b**2) ** 2) / rho + 1e-12
    return (rho - 1.0) / grad


def _sample(p: Points, n: int = 240) -> Points:
    """At most ``n`` outline points, evenly spread along the outline."""
    if len(p) <= n:
        return p
    seg = np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    want = np.linspace(0, s[-1] + seg[-1], n, endpoint=False)
    idx = np.searchsorted(s, want, side="right") - 1
    return p[np.clip(idx, 0, len(p) - 1)]


def _joint(
    views: tuple[Points, Points],
    size0: list[float],
    poses0: list[tuple[float, float, float]],
    dist: Callable[[Points, Points, NDArray[np.float64]], Points],
    scale: float,
) -> tuple[NDArray[np.float64], float]:
    k = len(size0)

    def resid(q: NDArray[np.float64]) -> NDArray[np.float64]:
        out = []
        for j, p in enumerate(views):
            x, y, t = q[k + 3 * j : k + 3 * j + 3]
            u, v = _local(p, x, y, t)
            out.append(dist(u, v, q[:k]))
        return np.concatenate(out)

    q0 = np.array(size0 + [c for pose in poses0 for c in pose], dtype=float)
    lo = np.full(len(q0), -np.inf)
    lo[:k] = 1e-6 * scale
    res = least_squares(
        resid, q0, bounds=(lo, np.inf), loss="soft_l1", f_scale=scale, x_scale="jac", max_nfev=200
    )
    return res.x, trimmed_rms(resid(res.x))


def trimmed_rms(r: Points) -> float:
    """RMS of the residuals without the worst 10 % (spurs where objects touch)."""
    r2 = np.sort(np.asarray(r) ** 2)
    keep = max(1, math.ceil(0.9 * len(r2)))
    return float(np.sqrt(np.mean(r2[:keep])))


def _norm180(t: float) -> float:
    """Angle in degrees reduced to (-90, 90]."""
    t = (t + 90.0) % 180.0 - 90.0
    return 90.0 if t == -90.0 else t


def _norm90(t: float) -> float:
    t = (t + 45.0) % 90.0 - 45.0
    return 45.0 if t == -45.0 else t


def _norm360(t: float) -> float:
    t = (t + 180.0) % 360.0 - 180.0
    return 180.0 if t == -180.0 else t


def fit_circle(views: tuple[Points, Points], px: float) -> Fit:
    """Joint circle fit (the radius shared)."""
    init = []
    rs = []
    for p in views:
        a, cx, cy, _ = region_moments(p)
        init.append((cx, cy, 0.0))
        rs.append(math.sqrt(a / math.pi))

    def dist(u: Points, v: Points, q: NDArray[np.float64]) -> Points:
        return np.hypot(u, v) - q[0]

    q, err = _joint(views, [float(np.mean(rs))], init, dist, px)
    r = float(q[0])
    poses = ((float(q[1]), float(q[2]), 0.0), (float(q[4]), float(q[5]), 0.0))
    return Fit("circle", {"type": "circle", "radius": r}, poses, err)


def _axes_init(p: Points) -> tuple[float, float, float, float, float]:
    _, cx, cy, cov = region_moments(p)
    ev = np.linalg.eigvalsh(cov)
    return (
        cx,
        cy,
        principal_angle(cov),
        float(math.sqrt(max(ev[1], 1e-12))),
        float(math.sqrt(max(ev[0], 1e-12))),
    )


def fit_ellipse(views: tuple[Points, Points], px: float) -> Fit:
    """Joint ellipse fit (axes shared), initialised from second moments."""
    init, sizes = [], []
    for p in views:
        cx, cy, t, s1, s2 = _axes_init(p)
        init.append((cx, cy, t))
        sizes.append((2 * s1, 2 * s2))  # semi-axes of an ellipse are 2 sqrt(eigenvalue)
    a0, b0 = np.mean(sizes, axis=0)

    def dist(u: Points, v: Points, q: NDArray[np.float64]) -> Points:
        return _ellipse_dist(u, v, q[0], q[1])

    q, err = _joint(views, [float(a0), float(b0)], init, dist, px)
    return _oriented("ellipse", q, err)


def fit_rectangle(views: tuple[Points, Points], px: float) -> Fit:
    """Joint rectangle fit (sides shared), initialised from the minimum-area rectangle."""
    init, sizes = [], []
    for p in views:
        mrr = shapely.minimum_rotated_rectangle(shapely.Polygon(p))
        c = np.asarray(mrr.exterior.coords)[:4]
        e1, e2 = c[1] - c[0], c[2] - c[1]
        cen = c.mean(axis=0)
        init.append((float(cen[0]), float(cen[1]), math.atan2(e1[1], e1[0])))
        sizes.append((float(np.linalg.norm(e1)) / 2, float(np.linalg.norm(e2)) / 2))
    # The two views' minimum rectangles may list their sides in either order; when the sides
    # are close, noise decides that order, so both pairings are fitted and the better kept.
    if (sizes[1][0] > sizes[1][1]) != (sizes[0][0] > sizes[0][1]):
        sizes[1], init[1] = _turned(sizes[1], init[1])
    tries = [(sizes, init)]
    if max(sizes[0]) < 1.15 * min(sizes[0]) or max(sizes[1]) < 1.15 * min(sizes[1]):
        s1, i1 = _turned(sizes[1], init[1])
        tries.append(([sizes[0], s1], [init[0], i1]))

    def dist(u: Points, v: Points, q: NDArray[np.float64]) -> Points:
        return _rect_dist(u, v, q[0], q[1])

    best: tuple[NDArray[np.float64], float] | None = None
    for sz, ini in tries:
        hw0, hh0 = np.mean(sz, axis=0)
        q, err = _joint(views, [float(hw0), float(hh0)], ini, dist, px)
        if best is None or err < best[1]:
            best = (q, err)
    assert best is not None
    q, err = best
    return _oriented("rectangle", q, err)


def _turned(
    size: tuple[float, float], pose: tuple[float, float, float]
) -> tuple[tuple[float, float], tuple[float, float, float]]:
    """The same rectangle described with its sides swapped (turned a quarter)."""
    return (size[1], size[0]), (pose[0], pose[1], pose[2] + math.pi / 2)


def _oriented(kind: str, q: NDArray[np.float64], err: float) -> Fit:
    """Shape with ``width >= height`` and headings by the symmetric-shape convention."""
    a, b = float(q[0]), float(q[1])
    turn = 0.0
    if b > a:
        a, b, turn = b, a, 90.0
    thetas = [math.degrees(q[4]) + turn, math.degrees(q[7]) + turn]
    square = kind == "rectangle" and (a - b) <= 0.02 * a
    if square:
        a = b = (a + b) / 2
        thetas = [_norm90(t) for t in thetas]
    else:
        thetas = [_norm180(t) for t in thetas]
    shape = {"type": kind, "width": 2 * a, "height": 2 * b}
    poses = (
        (float(q[2]), float(q[3]), thetas[0]),
        (float(q[5]), float(q[6]), thetas[1]),
    )
    return Fit(kind, shape, poses, err)


def fit_polygon(views: tuple[Points, Points], px: float, tolerance: float) -> Fit:
    """The start outline simplified (``tolerance``), in its principal frame; posed in the goal."""
    p0 = views[0]
    _, cx, cy, cov = region_moments(p0)
    t0 = principal_angle(cov)
    u, v = _local(p0, cx, cy, t0)
    poly = shapely.Polygon(np.column_stack([u, v])).buffer(0)
    if isinstance(poly, shapely.MultiPolygon):
        poly = max(poly.geoms, key=lambda g: g.area)
    simple = poly.simplify(tolerance, preserve_topology=True)
    if not simple.is_valid or simple.area <= 0 or len(simple.exterior.coords) < 4:
        simple = poly
    # Recentre on the simplified polygon's centroid so the pose is its centroid.
    cen = np.asarray(simple.centroid.coords)[0]
    local = np.asarray(simple.exterior.coords)[:-1] - cen
    c, s = math.cos(t0), math.sin(t0)
    start = (cx + cen[0] * c - cen[1] * s, cy + cen[0] * s + cen[1] * c, t0)
    a_pts, b_pts = local, np.roll(local, -1, axis=0)
    edge = b_pts - a_pts
    elen2 = np.maximum(np.sum(edge**2, axis=1), 1e-18)

    def resid_view(p: Points, q: NDArray[np.float64]) -> Points:
        uu, vv = _local(p, q[0], q[1], q[2])
        # Distance from each point to the nearest edge (points x edges, vectorised).
        du = uu[:, None] - a_pts[None, :, 0]
        dv = vv[:, None] - a_pts[None, :, 1]
        t = np.clip((du * edge[None, :, 0] + dv * edge[None, :, 1]) / elen2[None, :], 0.0, 1.0)
        ex = du - t * edge[None, :, 0]
        ey = dv - t * edge[None, :, 1]
        return np.sqrt(np.min(ex * ex + ey * ey, axis=1))

    err_start = resid_view(p0, np.asarray(start))
    p1 = views[1]
    _, gx, gy, gcov = region_moments(p1)
    ev = np.linalg.eigvalsh(gcov)
    g0 = principal_angle(gcov)
    # Coarse search of the heading about the goal centroid, then a local refinement of the best.
    grid = [g0, g0 + math.pi]
    if ev[1] < 1.3 * ev[0]:  # nearly isotropic: the axis says little, look all around
        grid = [g0 + k * math.pi / 36 for k in range(72)]
    coarse = sorted(grid, key=lambda t: float(np.mean(resid_view(p1, np.array([gx, gy, t])) ** 2)))
    best: tuple[float, NDArray[np.float64]] | None = None
    for t in coarse[:2]:
        res = least_squares(
            lambda q: resid_view(p1, q),
            np.array([gx, gy, t]),
            loss="soft_l1",
            f_scale=px,
            x_scale=np.array([px, px, 0.01]),
            max_nfev=60,
        )
        cost = float(np.mean(resid_view(p1, res.x) ** 2))
        if best is None or cost < best[0]:
            best = (cost, res.x)
    assert best is not None
    goal = best[1]
    err = trimmed_rms(np.concatenate([err_start, resid_view(p1, best[1])]))
    shape = {"type": "polygon", "points": [[float(a), float(b)] for a, b in local]}
    poses = (
        (float(start[0]), float(start[1]), _norm180(math.degrees(start[2]))),
        (float(goal[0]), float(goal[1]), _norm360(math.degrees(goal[2]))),
    )
    return Fit("polygon", shape, poses, err)


def fit_object(views: tuple[Points, Points], px: float) -> Fit:
    """The simplest footprint whose error is near the polygon's, for one object in both views.

    ``views`` are the outlines (scene units) in the start and goal image; ``px`` is the size of a
    pixel in scene units (it scales the robust loss and the tolerances).
    """
    views = (_sample(views[0]), _sample(views[1]))
    poly = fit_polygon(views, px, tolerance=0.7 * px)
    budget = max(1.25 * poly.error, poly.error + 0.35 * px)
    for fitter in (fit_circle, fit_ellipse, fit_rectangle):
        f = fitter(views, px)
        if f.error <= budget:
            return f
    return poly
