"""Proofs of infeasibility: where each object can ever be, over every plan (docs/reach.md).

Each object is reduced to its inner disc; a family of regions, one per object and each holding
its start, is *closed* when no placement allowed while the others stay in their regions leaves an
object's region, so no plan ever leaves them: a goal outside its closed region proves that no
valid plan exists. :func:`reach` finds the least closed family, :func:`certificate` writes it as
``rearrange-certificate/1``, :func:`check_certificate` verifies one from the scene alone. Every
approximation errs towards larger regions (docs/reach.md, section 1).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.geometry import CURVE_VERTICES
from rearrange.placement import CLEARANCE_EPS, OVERLAP_TOL, POLYGON, POS_TOL, lens_area

if TYPE_CHECKING:
    from rearrange.scene import Scene

#: Name of the certificate format.
CERT_FORMAT = "rearrange-certificate/1"
#: Name of the proof method (in messages and certificates).
METHOD = "reachable regions"
#: Segments per quarter circle of the polygons inscribed in the discs of ``K``.
QUAD_SEGS = 32
#: Sides of the convex polygon that stands for a region's hull in ``K``.
HULL_SIDES = 32
#: Relative margin ``eta`` of the regions (times the workspace's larger side).
REL_MARGIN = 1e-7
#: Relative slack for rounding in the checker (times the workspace's larger side).
REL_ROUND = 1e-10
#: Half-diagonal of the square of positions that count as "at the goal" (contract tolerance).
GOAL_BOX = math.sqrt(2.0) * POS_TOL
#: Scene fields the proof understands; a scene using any other (a problem variant) gets no proof.
_KNOWN_SCENE_FIELDS = {"format", "name", "units", "workspace", "home", "clearance", "obstacles",
                       "objects", "keep_out", "buffers_in_workspace"}
_KNOWN_OBJECT_FIELDS = {"id", "shape", "start", "goal"}


@dataclass(frozen=True, eq=False)
class _Model:
    """The inner-disc model of a scene (docs/reach.md)."""

    n: int
    rho: NDArray[np.float64]
    starts: NDArray[np.float64]
    goals: NDArray[np.float64]
    has_goal: NDArray[np.bool_]
    delta: NDArray[np.float64]
    free: tuple[Any, ...]
    scale: float
    uniform: bool


def supported(scene: Scene) -> str | None:
    """None when the proof applies to ``scene``, else the feature it does not handle."""
    for name in type(scene).model_fields:
        if name in _KNOWN_SCENE_FIELDS:
            continue
        value = getattr(scene, name)
        default = type(scene).model_fields[name].default
        if value != default and value not in (None, (), [], {}):
            return name
    for o in scene.objects:
        if o.goal is None:
            return "goal: null"
        for name in type(o).model_fields:
            if name in _KNOWN_OBJECT_FIELDS:
                continue
            value = getattr(o, name)
            default = type(o).model_fields[name].default
            if value != default and value is not None:
                return name
    return None


#: Object pairs :func:`reach_distances` handles at once (its memory is O(this), besides the
#: ``n x n`` result).
BLOCK_PAIRS = 1 << 20


def reach_distances(rho: NDArray[np.float64], area: NDArray[np.float64],
                    clearance: float, deadline: float = math.inf) -> NDArray[np.float64]:
    """``delta[i, j]``: inner discs of ``i`` and ``j`` with centres closer than this conflict by
    the placement rule (so do the objects, at any headings). Rounded down. Raises
    :class:`_Late` past ``deadline``."""
    n = len(rho)
    out = np.zeros((n, n))
    rows = max(1, BLOCK_PAIRS // max(n, 1))  # rows per block: bounded memory
    for r0 in range(0, n, rows):
        r1 = min(n, r0 + rows)
        mask = np.ones((r1 - r0, n), dtype=bool)
        mask[np.arange(r1 - r0), np.arange(r0, r1)] = False  # not an object with itself
        i, j = np.nonzero(mask)
        i += r0
        a, b = rho[i], rho[j]
        live = (a > 0) & (b > 0)
        i, j, a, b = i[live], j[live], a[live], b[live]
        if clearance > 0:
            out[i, j] = (a + b + clearance - 2 * CLEARANCE_EPS) * (1 - 1e-12)
            continue
        thr = OVERLAP_TOL * np.minimum(area[i], area[j])
        # Each distinct (smaller radius, larger radius, threshold) once: one value per scene
        # of equal objects, about half the pairs otherwise.
        keys, back = np.unique(np.column_stack([np.minimum(a, b), np.maximum(a, b), thr]),
                               axis=0, return_inverse=True)
        out[i, j] = _lens_limits(keys[:, 0], keys[:, 1], keys[:, 2], deadline)[back.reshape(-1)]
    return out


def _lens_limits(a: NDArray[np.float64], b: NDArray[np.float64], thr: NDArray[np.float64],
                 deadline: float = math.inf) -> NDArray[np.float64]:
    """Per element, the largest centre distance below which discs of radii ``a``, ``b``
    overlap by more than ``thr`` (64 bisection steps on the exact lens area), rounded down; 0
    when they never do."""
    lo, hi = np.zeros(len(a)), a + b
    for _ in range(64):
        if time.perf_counter() > deadline:
            raise _Late
        mid = 0.5 * (lo + hi)
        over = lens_area(mid, a, b) > thr
        lo = np.where(over, mid, lo)
        hi = np.where(over, hi, mid)
    return np.where(math.pi * np.minimum(a, b) ** 2 <= thr, 0.0, lo * (1 - 1e-12))


def _obstacle_block(scene: Scene, rho: float, area: float) -> Any:
    """Points where ``i``'s inner disc (radius ``rho``) certainly conflicts with an obstacle."""
    import shapely.affinity

    parts = []
    c = scene.clearance
    obs = scene.rules.obstacles
    for g, a, kind, pose in zip(obs.geom, obs.area, obs.kind, obs.pose, strict=True):
        if kind != POLYGON:
            # The polygon of a curve contains it (circumscribed regular polygon): scaled by
            # cos(pi / m) about the centre it is inscribed, inside the true obstacle.
            f = math.cos(math.pi / CURVE_VERTICES) * (1 - 1e-9)
            g = shapely.affinity.scale(g, f, f, origin=(float(pose[0]), float(pose[1])))
        if c > 0:
            d = rho + c - 2 * CLEARANCE_EPS
            if d > 0:
                parts.append(shapely.buffer(g, d * (1 - 1e-9), quad_segs=QUAD_SEGS))
            continue
        if rho <= 0:
            continue
        # A disc of radius e inside the obstacle and inside i's disc overlaps by pi e^2 > thr.
        thr = OVERLAP_TOL * min(area, float(a))
        e = math.sqrt(2 * thr / math.pi)
        if e >= rho:
            continue
        core = shapely.buffer(g, -2 * e, quad_segs=QUAD_SEGS)
        if core.is_empty:
            continue
        parts.append(shapely.buffer(core, (rho - e) * (1 - 1e-9), quad_segs=QUAD_SEGS))
    return shapely.union_all(parts) if parts else shapely.Polygon()


