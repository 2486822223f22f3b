"""Poses, shapes, bodies and the layout queries every planner and the validator use.

A body's polygon is exact for rectangles and polygons; for circles and ellipses it is the
*circumscribed* regular polygon with :data:`CURVE_VERTICES` vertices, which contains the true
curve, so broad-phase tests on polygons never miss a conflict. Every conflict is then decided for
the true shapes by :mod:`rearrange.placement` (the placement rule's one home). Bounds used for the
workspace test are the exact analytic bounds of the true shape.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from rearrange import placement
from rearrange.placement import ANGLE_TOL, OVERLAP_TOL, POS_TOL, Footprints, angle_diff

__all__ = ["ANGLE_TOL", "OVERLAP_TOL", "POS_TOL", "angle_diff"]

#: Vertices of the circumscribed polygon that contains a circle or an ellipse (broad phase).
CURVE_VERTICES = 64
#: Largest magnitude accepted for any coordinate or size; beyond it the input is absurd.
MAX_MAGNITUDE = 1e9

Finite = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Size = Annotated[float, Field(allow_inf_nan=False, gt=0, le=MAX_MAGNITUDE)]

_FROZEN = ConfigDict(frozen=True, extra="forbid")


class Pose(BaseModel):
    """A planar pose: position and counter-clockwise heading ``theta`` in degrees."""

    model_config = _FROZEN
    x: Finite
    y: Finite
    theta: Finite = 0.0

    def same(self, other: Pose) -> bool:
        """True when ``other`` is this pose within the contract's tolerances (angle mod 360)."""
        return placement.same_pose(self.as_tuple(), other.as_tuple())

    def distance(self, other: Pose) -> float:
        """Euclidean distance between the two positions."""
        return math.hypot(self.x - other.x, self.y - other.y)

    def as_tuple(self) -> tuple[float, float, float]:
        """``(x, y, theta)``."""
        return (self.x, self.y, self.theta)


class Rectangle(BaseModel):
    """A rectangle centred on the local origin, ``width`` along local x."""

    model_config = _FROZEN
    type: Literal["rectangle"] = "rectangle"
    width: Size
    height: Size


class Circle(BaseModel):
    """A circle centred on the local origin."""

    model_config = _FROZEN
    type: Literal["circle"] = "circle"
    radius: Size


class Ellipse(BaseModel):
    """An ellipse centred on the local origin with full axes ``width`` (local x) and ``height``."""

    model_config = _FROZEN
    type: Literal["ellipse"] = "ellipse"
    width: Size
    height: Size


class Polygon(BaseModel):
    """A simple polygon in the local frame, either winding."""

    model_config = _FROZEN
    type: Literal["polygon"] = "polygon"
    points: tuple[tuple[Finite, Finite], ...]

    @field_validator("points")
    @classmethod
    def _simple(cls, pts: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        if len(pts) < 3:
            raise ValueError("a polygon needs at least 3 points")
        poly = shapely.Polygon(pts)
        if not poly.is_valid:
            raise ValueError("polygon is not simple (its edges cross or touch)")
        if poly.area <= 0:
            raise ValueError("polygon has no area")
        return pts


Shape = Annotated[Rectangle | Circle | Ellipse | Polygon, Field(discriminator="type")]
SHAPE_TYPES = ("rectangle", "circle", "ellipse", "polygon")


def local_coords(shape: Rectangle | Circle | Ellipse | Polygon) -> NDArray[np.float64]:
    """Outline of ``shape`` in its local frame, counter-clockwise, as an ``(m, 2)`` array
    (for a circle or an ellipse, the circumscribed polygon)."""
    if isinstance(shape, Rectangle):
        w, h = shape.width / 2, shape.height / 2
        return np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=float)
    if isinstance(shape, Circle | Ellipse):
        a, b = (
            (shape.radius, shape.radius)
            if isinstance(shape, Circle)
            else (shape.width / 2, shape.height / 2)
        )
        return placement.curve_coords(a, b, CURVE_VERTICES, outer=True)
    pts = np.asarray(shape.points, dtype=float)
    x, y = pts[:, 0], pts[:, 1]
    signed = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return pts if signed > 0 else pts[::-1].copy()


