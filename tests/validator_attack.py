"""An independent checker of plans (plain shapely and math, nothing shared with ``rearrange``)
and mutations of valid plans, for ``tests/test_validator_attack.py`` and
``benchmarks/validator_attack.py``.

The reference reads the plan JSON itself and applies the contract's rules (docs/formats.md, "What
makes a plan valid") from scratch, exactly for every shape: polygons (rectangles included) with
shapely; discs analytically (centre distance; the lens area; a disc's area inside a polygon by
Green's theorem over the polygon's edges inside the disc and the circle's arcs inside the
polygon); an ellipse against a polygon by the affine map that sends the ellipse to the unit disc;
an ellipse against a curve by polygons inscribed in and circumscribing the curve (up to 16,384
vertices), decided only when both give the same answer. Where a verdict could flip within
round-off (margins below :data:`ROUND_OFF`, relative) or the brackets disagree, it says
"undecided" and the case is not compared (areas: :data:`AREA_BAND`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

POS_TOL = 1e-3  # contract: position within 1e-3 (each coordinate)
ANGLE_TOL = 1e-3  # degrees, modulo 360
OVERLAP_TOL = 1e-6  # of the smaller area
ROUND_OFF = 1e-9  # margins smaller than this (relative to a tolerance) are too close to call
#: Overlap margins smaller than this fraction of the smaller area (1e-6 of the area tolerance)
#: are too close to call: the round-off of an intersection area is about 1e-14 of the areas.
AREA_BAND = 1e-12
#: Vertices of the polygons bracketing an ellipse against a curve, coarse to fine.
BRACKETS = (256, 2048, 16384)
#: Finest bracket for the distance of two ellipses (GEOS compares every pair of edges).
ELLIPSE_PAIR_DISTANCE_MAX = 2048


@dataclass(frozen=True)
class Verdict:
    """The reference's answer: ``decided`` False means "too close to a threshold to call"."""

    valid: bool
    step: int | None  # 1-based failing step; None when valid or only the final check fails
    reason: str
    decided: bool = True


def _angle_gap(a: float, b: float) -> float:
    d = math.fmod(a - b, 360.0)
    d = abs(d)
    return min(d, 360.0 - d)


def _close(p: dict[str, float], q: dict[str, float]) -> tuple[bool, float]:
    """(within tolerance, smallest margin to the threshold, relative to the tolerance)."""
    dx = abs(p["x"] - q["x"])
    dy = abs(p["y"] - q["y"])
    da = _angle_gap(p.get("theta", 0.0), q.get("theta", 0.0))
    ok = dx <= POS_TOL and dy <= POS_TOL and da <= ANGLE_TOL
    margin = min(abs(dx - POS_TOL) / POS_TOL, abs(dy - POS_TOL) / POS_TOL,
                 abs(da - ANGLE_TOL) / ANGLE_TOL)
    return ok, margin


# ---- shapes ---------------------------------------------------------------------------------
def true_area(shape: dict[str, Any]) -> float:
    """The area of the shape itself (of the curve, for circles and ellipses)."""
    kind = shape["type"]
    if kind == "circle":
        return math.pi * shape["radius"] ** 2
    if kind == "ellipse":
        return math.pi * shape["width"] * shape["height"] / 4
    if kind == "rectangle":
        return float(shape["width"] * shape["height"])
    return float(Polygon(shape["points"]).area)


def _semi_axes(shape: dict[str, Any]) -> tuple[float, float]:
    if shape["type"] == "circle":
        return shape["radius"], shape["radius"]
    return shape["width"] / 2, shape["height"] / 2


def footprint(shape: dict[str, Any], pose: dict[str, float]) -> BaseGeometry:
    """The exact polygon of a rectangle or polygon at the pose."""
    key = (repr(shape), pose["x"], pose["y"], pose.get("theta", 0.0))
    if key not in _MEMO:
        if len(_MEMO) > 100_000:
            _MEMO.clear()
        _MEMO[key] = _footprint(shape, pose)
    return _MEMO[key]


_MEMO: dict[tuple[Any, ...], BaseGeometry] = {}