def _model(scene: Scene, deadline: float = math.inf) -> _Model:
    bodies = scene.bodies
    rho = np.array([b.inner_radius for b in bodies], dtype=float)
    area = np.array([b.area for b in bodies], dtype=float)
    ws = scene.workspace
    e = scene.rules.eps
    free = []
    for i in range(scene.n):
        r = float(rho[i])
        box = shapely.box(ws.xmin + r - e, ws.ymin + r - e, ws.xmax - r + e, ws.ymax - r + e)
        if len(scene.obstacles):
            box = shapely.difference(box, _obstacle_block(scene, r, float(area[i])))
        free.append(box)
    goals = np.array([(o.goal.x, o.goal.y) if o.goal is not None else (np.nan, np.nan)
                      for o in scene.objects], dtype=float).reshape(-1, 2)
    delta = reach_distances(rho, area, scene.clearance, deadline)
    off = delta[~np.eye(scene.n, dtype=bool)]
    uniform = (bool(len(off)) and bool(np.all(off == off[0])) and bool(np.all(rho == rho[0]))
               and bool(np.all(area == area[0])))
    return _Model(scene.n, rho, scene.starts[:, :2].copy(), goals,
                  ~np.isnan(goals[:, 0]), delta, tuple(free),
                  float(max(ws.width, ws.height, 1.0)), uniform)


