"""How well a perceived scene matches the true one (tests and ``benchmarks/bench_perceive.py``).

Perceived objects are associated with true objects by an optimal assignment on the start
positions (footprint centroids, since a polygon's local origin is a convention); an association
counts as *found* when the start positions are within ``found_tol`` (as a fraction of the
workspace width), and as *matched* when the goal positions are too (the
perception paired the right start and goal). Heading errors are taken modulo the true shape's
symmetry (circles: none counted; rectangles 180 degrees, 90 for squares; ellipses 180, not counted
when the axes differ by less than 10 %; polygons: the perceived polygon's local frame is first
registered to the true one, once per object, and the error is taken modulo the perceived
shape's symmetry). IoU is of the footprints, averaged over both poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy.optimize import linear_sum_assignment, minimize_scalar

from rearrange.geometry import Circle, Ellipse, Polygon, Rectangle, angle_diff
from rearrange.perceive.render import world_outline
from rearrange.scene import Scene, SceneObject


@dataclass(frozen=True)
class Accuracy:
    """Per-scene figures; errors are lists over the matched objects (both poses)."""

    true_objects: int
    found: int
    matched: int
    kind_right: int
    position_errors: tuple[float, ...]  # scene units
    heading_errors: tuple[float, ...]  # degrees, modulo symmetry
    ious: tuple[float, ...]


def _fp(o: SceneObject, which: str) -> shapely.Polygon:
    p = o.start if which == "start" else o.target
    return shapely.Polygon(world_outline(o.shape, p.x, p.y, p.theta))


def _polygon_offset(est: SceneObject, true: SceneObject) -> float:
    """Rotation (degrees) that best turns the perceived local polygon onto the true one."""
    a = shapely.Polygon(world_outline(est.shape, 0, 0, 0))
    b = shapely.Polygon(world_outline(true.shape, 0, 0, 0))
    a = shapely.affinity.translate(a, -a.centroid.x, -a.centroid.y)
    b = shapely.affinity.translate(b, -b.centroid.x, -b.centroid.y)

    def cost(t: float) -> float:
        return float(shapely.affinity.rotate(a, t, origin=(0, 0)).symmetric_difference(b).area)

    grid = np.arange(0, 360, 5.0)
    t0 = float(grid[int(np.argmin([cost(t) for t in grid]))])
    res = minimize_scalar(cost, bounds=(t0 - 5, t0 + 5), method="bounded", options={"xatol": 1e-3})
    return float(res.x)


def _heading_error(est: SceneObject, true: SceneObject, which: str, offset: float) -> float | None:
    sh = true.shape
    te = (est.start if which == "start" else est.target).theta
    tt = (true.start if which == "start" else true.target).theta
    if isinstance(sh, Circle):
        return None
    if isinstance(sh, Polygon):
        # Modulo the perceived footprint's own symmetry: a rectangle fitted to a polygon is the
        # same footprint turned half a turn.
        es = est.shape
        if isinstance(es, Circle):
            return None
        period = 360.0
        if isinstance(es, Rectangle | Ellipse):
            period = 90.0 if isinstance(es, Rectangle) and es.width == es.height else 180.0
        d = abs(angle_diff(te - offset, tt)) % period
        return min(d, period - d)
    if type(est.shape) is not type(sh):
        return None
    assert isinstance(sh, Rectangle | Ellipse)
    w, h = sh.width, sh.height
    if isinstance(sh, Ellipse) and max(w, h) < 1.1 * min(w, h):
        return None
    if w < h:  # compare long axes
        tt += 90.0
    es = est.shape
    assert isinstance(es, Rectangle | Ellipse)
    if es.width < es.height:
        te += 90.0
    period = 90.0 if isinstance(sh, Rectangle) and max(w, h) < 1.02 * min(w, h) else 180.0
    d = (te - tt) % period
    return min(d, period - d)


def accuracy(perceived: Scene, true: Scene, found_tol: float = 0.01) -> Accuracy:
    """Compare a perceived scene with the scene its images were drawn from."""
    est, tru = perceived.objects, true.objects
    width = true.workspace.width
    if not est:
        return Accuracy(len(tru), 0, 0, 0, (), (), ())
    # Positions are footprint centroids: a polygon's local origin is a convention, its centroid
    # is not.
    ce = {w: [_fp(e, w).centroid for e in est] for w in ("start", "goal")}
    ct = {w: [_fp(t, w).centroid for t in tru] for w in ("start", "goal")}
    d = np.array([[a.distance(b) for b in ct["start"]] for a in ce["start"]])
    ie, it = linear_sum_assignment(d)
    found = matched = kind = 0
    pos: list[float] = []
    head: list[float] = []
    ious: list[float] = []
    for i, j in zip(ie.tolist(), it.tolist(), strict=True):
        if d[i, j] > found_tol * width:
            continue
        found += 1
        e, t = est[i], tru[j]
        dg = float(ce["goal"][i].distance(ct["goal"][j]))
        if dg > found_tol * width:
            continue
        matched += 1
        kind += type(e.shape) is type(t.shape)
        pos += [float(d[i, j]), dg]
        offset = _polygon_offset(e, t) if isinstance(t.shape, Polygon) else 0.0
        for which in ("start", "goal"):
            h = _heading_error(e, t, which, offset)
            if h is not None:
                head.append(h)
            a, b = _fp(e, which), _fp(t, which)
            ious.append(float(a.intersection(b).area / a.union(b).area))
    return Accuracy(len(tru), found, matched, kind, tuple(pos), tuple(head), tuple(ious))