def _footprint(shape: dict[str, Any], pose: dict[str, float]) -> BaseGeometry:
    x, y, th = pose["x"], pose["y"], math.radians(pose.get("theta", 0.0))
    c, s = math.cos(th), math.sin(th)
    kind = shape["type"]
    if kind == "rectangle":
        w, h = shape["width"] / 2, shape["height"] / 2
        local = [(-w, -h), (w, -h), (w, h), (-w, h)]
    elif kind == "polygon":
        local = [(float(a), float(b)) for a, b in shape["points"]]
    else:
        raise ValueError(f"{kind} has no exact polygon")
    return Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in local])


def curve_ring(shape: dict[str, Any], pose: dict[str, float], m: int, outer: bool
               ) -> np.ndarray:
    """``(m, 2)`` vertices of the polygon inscribed in (``outer``: circumscribing) the circle
    or ellipse at the pose: the inscribed one lies inside the curve, the curve inside the
    circumscribed one (its vertices pushed out by ``1 / cos(pi / m)``)."""
    a, b = _semi_axes(shape)
    t = np.arange(m) * (2 * math.pi / m)
    f = 1.0 / math.cos(math.pi / m) if outer else 1.0
    lx, ly = f * a * np.cos(t), f * b * np.sin(t)
    th = math.radians(pose.get("theta", 0.0))
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([pose["x"] + c * lx - s * ly, pose["y"] + s * lx + c * ly])


def _to_unit_disc(coords: np.ndarray, shape: dict[str, Any], pose: dict[str, float]
                  ) -> np.ndarray:
    """``coords`` in the frame where the ellipse (circle) ``shape`` at ``pose`` is the unit disc."""
    a, b = _semi_axes(shape)
    th = math.radians(pose.get("theta", 0.0))
    c, s = math.cos(th), math.sin(th)
    dx, dy = coords[:, 0] - pose["x"], coords[:, 1] - pose["y"]
    return np.column_stack([(c * dx + s * dy) / a, (-s * dx + c * dy) / b])


def disc_polygon_area(r: float, ring: np.ndarray) -> float:
    """Exact area of the disc of radius ``r`` about the origin inside the simple polygon
    ``ring`` (``(m, 2)``, not closed, either winding), by Green's theorem: the boundary of the
    intersection is made of the polygon's edges inside the disc and of the circle's arcs inside
    the polygon; each piece contributes ``(x dy - y dx) / 2``."""
    p = np.asarray(ring, dtype=float)
    if 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])) < 0:
        p = p[::-1]
    q = np.roll(p, -1, axis=0)
    d = q - p
    qa = np.einsum("ij,ij->i", d, d)
    qb = 2 * np.einsum("ij,ij->i", p, d)
    qc = np.einsum("ij,ij->i", p, p) - r * r
    disc = qb * qb - 4 * qa * qc
    cut = (disc > 0) & (qa > 0)
    root = np.sqrt(np.where(cut, disc, 0.0))
    # The two roots without cancellation: q = -(b + sign(b) root) / 2, t1 t2 = c / a.
    qq = -0.5 * (qb + np.where(qb >= 0, root, -root))
    safe_qq = np.where(qq != 0, qq, 1.0)
    r1 = np.where(qq != 0, qq / np.where(qa > 0, qa, 1.0), 0.0)
    r2 = np.where(qq != 0, qc / safe_qq, 0.0)
    t1, t2 = np.minimum(r1, r2), np.maximum(r1, r2)
    s1, s2 = np.clip(t1, 0.0, 1.0), np.clip(t2, 0.0, 1.0)
    piece = cut & (s1 < s2)
    a1 = p + s1[:, None] * d
    a2 = p + s2[:, None] * d
    total = 0.5 * float(np.sum(np.where(piece, a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0], 0.0)))
    # Where edges cross the circle: entries at t1, exits at t2 (inside the edge).
    cross = np.concatenate([a1[cut & (t1 >= 0) & (t1 <= 1)], a2[cut & (t2 >= 0) & (t2 <= 1)]])
    poly = Polygon(p)
    if len(cross) == 0:
        if np.all(qc <= 0):
            return total  # the polygon lies inside the disc: the edges are the whole boundary
        inside = poly.contains(Point(0.0, 0.0)) and poly.exterior.distance(Point(0, 0)) >= r
        return math.pi * r * r if inside else total
    ang = np.sort(np.arctan2(cross[:, 1], cross[:, 0]))
    nxt = np.append(ang[1:], ang[0] + 2 * math.pi)
    span = nxt - ang
    mid = ang + span / 2
    keep = span > 0
    inside = shapely.contains_xy(poly, r * np.cos(mid[keep]), r * np.sin(mid[keep]))
    total += 0.5 * r * r * float(np.sum(span[keep][inside]))
    return max(total, 0.0)