def _hull_points(region: Any, start: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vertices of a convex polygon with at most :data:`HULL_SIDES` sides that contains
    ``region`` and the start point (its sides are support lines of their convex hull)."""
    pts = np.vstack([np.asarray(shapely.get_coordinates(region), dtype=float).reshape(-1, 2),
                     np.asarray(start, dtype=float).reshape(1, 2)])
    t = np.linspace(0.0, 2 * math.pi, HULL_SIDES, endpoint=False)
    u = np.column_stack([np.cos(t), np.sin(t)])
    h = (pts @ u.T).max(axis=0)
    # Consecutive support lines meet at the vertices: u_m . v = h_m, u_m+1 . v = h_m+1.
    u2, h2 = np.roll(u, -1, axis=0), np.roll(h, -1)
    det = u[:, 0] * u2[:, 1] - u[:, 1] * u2[:, 0]
    vx = (h * u2[:, 1] - h2 * u[:, 1]) / det
    vy = (u[:, 0] * h2 - u2[:, 0] * h) / det
    # Rounding: push the vertices out by a hair so the polygon surely contains the points.
    c = pts.mean(axis=0)
    v = np.column_stack([vx, vy])
    d = v - c
    norm = np.hypot(d[:, 0], d[:, 1])
    v += d / np.where(norm > 0, norm, 1.0)[:, None] * (1e-12 * (1.0 + np.abs(v).max()))
    return np.asarray(v, dtype=float)


def _covered(points: NDArray[np.float64], radius: float) -> Any:
    """A polygon inside the intersection of the open discs of ``radius`` about ``points``.

    The intersection is convex and, when not empty, contains the centre ``c`` of the points'
    smallest enclosing circle; its boundary along the ray from ``c`` at angle ``phi`` is at
    ``min_v t_v(phi)`` (``|c + t u - v| = radius``), and the polygon through such boundary
    points (pulled towards ``c`` by a hair) is inscribed, so it lies inside.
    """
    if radius <= 0 or len(points) == 0:
        return shapely.Polygon()
    mp = shapely.multipoints(points)
    enclosing = float(shapely.minimum_bounding_radius(mp))
    if enclosing >= radius * (1 - 1e-9):
        return shapely.Polygon()
    c = np.asarray(shapely.get_coordinates(shapely.centroid(
        shapely.minimum_bounding_circle(mp))), dtype=float)[0]
    if float(np.hypot(*(points - c).T).max()) >= radius * (1 - 1e-9):
        return shapely.Polygon()
    phi = np.linspace(0.0, 2 * math.pi, 8 * QUAD_SEGS, endpoint=False)
    u = np.column_stack([np.cos(phi), np.sin(phi)])
    w = points - c
    uw = u @ w.T
    t = uw + np.sqrt(np.maximum(uw * uw - (w * w).sum(axis=1)[None, :] + radius * radius, 0.0))
    reach = t.min(axis=1) * (1 - 1e-9)
    ring = c + u * reach[:, None]
    return shapely.Polygon(ring)


class _Late(Exception):
    """The deadline passed inside a round."""


def _closure(model: _Model, regions: Sequence[Any], shrink: float,
             deadline: float = math.inf) -> list[Any]:
    """``G_i = F_i \\ U_j K_j`` for every ``i``, with every ``K`` radius reduced by ``shrink``
    (raises :class:`_Late` past ``deadline``)."""
    hulls = [_hull_points(regions[j], model.starts[j]) for j in range(model.n)]
    if model.n > 1 and model.uniform:
        return _closure_uniform(model, hulls, shrink, deadline)
    cache: dict[tuple[int, float], Any] = {}
    out = []
    for i in range(model.n):
        if time.perf_counter() > deadline:
            raise _Late
        parts = []
        for j in range(model.n):
            d = float(model.delta[i, j]) - shrink
            if j == i or d <= 0:
                continue
            key = (j, d)
            if key not in cache:
                cache[key] = _covered(hulls[j], d)
            if not cache[key].is_empty:
                parts.append(cache[key])
        blocked = shapely.union_all(parts) if parts else shapely.Polygon()
        out.append(shapely.difference(model.free[i], blocked))
    return out


def _closure_uniform(model: _Model, hulls: Sequence[NDArray[np.float64]], shrink: float,
                     deadline: float) -> list[Any]:
    """:func:`_closure` when every object has the same free set ``F`` and every ``delta`` is
    the same (equal discs): ``F \\ U_{j != i} K_j = (F \\ U_all K) U ((F & K_i) \\ U K_j)``
    over the ``K_j`` that meet ``K_i``, so one large union serves every object."""
    d = float(model.delta[0, 1]) - shrink
    ks = np.array([_covered(h, d) for h in hulls], dtype=object)
    free = model.free[0]
    live = [k for k in ks if not k.is_empty]
    base = shapely.difference(free, shapely.union_all(live)) if live else free
    tree = shapely.STRtree(ks)
    out = []
    for i in range(model.n):
        if time.perf_counter() > deadline:
            raise _Late
        if ks[i].is_empty:
            out.append(base)
            continue
        near = [int(j) for j in tree.query(ks[i], predicate="intersects") if int(j) != i]
        own = shapely.intersection(ks[i], free)
        if near:
            own = shapely.difference(own, shapely.union_all(ks[near]))
        out.append(shapely.union(base, own))
    return out


def _goal_inside(model: _Model, regions: Sequence[Any], i: int, margin: float) -> bool:
    """Can ``i``'s point be within the goal tolerance, given region ``i`` grown by ``margin``?"""
    g = model.goals[i]
    reach = GOAL_BOX + margin
    if float(np.hypot(*(g - model.starts[i]))) <= reach:
        return True
    reg = regions[i]
    return not reg.is_empty and float(shapely.distance(reg, shapely.Point(g))) <= reach


@dataclass
class Reach:
    """Closed regions of a scene (docs/reach.md) and what they prove.

    ``regions[i]``: a polygon set that, grown by ``margin`` and with the start point, holds
    every position object ``i``'s reference point takes in any plan; ``unreachable``: indices
    of objects whose goal lies outside (non-empty: the scene is infeasible); ``closed``: the
    family was verified closed (False: the iteration stopped early, e.g. once every goal was
    reachable, and nothing is claimed); ``rounds``: iterations done.
    """

    regions: list[Any]
    margin: float
    closed: bool
    unreachable: list[int] = field(default_factory=list)
    rounds: int = 0

    @property
    def infeasible(self) -> bool:
        """True when the regions prove that no plan exists."""
        return self.closed and bool(self.unreachable)


def reach(scene: Scene, max_rounds: int = 60, stop_when_reachable: bool = True,
          deadline: float = math.inf) -> Reach | None:
    """The least closed family of regions of ``scene``, from below (docs/reach.md).

    Stops early (``closed=False``) once every misplaced object's goal is inside its growing
    region when ``stop_when_reachable`` (no proof can come), and at ``deadline``
    (``time.perf_counter()``). None when the scene uses a feature the proof does not handle
    (:func:`supported`).
    """
    if supported(scene) is not None:
        return None
    try:
        model = _model(scene, deadline)
    except _Late:
        return Reach([shapely.Polygon() for _ in range(scene.n)], 0.0, False)
    eta = REL_MARGIN * model.scale
    misplaced = [i for i in range(model.n)
                 if model.has_goal[i] and bool(scene.misplaced[i])]
    regions: list[Any] = [shapely.Polygon() for _ in range(model.n)]
    rounds = 0
    for rounds in range(1, max_rounds + 1):
        if time.perf_counter() > deadline:
            break
        try:
            grown = _closure(model, regions, 3 * eta, deadline)
        except _Late:
            break
        done = True
        for i in range(model.n):
            if not grown[i].is_empty and not shapely.difference(
                    grown[i], shapely.buffer(regions[i], eta / 2)).is_empty:
                done = False
            regions[i] = shapely.union(regions[i], grown[i])
        if done:
            out = Reach(regions, eta, True, rounds=rounds)
            out.unreachable = [i for i in misplaced if not _goal_inside(model, regions, i, eta)]
            return out
        if stop_when_reachable and all(_goal_inside(model, regions, i, eta) for i in misplaced):
            return Reach(regions, eta, False, rounds=rounds)
        if rounds % 15 == 0:
            # Widening: a slowly converging iteration is pushed past its limit.
            w = eta * 10 ** (rounds // 15 + 2)
            regions = [shapely.intersection(shapely.buffer(regions[i], w), model.free[i])
                       for i in range(model.n)]
    return Reach(regions, eta, False, rounds=rounds)


@dataclass(frozen=True)
class Proof:
    """A proof that ``scene`` has no valid plan: the regions and the message to show."""

    reach: Reach
    message: str


def prove_infeasible(scene: Scene, max_rounds: int = 60, deadline: float = math.inf
                     ) -> Proof | None:
    """A :class:`Proof` that no valid plan of ``scene`` exists, or None when none was found
    (which claims nothing; also at ``deadline``, a ``time.perf_counter()`` value)."""
    res = reach(scene, max_rounds, deadline=deadline)
    if res is None or not res.infeasible:
        return None
    cert = certificate(scene, res)
    check = check_certificate(scene, cert)
    if not check.infeasible:
        return None
    ids = [scene.objects[i].id for i in res.unreachable]
    shown = ", ".join(repr(v) for v in ids[:5]) + (", ..." if len(ids) > 5 else "")
    what = f"object {shown} can never reach its goal" if len(ids) == 1 else \
        f"objects {shown} can never reach their goals"
    return Proof(res, f"proven by {METHOD}: {what} (closed after {res.rounds} rounds)")


# ---- the certificate -----------------------------------------------------------------------------

def _rings(geom: Any) -> list[list[list[list[float]]]]:
    """GeoJSON MultiPolygon coordinates of ``geom`` (its polygons; lines and points dropped)."""
    polys = [g for g in shapely.get_parts(geom)
             if isinstance(g, shapely.Polygon) and not g.is_empty]
    out = []
    for p in polys:
        rings = [p.exterior, *p.interiors]
        out.append([[[float(x), float(y)] for x, y in np.asarray(r.coords)] for r in rings])
    return out


def certificate(scene: Scene, res: Reach) -> dict[str, Any]:
    """``res`` as a ``rearrange-certificate/1`` document (``docs/reach.md``)."""
    return {
        "format": CERT_FORMAT,
        "method": METHOD,
        "scene": scene.to_dict(),
        "margin": res.margin,
        "regions": [{"object": o.id, "polygons": _rings(res.regions[i])}
                    for i, o in enumerate(scene.objects)],
        "unreachable": [scene.objects[i].id for i in res.unreachable],
    }


@dataclass(frozen=True)
class CertificateCheck:
    """Outcome of :func:`check_certificate`: ``closed`` (the regions hold every reachable
    position), ``infeasible`` (and the listed goals lie outside them), and why not."""

    closed: bool
    infeasible: bool
    reason: str


def _region_geometry(polys: Any) -> Any:
    parts = []
    for rings in polys:
        if not rings:
            continue
        parts.append(shapely.Polygon(rings[0], rings[1:]))
    geom = shapely.union_all([shapely.make_valid(p) for p in parts]) if parts else \
        shapely.Polygon()
    return geom


def check_certificate(scene: Scene, cert: dict[str, Any]) -> CertificateCheck:
    """Verify ``cert`` against ``scene`` from first principles (docs/reach.md): the regions,
    grown by the certificate's margin and with each start point, are closed, and every object
    named ``unreachable`` has its goal outside its region. Trusts nothing else in ``cert``."""
    def bad(why: str) -> CertificateCheck:
        return CertificateCheck(False, False, why)

    if not isinstance(cert, dict) or cert.get("format") != CERT_FORMAT:
        return bad(f"not a {CERT_FORMAT} document")
    why = supported(scene)
    if why is not None:
        return bad(f"the scene uses {why!r}, which the proof does not handle")
    margin = cert.get("margin")
    if not isinstance(margin, int | float) or not math.isfinite(margin) or margin < 0:
        return bad("margin: must be a finite number >= 0")
    entries = cert.get("regions")
    if not isinstance(entries, list) or len(entries) != scene.n:
        return bad("regions: one entry per object expected")
    index = scene.index
    regions: list[Any] = [None] * scene.n
    try:
        for e in entries:
            k = index.get(e["object"])
            if k is None or regions[k] is not None:
                return bad(f"regions: unknown or repeated object {e['object']!r}")
            regions[k] = _region_geometry(e["polygons"])
    except (KeyError, TypeError, ValueError, shapely.errors.GEOSException) as exc:
        return bad(f"regions: malformed ({exc})")
    model = _model(scene)
    eta = float(margin)
    slack = REL_ROUND * model.scale
    # K from the regions grown by eta: the farthest point is at most eta farther.
    grown = _closure(model, regions, eta + slack)
    for i in range(scene.n):
        holder = shapely.union(shapely.buffer(regions[i], eta / 2),
                               shapely.buffer(shapely.Point(model.starts[i]), eta / 2))
        if not shapely.difference(grown[i], holder).is_empty:
            return bad(f"object {scene.objects[i].id!r}: its region is not closed")
    named = cert.get("unreachable", [])
    if not isinstance(named, list):
        return bad("unreachable: a list of object ids expected")
    hit = []
    for v in named:
        k = index.get(v) if isinstance(v, int | str) else None
        if k is None or not model.has_goal[k]:
            return CertificateCheck(True, False, f"unreachable: {v!r} is no object with a goal")
        if _goal_inside(model, regions, k, eta + slack):
            return CertificateCheck(True, False, f"object {v!r}: its goal is inside its region")
        hit.append(v)
    if not hit:
        return CertificateCheck(True, False, "closed, but every goal is inside its region")
    return CertificateCheck(True, True, f"infeasible: {len(hit)} goal(s) outside closed regions")