def shape_area(shape: Rectangle | Circle | Ellipse | Polygon) -> float:
    """True area of the shape (of the curve itself, not of its polygon)."""
    if isinstance(shape, Rectangle):
        return shape.width * shape.height
    if isinstance(shape, Circle):
        return math.pi * shape.radius**2
    if isinstance(shape, Ellipse):
        return math.pi * shape.width * shape.height / 4
    return float(shapely.Polygon(shape.points).area)


def min_dimension(shape: Rectangle | Circle | Ellipse | Polygon) -> float:
    """Smallest extent of the shape (the paper's ``min_dim`` of one object)."""
    if isinstance(shape, Rectangle | Ellipse):
        return min(shape.width, shape.height)
    if isinstance(shape, Circle):
        return 2 * shape.radius
    rect = shapely.minimum_rotated_rectangle(shapely.Polygon(shape.points))
    c = np.asarray(rect.exterior.coords)[:4]
    edges = np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1)
    return float(edges.min())


@dataclass(frozen=True, eq=False)
class Body:
    """Precomputed geometry of one shape: outline, true area, kind and radii for fast bounds."""

    shape: Rectangle | Circle | Ellipse | Polygon
    coords: NDArray[np.float64] = field(init=False)
    area: float = field(init=False)
    radius: float = field(init=False)
    kind: int = field(init=False)
    axes: tuple[float, float] = field(init=False)
    inner_radius: float = field(init=False)

    def __post_init__(self) -> None:
        sh = self.shape
        coords = local_coords(sh)
        object.__setattr__(self, "coords", coords)
        # Curves: the true area; polygons: that of the outline as given (same value, the same
        # rounding as before, so ties between equal-area polygons break as they always did).
        area = shape_area(sh) if isinstance(sh, Circle | Ellipse) else float(
            shapely.Polygon(coords).area)
        object.__setattr__(self, "area", area)
        if isinstance(sh, Circle | Ellipse):
            radius = float(sh.radius if isinstance(sh, Circle)
                           else max(sh.width, sh.height) / 2)
        else:
            radius = float(np.max(np.hypot(coords[:, 0], coords[:, 1])))
        # The true shape's circumradius about the local origin (not its polygon's).
        object.__setattr__(self, "radius", radius)
        if isinstance(sh, Circle):
            kind, axes, inner = placement.CIRCLE, (sh.radius, sh.radius), sh.radius
        elif isinstance(sh, Ellipse):
            a, b = sh.width / 2, sh.height / 2
            kind, axes, inner = placement.ELLIPSE, (a, b), min(a, b)
        else:
            poly = shapely.Polygon(coords)
            origin = shapely.Point(0.0, 0.0)
            inside = poly.contains(origin)
            kind, axes = placement.POLYGON, (0.0, 0.0)
            inner = float(poly.exterior.distance(origin)) if inside else 0.0
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "inner_radius", inner)

    def prints(self, poses: NDArray[np.float64], geoms: NDArray[np.object_] | None = None
               ) -> Footprints:
        """:class:`~rearrange.placement.Footprints` of this body at ``poses`` ``(k, 3)``
        (``geoms``: their polygons, when the caller has them)."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        k = len(poses)
        g = self.footprints(poses) if geoms is None else np.asarray(geoms, dtype=object)
        return Footprints(np.full(k, self.kind, dtype=np.int8), poses,
                          np.tile(np.asarray(self.axes, dtype=float), (k, 1)),
                          np.full(k, self.area), g)

    def outline(self, x: float, y: float, theta: float) -> NDArray[np.float64]:
        """World outline at pose ``(x, y, theta)``."""
        t = math.radians(theta)
        c, s = math.cos(t), math.sin(t)
        p = self.coords
        out = np.empty_like(p)
        out[:, 0] = p[:, 0] * c - p[:, 1] * s + x
        out[:, 1] = p[:, 0] * s + p[:, 1] * c + y
        return out

    def outlines(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """World outlines for ``k`` poses (``(k, 3)`` array): a ``(k, m, 2)`` array."""
        t = np.radians(poses[:, 2])
        c, s = np.cos(t)[:, None], np.sin(t)[:, None]
        px, py = self.coords[None, :, 0], self.coords[None, :, 1]
        out = np.empty((len(poses), len(self.coords), 2))
        out[:, :, 0] = px * c - py * s + poses[:, 0:1]
        out[:, :, 1] = px * s + py * c + poses[:, 1:2]
        return out

    def footprint(self, pose: Pose) -> shapely.Polygon:
        """Footprint polygon at ``pose``."""
        return shapely.polygons(self.outline(pose.x, pose.y, pose.theta))

    def footprints(self, poses: NDArray[np.float64]) -> NDArray[np.object_]:
        """Footprint polygons for ``k`` poses (``(k, 3)`` array)."""
        return shapely.polygons(self.outlines(poses))

    def half_extents(self, thetas: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exact half-extents ``(k, 2)`` of the true shape's bounding box at headings ``thetas``."""
        t = np.radians(np.asarray(thetas, dtype=float))
        c, s = np.abs(np.cos(t)), np.abs(np.sin(t))
        sh = self.shape
        if isinstance(sh, Circle):
            r = np.full_like(t, sh.radius)
            return np.column_stack([r, r])
        if isinstance(sh, Ellipse):
            a, b = sh.width / 2, sh.height / 2
            return np.column_stack(
                [np.sqrt((a * c) ** 2 + (b * s) ** 2), np.sqrt((a * s) ** 2 + (b * c) ** 2)]
            )
        if isinstance(sh, Rectangle):
            a, b = sh.width / 2, sh.height / 2
            return np.column_stack([a * c + b * s, a * s + b * c])
        # Polygons are not centred: the box is taken from the rotated outline (exact).
        raise TypeError("half_extents is defined for centred shapes only")

    def box(self, x: float, y: float, theta: float) -> tuple[float, float, float, float]:
        """Exact axis-aligned bounds (xmin, ymin, xmax, ymax) at one pose (scalar, no numpy)."""
        sh = self.shape
        if isinstance(sh, Polygon):
            b = self.bounds(np.array([[x, y, theta]]))[0]
            return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
        if isinstance(sh, Circle):
            hx = hy = sh.radius
        else:
            t = math.radians(theta)
            c, s = abs(math.cos(t)), abs(math.sin(t))
            a, b2 = sh.width / 2, sh.height / 2
            if isinstance(sh, Ellipse):
                hx = math.sqrt((a * c) ** 2 + (b2 * s) ** 2)
                hy = math.sqrt((a * s) ** 2 + (b2 * c) ** 2)
            else:
                hx, hy = a * c + b2 * s, a * s + b2 * c
        return (x - hx, y - hy, x + hx, y + hy)

    def bounds(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exact axis-aligned bounds ``(k, 4)`` (xmin, ymin, xmax, ymax) of the true shape."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if isinstance(self.shape, Polygon):
            o = self.outlines(poses)
            return np.column_stack(
                [o[:, :, 0].min(1), o[:, :, 1].min(1), o[:, :, 0].max(1), o[:, :, 1].max(1)]
            )
        he = self.half_extents(poses[:, 2])
        return np.column_stack(
            [
                poses[:, 0] - he[:, 0],
                poses[:, 1] - he[:, 1],
                poses[:, 0] + he[:, 0],
                poses[:, 1] + he[:, 1],
            ]
        )


def pose_array(poses: Sequence[Pose]) -> NDArray[np.float64]:
    """``(k, 3)`` array of ``(x, y, theta)``."""
    return np.array([p.as_tuple() for p in poses], dtype=float).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class Regions:
    """Where buffer placements may go (contract, "Optional problem variants"): inside the
    workspace (when ``in_workspace``) or entirely inside one of ``zones``, and never overlapping
    one of ``keep_out`` (overlap by the rule with clearance 0: these are regions, not objects)."""

    zones: Footprints = placement.EMPTY
    keep_out: Footprints = placement.EMPTY
    in_workspace: bool = True


@dataclass(frozen=True, eq=False)
class Rules:
    """The placement rules of one scene: workspace bounds, clearance and fixed obstacles, and
    (``regions``, None for a scene without them) where buffer placements may go."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float
    clearance: float = 0.0
    obstacles: Footprints = placement.EMPTY
    regions: Regions | None = None

    @functools.cached_property
    def eps(self) -> float:
        """Absolute slack for the workspace test: round-off only."""
        return 1e-9 * max(1.0, self.xmax - self.xmin, self.ymax - self.ymin)

    def inside(self, bounds: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which of the ``(k, 4)`` bounds lie inside the workspace."""
        e = self.eps
        b = np.atleast_2d(bounds)
        return (
            (b[:, 0] >= self.xmin - e)
            & (b[:, 1] >= self.ymin - e)
            & (b[:, 2] <= self.xmax + e)
            & (b[:, 3] <= self.ymax + e)
        )

    def buffer_box(self) -> tuple[float, float, float, float]:
        """Bounding box (xmin, ymin, xmax, ymax) of every place a buffer may go: the workspace
        without regions; else the workspace (if buffers may go there) and every zone."""
        r = self.regions
        boxes: list[NDArray[np.float64]] = [] if r is not None and not r.in_workspace else [
            np.array([self.xmin, self.ymin, self.xmax, self.ymax])]
        if r is not None:
            boxes += [np.asarray(shapely.bounds(g), dtype=float) for g in r.zones.geom]
        if not boxes:
            return (self.xmin, self.ymin, self.xmax, self.ymax)
        b = np.asarray(boxes, dtype=float)
        return (float(b[:, 0].min()), float(b[:, 1].min()), float(b[:, 2].max()),
                float(b[:, 3].max()))

    def in_buffer_box(self, bounds: NDArray[np.float64]) -> NDArray[np.bool_]:
        """:meth:`inside` for buffer candidates: which ``(k, 4)`` bounds lie inside
        :meth:`buffer_box` (a prefilter: the regions' own test is :meth:`buffer_allowed`)."""
        if self.regions is None:
            return self.inside(bounds)
        x0, y0, x1, y1 = self.buffer_box()
        e = self.eps
        b = np.atleast_2d(bounds)
        return ((b[:, 0] >= x0 - e) & (b[:, 1] >= y0 - e) & (b[:, 2] <= x1 + e)
                & (b[:, 3] <= y1 + e))

    def buffer_allowed(self, body: Body, poses: NDArray[np.float64],
                       bounds: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        """Which of ``body``'s ``poses`` ``(q, 3)`` are allowed *buffer* placements as far as the
        regions go: inside the workspace (if buffers may go there) or one buffer zone, and clear
        of every keep-out region. Without regions: inside the workspace. (Objects and obstacles
        are the caller's test.)"""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        b = body.bounds(poses) if bounds is None else bounds
        r = self.regions
        if r is None:
            return self.inside(b)
        ok = self.inside(b) if r.in_workspace else np.zeros(len(poses), dtype=bool)
        if len(r.zones) and not ok.all():
            out = np.flatnonzero(~ok)
            ok[out] = placement.contained_in_any(body.prints(poses[out]), r.zones)
        if len(r.keep_out) and ok.any():
            idx = np.flatnonzero(ok)
            qi, _ = placement.conflict_pairs(body.prints(poses[idx]), r.keep_out, 0.0)
            ok[idx[np.unique(qi)]] = False
        return ok

    def buffer_violation(self, body: Body, pose: NDArray[np.float64],
                         box: Sequence[float], geom: shapely.Polygon) -> tuple[str, int] | None:
        """Why a buffer placement of ``body`` at ``pose`` breaks the regions' rule:
        ``("region", -1)`` (outside the workspace and every zone), ``("keep-out", index)``; None
        when it does not (or the scene has no regions and the footprint is in the workspace)."""
        e = self.eps
        inside = (box[0] >= self.xmin - e and box[1] >= self.ymin - e
                  and box[2] <= self.xmax + e and box[3] <= self.ymax + e)
        r = self.regions
        if r is None:
            return None if inside else ("workspace", -1)
        one = body.prints(np.asarray(pose, dtype=float).reshape(1, 3),
                          np.array([geom], dtype=object))
        if not (inside and r.in_workspace) and not (
                len(r.zones) and placement.contained_in_any(one, r.zones)[0]):
            return ("region", -1)
        if len(r.keep_out):
            _, qj = placement.conflict_pairs(one, r.keep_out, 0.0)
            if len(qj):
                return ("keep-out", int(qj.min()))
        return None

    def sample_xy(self, rng: np.random.Generator, count: int, margin: float
                  ) -> NDArray[np.float64]:
        """``count`` uniform positions where buffers may go: the workspace shrunk by ``margin``
        (a footprint's radius, so it can fit), and with regions each buffer zone's bounding box
        (shrunk likewise), each picked in proportion to its area."""
        boxes = []
        r = self.regions
        if r is None or r.in_workspace:
            boxes.append((self.xmin, self.ymin, self.xmax, self.ymax))
        if r is not None:
            boxes += [tuple(shapely.bounds(g)) for g in r.zones.geom]
        if not boxes:
            return np.zeros((0, 2))
        bx = np.asarray(boxes, dtype=float)
        half = np.minimum(margin, np.minimum(bx[:, 2] - bx[:, 0], bx[:, 3] - bx[:, 1]) / 2)
        lo = bx[:, :2] + half[:, None]
        hi = bx[:, 2:] - half[:, None]
        w = np.maximum(bx[:, 2] - bx[:, 0], 0) * np.maximum(bx[:, 3] - bx[:, 1], 0)
        pick = rng.choice(len(bx), size=count, p=w / w.sum()) if len(bx) > 1 else np.zeros(
            count, dtype=np.intp)
        return rng.uniform(lo[pick], hi[pick], size=(count, 2))


def _first_hit(one: Footprints, others: Footprints, clearance: float) -> int:
    """Index of the first of ``others`` that the single footprint ``one`` conflicts with, or -1.

    Vectorised over ``others``: a cheap ``intersects`` (or ``dwithin``) pass on the polygons
    first, then the exact rule only for the footprints that touch. Per-element shapely calls
    each carry a fixed overhead, so nothing here loops in Python.
    """
    geom = one.geom[0]
    if clearance > 0:
        near = np.flatnonzero(shapely.dwithin(geom, others.geom, clearance))
    else:
        near = np.flatnonzero(shapely.intersects(geom, others.geom))
    if len(near) == 0:
        return -1
    bad = placement.conflicts(one.take(np.zeros(len(near), dtype=np.intp)), others.take(near),
                              clearance)
    hits = np.flatnonzero(bad)
    return int(near[hits[0]]) if len(hits) else -1


class Layout:
    """The footprints on the plane at one moment, indexed for fast "is this pose free" queries.

    Slot ``k`` holds object ``k``'s footprint (or nothing while it is lifted). Obstacles are fixed.
    Extra *forbidden* regions (e.g. goal footprints still to be filled) can be added as blockers
    that are not objects. This is mutable and internal: planners copy it; simulate owns one.
    """

    __slots__ = ("_axes", "_bounds", "_geoms", "_kinds", "_present", "areas", "bodies",
                 "goal_sets", "poses", "rules")

    def __init__(self, bodies: Sequence[Body], rules: Rules, poses: NDArray[np.float64],
                 goal_sets: Sequence[NDArray[np.float64]] | None = None,
                 geoms: NDArray[np.object_] | None = None):
        self.bodies = tuple(bodies)
        self.rules = rules
        # Per object the poses whose placement is a goal placement (only read with regions:
        # any other placement is a buffer placement, which the regions restrict).
        self.goal_sets = goal_sets
        n = len(self.bodies)
        self.poses = np.array(poses, dtype=float).reshape(n, 3)
        self.areas = np.array([b.area for b in self.bodies], dtype=float)
        self._kinds = np.array([b.kind for b in self.bodies], dtype=np.int8)
        self._axes = np.array([b.axes for b in self.bodies], dtype=float).reshape(n, 2)
        self._geoms = np.empty(n, dtype=object)
        self._bounds = np.empty((n, 4))
        self._present = np.ones(n, dtype=bool)
        if geoms is not None:
            # The caller's polygons at ``poses`` (e.g. ``Scene.start_footprints``, built in one
            # batch): copied, as :meth:`move` replaces entries.
            self._geoms[:] = geoms
            for k, body in enumerate(self.bodies):
                p = self.poses[k]
                self._bounds[k] = body.box(float(p[0]), float(p[1]), float(p[2]))
            return
        for k, body in enumerate(self.bodies):
            self._set(k, body, self.poses[k])

    def _set(self, k: int, body: Body, pose: NDArray[np.float64]) -> None:
        self._geoms[k] = shapely.polygons(body.outline(pose[0], pose[1], pose[2]))
        self._bounds[k] = body.box(float(pose[0]), float(pose[1]), float(pose[2]))

    def copy(self) -> Layout:
        """An independent copy (geometries are immutable and shared)."""
        new = Layout.__new__(Layout)
        new.bodies, new.rules, new.areas = self.bodies, self.rules, self.areas
        new.goal_sets = self.goal_sets
        new._kinds, new._axes = self._kinds, self._axes
        new.poses = self.poses.copy()
        new._geoms = self._geoms.copy()
        new._bounds = self._bounds.copy()
        new._present = self._present.copy()
        return new

    def is_goal(self, k: int, pose: NDArray[np.float64] | Sequence[float]) -> bool:
        """Is placing object ``k`` at ``pose`` a goal placement (a goal pose of its class)?"""
        if self.goal_sets is None:
            return False
        return any(placement.same_pose(g, pose) for g in self.goal_sets[k])

    def _goal_mask(self, k: int, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        out = np.zeros(len(poses), dtype=bool)
        if self.goal_sets is None:
            return out
        for g in self.goal_sets[k]:
            turn = np.abs((poses[:, 2] - g[2] + 180.0) % 360.0 - 180.0)
            out |= ((np.abs(poses[:, 0] - g[0]) <= POS_TOL)
                    & (np.abs(poses[:, 1] - g[1]) <= POS_TOL) & (turn <= ANGLE_TOL))
        return out

    def geometry(self, k: int) -> shapely.Polygon:
        """Current footprint polygon of object ``k`` (see :mod:`rearrange.geometry`)."""
        return self._geoms[k]

    def prints(self, idx: NDArray[np.intp]) -> Footprints:
        """Current :class:`~rearrange.placement.Footprints` of the objects in slots ``idx``."""
        i = np.asarray(idx, dtype=np.intp)
        return Footprints(self._kinds[i], self.poses[i].reshape(-1, 3),
                          self._axes[i].reshape(-1, 2), self.areas[i], self._geoms[i])

    def move(self, k: int, pose: NDArray[np.float64] | Sequence[float]) -> None:
        """Put object ``k`` at ``pose`` (no check: see :meth:`first_conflict`)."""
        p = np.asarray(pose, dtype=float)
        self.poses[k] = p
        self._set(k, self.bodies[k], p)
        self._present[k] = True

    def lift(self, k: int) -> None:
        """Take object ``k`` off the plane."""
        self._present[k] = False

    def present(self) -> NDArray[np.intp]:
        """Slots of the objects on the plane."""
        return np.flatnonzero(self._present)

    def _candidates(self, box: Sequence[float], ignore: int) -> NDArray[np.intp]:
        c = self.rules.clearance
        b = self._bounds
        hit = (
            self._present
            & (b[:, 0] < box[2] + c)
            & (b[:, 2] > box[0] - c)
            & (b[:, 1] < box[3] + c)
            & (b[:, 3] > box[1] - c)
        )
        if ignore >= 0:
            hit[ignore] = False
        return np.flatnonzero(hit)

    def first_conflict(
        self,
        k: int,
        pose: NDArray[np.float64] | Sequence[float],
        geom: shapely.Polygon | None = None,
    ) -> tuple[str, int] | None:
        """Why object ``k`` cannot be set down at ``pose`` now, or None when it can.

        Returns ``("workspace", -1)``, ``("obstacle", index)`` or ``("object", slot)`` (with
        regions, for a buffer placement: ``("region", -1)`` or ``("keep-out", index)``); the lowest
        index first, so the answer is deterministic. ``geom`` may pass the polygon at ``pose``
        when the caller has it already (e.g. ``Scene.goal_footprints``). This is the hot query of
        every planner: the polygon is built only when some bounding box is hit, and the exact rule
        runs only for footprints whose polygons touch, stopping at the first conflict.
        """
        p = np.asarray(pose, dtype=float)
        body = self.bodies[k]
        box = body.box(float(p[0]), float(p[1]), float(p[2]))
        rules = self.rules
        e = rules.eps
        if rules.regions is not None and not self.is_goal(k, p):
            if geom is None:
                geom = shapely.polygons(body.outline(p[0], p[1], p[2]))
            why = rules.buffer_violation(body, p, box, geom)
            if why is not None:
                return why
        elif (
            box[0] < rules.xmin - e
            or box[1] < rules.ymin - e
            or box[2] > rules.xmax + e
            or box[3] > rules.ymax + e
        ):
            return ("workspace", -1)
        cand = self._candidates(box, k)
        has_obstacles = len(rules.obstacles) > 0
        if not has_obstacles and len(cand) == 0:
            return None
        if geom is None:
            geom = shapely.polygons(body.outline(p[0], p[1], p[2]))
        one = body.prints(p.reshape(1, 3), np.array([geom], dtype=object))
        if has_obstacles:
            j = _first_hit(one, rules.obstacles, rules.clearance)
            if j >= 0:
                return ("obstacle", j)
        if len(cand):
            j = _first_hit(one, self.prints(cand), rules.clearance)
            if j >= 0:
                return ("object", int(cand[j]))
        return None

    def is_free(
        self,
        k: int,
        pose: NDArray[np.float64] | Sequence[float],
        geom: shapely.Polygon | None = None,
    ) -> bool:
        """Can object ``k`` be set down at ``pose`` now? (``geom``: see :meth:`first_conflict`)."""
        return self.first_conflict(k, pose, geom) is None

    def free_mask(
        self,
        k: int,
        poses: NDArray[np.float64],
        blockers: Footprints | None = None,
    ) -> NDArray[np.bool_]:
        """Vectorised :meth:`is_free` for ``k``'s candidate ``poses`` (``(q, 3)``).

        ``blockers`` are extra footprints the placement must also respect (same rule as
        objects), e.g. goal footprints that must stay clear.
        """
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        body = self.bodies[k]
        bounds = body.bounds(poses)
        ok = self.rules.inside(bounds)
        if self.rules.regions is not None:
            goal = self._goal_mask(k, poses)
            ok = np.where(goal, ok, self.rules.buffer_allowed(body, poses, bounds))
        idx = np.flatnonzero(ok)
        if len(idx) == 0:
            return ok
        others = self.present()
        others = others[others != k]
        parts = [self.prints(others), self.rules.obstacles]
        if blockers is not None:
            parts.append(blockers)
        fixed = Footprints.concat(parts)
        if len(fixed) == 0:
            return ok
        cand = body.prints(poses[idx])
        qi, _ = placement.conflict_pairs(cand, fixed, self.rules.clearance)
        ok[idx[np.unique(qi)]] = False
        return ok


def sample_free_poses(
    layout: Layout,
    k: int,
    rng: np.random.Generator,
    count: int = 256,
    thetas: Sequence[float] | None = None,
    blockers: Footprints | None = None,
    center: Sequence[float] | None = None,
    scale: float | None = None,
) -> NDArray[np.float64]:
    """Free poses for object ``k`` in ``layout``, out of ``count`` random candidates.

    Positions are uniform over the workspace (where the footprint fits), or normal around
    ``center`` with standard deviation ``scale`` when both are given. Headings are drawn from
    ``thetas`` (default: the object's current heading). A candidate is kept when it is inside the
    workspace and conflicts with no object on the plane (other than ``k``), no obstacle and none
    of the ``blockers`` (e.g. goal footprints that must stay free). Returns a ``(q, 3)`` array,
    possibly empty, in the order sampled.
    """
    r = layout.rules
    body = layout.bodies[k]
    th = np.asarray(thetas if thetas is not None else [layout.poses[k, 2]], dtype=float)
    t = th[rng.integers(0, len(th), size=count)]
    if center is not None and scale is not None:
        xy = rng.normal(loc=np.asarray(center, dtype=float)[:2], scale=scale, size=(count, 2))
    elif r.regions is not None:
        xy = r.sample_xy(rng, count, body.radius)
    else:
        he = body.radius
        lo = np.array([r.xmin, r.ymin]) + min(he, (r.xmax - r.xmin) / 2, (r.ymax - r.ymin) / 2)
        hi = np.array([r.xmax, r.ymax]) - min(he, (r.xmax - r.xmin) / 2, (r.ymax - r.ymin) / 2)
        # Sample where a footprint of this size can fit at all; the exact test follows.
        xy = rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi), size=(count, 2))
    poses = np.column_stack([xy, t[: len(xy)]])
    return poses[layout.free_mask(k, poses, blockers)]