def lens_area(d: float, r1: float, r2: float) -> float:
    """Exact intersection area of two discs of radii ``r1``, ``r2`` whose centres are ``d``
    apart (the textbook formula by the chord's distances from the centres)."""
    if d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return math.pi * min(r1, r2) ** 2
    x1 = (d * d + r1 * r1 - r2 * r2) / (2 * d)
    x2 = d - x1
    h1 = max(r1 * r1 - x1 * x1, 0.0)
    h2 = max(r2 * r2 - x2 * x2, 0.0)
    return (r1 * r1 * math.acos(max(-1.0, min(1.0, x1 / r1))) - x1 * math.sqrt(h1)
            + r2 * r2 * math.acos(max(-1.0, min(1.0, x2 / r2))) - x2 * math.sqrt(h2))


def _bounds(shape: dict[str, Any], pose: dict[str, float]) -> tuple[float, ...]:
    kind = shape["type"]
    if kind in ("circle", "ellipse"):
        a, b = _semi_axes(shape)
        th = math.radians(pose.get("theta", 0.0))
        c, s = abs(math.cos(th)), abs(math.sin(th))
        hx, hy = math.hypot(a * c, b * s), math.hypot(a * s, b * c)
        return (pose["x"] - hx, pose["y"] - hy, pose["x"] + hx, pose["y"] + hy)
    return tuple(footprint(shape, pose).bounds)


# ---- one pair -------------------------------------------------------------------------------
def _decide_area(lo: float, hi: float, small: float) -> tuple[bool, bool]:
    """(overlap, decided) from bounds ``lo <= area <= hi`` of the intersection."""
    thr = OVERLAP_TOL * small
    band = AREA_BAND * small
    if lo > thr + band:
        return True, True
    if hi < thr - band:
        return False, True
    return hi > thr, False


def _decide_distance(lo: float, hi: float, clearance: float) -> tuple[bool, bool]:
    """(too close, decided) from bounds ``lo <= distance <= hi``."""
    band = ROUND_OFF * max(clearance, 1.0)
    if hi < clearance - band:
        return True, True
    if lo > clearance + band:
        return False, True
    return lo < clearance, False


_RANK = {"rectangle": 0, "polygon": 0, "circle": 1, "ellipse": 2}


def pair_bounds(shape_a: dict[str, Any], pose_a: dict[str, float], shape_b: dict[str, Any],
                pose_b: dict[str, float], clearance: float, m: int) -> tuple[float, float]:
    """Bounds ``(lo, hi)`` of the intersection area (clearance 0) or of the distance: exact
    (``lo == hi``) except for an ellipse against a curve, bracketed by ``m``-gons."""
    if _RANK[shape_a["type"]] > _RANK[shape_b["type"]]:
        shape_a, pose_a, shape_b, pose_b = shape_b, pose_b, shape_a, pose_a
    ka, kb = _RANK[shape_a["type"]], _RANK[shape_b["type"]]
    centre_a = np.array([pose_a["x"], pose_a["y"]])
    centre_b = np.array([pose_b["x"], pose_b["y"]])
    if ka == 0 and kb == 0:
        pa, pb = footprint(shape_a, pose_a), footprint(shape_b, pose_b)
        v = pa.distance(pb) if clearance > 0 else pa.intersection(pb).area
        return v, v
    if ka == 0 and kb == 1:  # polygon, circle
        poly, r = footprint(shape_a, pose_a), shape_b["radius"]
        if clearance > 0:
            v = poly.distance(Point(*centre_b)) - r
        else:
            ring = np.asarray(poly.exterior.coords)[:-1] - centre_b
            v = disc_polygon_area(r, ring)
        return v, v
    if ka == 1 and kb == 1:  # two circles
        d = float(np.hypot(*(centre_a - centre_b)))
        r1, r2 = shape_a["radius"], shape_b["radius"]
        v = d - r1 - r2 if clearance > 0 else lens_area(d, r1, r2)
        return v, v
    ea, eb = _semi_axes(shape_b)  # shape_b is the ellipse
    if ka == 0:  # polygon, ellipse
        poly = footprint(shape_a, pose_a)
        if clearance > 0:
            lo = poly.distance(Polygon(curve_ring(shape_b, pose_b, m, True)))
            hi = poly.distance(Polygon(curve_ring(shape_b, pose_b, m, False)))
            return lo, hi
        ring = _to_unit_disc(np.asarray(poly.exterior.coords)[:-1], shape_b, pose_b)
        v = ea * eb * disc_polygon_area(1.0, ring)
        return v, v
    # An ellipse (shape_b) against a circle or an ellipse (shape_a): shape_a bracketed.
    inner, outer = curve_ring(shape_a, pose_a, m, False), curve_ring(shape_a, pose_a, m, True)
    if clearance > 0:
        if ka == 1:  # circle: exact on its side, distance of its centre to the ellipse's polygons
            c = Point(*centre_a)
            e_in = Polygon(curve_ring(shape_b, pose_b, m, False))
            e_out = Polygon(curve_ring(shape_b, pose_b, m, True))
            r = shape_a["radius"]
            return e_out.distance(c) - r, e_in.distance(c) - r
        e_in = Polygon(curve_ring(shape_b, pose_b, m, False))
        e_out = Polygon(curve_ring(shape_b, pose_b, m, True))
        return Polygon(outer).distance(e_out), Polygon(inner).distance(e_in)
    lo = ea * eb * disc_polygon_area(1.0, _to_unit_disc(inner, shape_b, pose_b))
    hi = ea * eb * disc_polygon_area(1.0, _to_unit_disc(outer, shape_b, pose_b))
    return lo, hi


def _pair(shape_a: dict[str, Any], pose_a: dict[str, float], shape_b: dict[str, Any],
          pose_b: dict[str, float], clearance: float) -> tuple[bool, bool]:
    """(conflict, decided) for the true shapes."""
    ba, bb = _bounds(shape_a, pose_a), _bounds(shape_b, pose_b)
    gap = max(ba[0] - bb[2], bb[0] - ba[2], ba[1] - bb[3], bb[1] - ba[3])
    if gap > clearance * (1 + ROUND_OFF) + ROUND_OFF:
        return False, True  # the bounding boxes are apart
    small = min(true_area(shape_a), true_area(shape_b))
    types = (shape_a["type"], shape_b["type"])
    # Exact pairs need one pass; pairs with an ellipse refine their brackets until decided.
    levels = BRACKETS if "ellipse" in types else BRACKETS[:1]
    if clearance > 0 and types == ("ellipse", "ellipse"):
        levels = tuple(m for m in BRACKETS if m <= ELLIPSE_PAIR_DISTANCE_MAX)
    hit, decided = False, False
    for m in levels:
        lo, hi = pair_bounds(shape_a, pose_a, shape_b, pose_b, clearance, m)
        hit, decided = (_decide_distance(lo, hi, clearance) if clearance > 0
                        else _decide_area(lo, hi, small))
        if decided:
            break
    return hit, decided


def check(plan: dict[str, Any]) -> Verdict:
    """Execute the plan's actions on its scene by the contract's rules."""
    scene = plan["scene"]
    ws = scene["workspace"]
    size = max(1.0, ws["xmax"] - ws["xmin"], ws["ymax"] - ws["ymin"])
    eps = 1e-9 * size
    clearance = float(scene.get("clearance", 0.0))
    shapes = {o["id"]: o["shape"] for o in scene["objects"]}
    poses = {o["id"]: dict(o["start"]) for o in scene["objects"]}
    decided = True
    for k, act in enumerate(plan["actions"], start=1):
        oid = act["object"]
        if oid not in poses:
            return Verdict(False, k, "unknown object")
        ok, margin = _close(poses[oid], act["pick"])
        decided &= margin > ROUND_OFF
        if not ok:
            return Verdict(False, k, "not at its pick pose", decided)
        place = act["place"]
        b = _bounds(shapes[oid], place)
        inside = min(b[0] - ws["xmin"], b[1] - ws["ymin"], ws["xmax"] - b[2], ws["ymax"] - b[3])
        # Round-off of the bounds is about 1e-16 of the coordinates: a margin of 1e-12 of the
        # workspace's size to the slack's edge decides.
        decided &= abs(inside + eps) > 1e-3 * eps
        if inside < -eps:
            return Verdict(False, k, "outside the workspace", decided)
        for other, pose in poses.items():
            if other == oid:
                continue
            hit, sure = _pair(shapes[oid], place, shapes[other], pose, clearance)
            decided &= sure
            if hit:
                return Verdict(False, k, f"collides with {other!r}", decided)
        poses[oid] = dict(place)
    for o in scene["objects"]:
        ok, margin = _close(poses[o["id"]], o["goal"])
        decided &= margin > ROUND_OFF
        if not ok:
            return Verdict(False, None, f"object {o['id']!r} not at its goal", decided)
    return Verdict(True, None, "", decided)


# ---- mutations ------------------------------------------------------------------------------
def _nudge(rng: np.random.Generator) -> float:
    """A displacement just within or just past the tolerance, or a real move."""
    size = float(rng.choice([0.9 * POS_TOL, 0.999 * POS_TOL, 1.001 * POS_TOL, 1.1 * POS_TOL,
                             0.01, 1.0, 20.0, 200.0]))
    return size * float(rng.choice([-1.0, 1.0]))


def _heading(rng: np.random.Generator) -> float:
    return float(rng.choice([360.0001, -360.0001, 360.002, 720.0, -359.9995, 0.0009, 0.0011,
                             180.0, 90.0, 1e-5]))


#: The mutation kinds, drawn uniformly (``touch`` twice: one in six).
MUTATIONS = ("pick", "place", "heading", "drop", "swap", "swap_adjacent", "repeat", "goal_of",
             "edge", "reverse", "touch", "touch")


def mutate(plan: dict[str, Any], rng: np.random.Generator,
           kinds: tuple[str, ...] = MUTATIONS) -> tuple[str, dict[str, Any]]:
    """One mutation of a plan (of one of ``kinds``): its name and the mutated copy."""
    p = copy.deepcopy(plan)
    acts = p["actions"]
    kind = kinds[int(rng.integers(len(kinds)))]
    if not acts:
        return "none", p
    k = int(rng.integers(len(acts)))
    a = acts[k]
    if kind in ("pick", "place"):
        axis = "x" if rng.random() < 0.5 else "y"
        a[kind][axis] = a[kind][axis] + _nudge(rng)
    elif kind == "heading":
        which = "pick" if rng.random() < 0.5 else "place"
        a[which]["theta"] = a[which].get("theta", 0.0) + _heading(rng)
    elif kind == "drop":
        del acts[k]
    elif kind == "swap" and len(acts) > 1:
        j = int(rng.integers(len(acts)))
        acts[k], acts[j] = acts[j], acts[k]
    elif kind == "swap_adjacent" and len(acts) > 1:
        j = min(k + 1, len(acts) - 1) if k + 1 < len(acts) else k - 1
        acts[k], acts[j] = acts[j], acts[k]
    elif kind == "repeat":
        acts.insert(k, copy.deepcopy(a))
    elif kind == "goal_of":
        # Set down on another object's goal (or start) pose: usually a collision.
        objs = p["scene"]["objects"]
        o = objs[int(rng.integers(len(objs)))]
        a["place"] = dict(o["goal"] if rng.random() < 0.5 else o["start"])
    elif kind == "edge":
        # Push the placement against a workspace edge, just inside or just outside.
        ws = p["scene"]["workspace"]
        fp = _bounds(next(o["shape"] for o in p["scene"]["objects"] if o["id"] == a["object"]),
                     a["place"])
        off = float(rng.choice([-1e-6, -1e-9, 0.0, 1e-6, 1e-3]))
        if rng.random() < 0.5:
            a["place"]["x"] += (ws["xmax"] - fp[2]) + off
        else:
            a["place"]["y"] += (ws["ymin"] - fp[1]) - off
    elif kind == "reverse":
        acts.reverse()
    elif kind == "touch":
        touch(p, k, rng)
    return kind, p


#: How far past (> 1) or short of (< 1) the contract's threshold a "touch" mutation pushes: the
#: intersection area in units of 1e-6 of the smaller area, or the distance in clearances.
TOUCH_FACTORS = (0.5, 0.9, 0.99, 0.999, 1.001, 1.01, 1.1, 2.0)


def touch(plan: dict[str, Any], k: int, rng: np.random.Generator) -> None:
    """Move action ``k``'s place pose along the line from a neighbour's centre (one of the
    objects on the plane at that step) until the two footprints overlap by a chosen factor of
    the contract's area tolerance, or are a chosen factor of the clearance apart (bisection on
    the reference's own pair measure); the object's next pick follows the new place."""
    scene = plan["scene"]
    shapes = {o["id"]: o["shape"] for o in scene["objects"]}
    poses = {o["id"]: dict(o["start"]) for o in scene["objects"]}
    for a in plan["actions"][:k]:
        poses[a["object"]] = dict(a["place"])
    act = plan["actions"][k]
    oid = act["object"]
    others = [o for o in poses if o != oid]
    if not others:
        return
    other = others[int(rng.integers(len(others)))]
    clearance = float(scene.get("clearance", 0.0))
    factor = float(rng.choice(TOUCH_FACTORS))
    centre = np.array([poses[other]["x"], poses[other]["y"]])
    ang = float(rng.uniform(0, 2 * math.pi))
    u = np.array([math.cos(ang), math.sin(ang)])
    small = min(true_area(shapes[oid]), true_area(shapes[other]))
    target = factor * (clearance if clearance > 0 else OVERLAP_TOL * small)

    def measure(t: float) -> float:
        pose = {**act["place"], "x": float(centre[0] + t * u[0]),
                "y": float(centre[1] + t * u[1])}
        # 256-gon brackets suffice to aim (the factor need not be exact).
        lo, hi = pair_bounds(shapes[oid], pose, shapes[other], poses[other], clearance, 256)
        return (lo + hi) / 2

    def span(shape: dict[str, Any]) -> float:
        b = _bounds(shape, {"x": 0.0, "y": 0.0, "theta": 0.0})
        return math.hypot(b[2] - b[0], b[3] - b[1])

    near, far = 0.0, span(shapes[oid]) + span(shapes[other]) + 2 * clearance
    # Distance grows and area shrinks with t: bisect for measure(t) = target.
    grows = clearance > 0
    for _ in range(36):
        mid = (near + far) / 2
        v = measure(mid)
        if (v < target) == grows:
            near = mid
        else:
            far = mid
    t = (near + far) / 2
    act["place"] = {**act["place"], "x": float(centre[0] + t * u[0]),
                    "y": float(centre[1] + t * u[1])}
    # The object's next pick follows it (so the plan can stay valid: a buffer place).
    for later in plan["actions"][k + 1:]:
        if later["object"] == oid:
            later["pick"] = dict(act["place"])
            break


_SCENES: dict[str, Any] = {}


def validator_verdict(plan: dict[str, Any]) -> tuple[bool, int | None, str]:
    """``rearrange.validate`` on the plan JSON (the package under test; the scene is parsed once
    per base plan, the actions every time)."""
    import json

    from rearrange import Action, Plan, Scene, validate

    key = json.dumps(plan["scene"], sort_keys=True)
    if key not in _SCENES:
        _SCENES[key] = Scene.from_dict(plan["scene"])
    actions = tuple(Action.model_validate(a) for a in plan["actions"])
    v = validate(Plan(scene=_SCENES[key], actions=actions))
    return v.valid, v.step, v.reason


def base_plans(count: int, seed: int = 0) -> list[dict[str, Any]]:
    """Valid plans (checked by ``rearrange.validate``) of generated rectangle, polygon, circle,
    ellipse and mixed scenes, some with a clearance."""
    from rearrange import plan, validate
    from rearrange.errors import InputError
    from rearrange.generate import generate

    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    k = 0
    while len(out) < count:
        k += 1
        shape = ["rectangle", "polygon", "circle", "ellipse", "mixed"][k % 5]
        clearance = 0.0 if k % 4 else 5.0
        try:
            sc = generate(int(rng.integers(4, 9)), float(rng.uniform(0.15, 0.35)), shape=shape,
                          seed=int(rng.integers(2**31)), clearance=clearance)
        except InputError:
            continue
        res = plan(sc, "greedy", seed=k, time_limit=5.0)
        if res.plan is None or not validate(res.plan).valid:
            continue
        out.append(res.plan.to_dict())
    return out


def shapely_version() -> str:
    """The shapely the reference runs on."""
    return str(shapely.__version__)
