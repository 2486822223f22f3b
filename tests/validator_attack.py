"""An independent checker of plans (plain shapely, nothing shared with ``rearrange``) and
mutations of valid plans, for ``tests/test_validator_attack.py`` and
``benchmarks/validator_attack.py``.

The reference reads the plan JSON itself and applies the contract's rules (docs/formats.md, "What
makes a plan valid") from scratch. Where its verdict could flip within round-off, or for circles
within the package's polygon approximation (64-gon, 0.12 % of the radius), it says "undecided"
and the case is not compared.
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
CIRCLE_ERROR = 0.0013  # the package's inscribed 64-gon lies within 0.12 % of r of the curve
ROUND_OFF = 1e-7  # margins smaller than this (relative) are too close to call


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
    """(within tolerance, smallest margin to the threshold)."""
    dx = abs(p["x"] - q["x"])
    dy = abs(p["y"] - q["y"])
    da = _angle_gap(p.get("theta", 0.0), q.get("theta", 0.0))
    ok = dx <= POS_TOL and dy <= POS_TOL and da <= ANGLE_TOL
    margin = min(abs(dx - POS_TOL), abs(dy - POS_TOL), abs(da - ANGLE_TOL))
    return ok, margin


def footprint(shape: dict[str, Any], pose: dict[str, float], scale: float = 1.0) -> BaseGeometry:
    """The shape at the pose; circles as 256-gons scaled by ``scale`` (for inner/outer)."""
    key = (repr(shape), pose["x"], pose["y"], pose.get("theta", 0.0), scale)
    if key not in _MEMO:
        if len(_MEMO) > 100_000:
            _MEMO.clear()
        _MEMO[key] = _footprint(shape, pose, scale)
    return _MEMO[key]


_MEMO: dict[tuple[Any, ...], BaseGeometry] = {}


def _footprint(shape: dict[str, Any], pose: dict[str, float], scale: float) -> BaseGeometry:
    x, y, th = pose["x"], pose["y"], math.radians(pose.get("theta", 0.0))
    c, s = math.cos(th), math.sin(th)
    kind = shape["type"]
    if kind == "circle":
        return Point(x, y).buffer(shape["radius"] * scale, quad_segs=64)
    if kind == "rectangle":
        w, h = shape["width"] / 2, shape["height"] / 2
        local = [(-w, -h), (w, -h), (w, h), (-w, h)]
    elif kind == "polygon":
        local = [(float(a), float(b)) for a, b in shape["points"]]
    else:
        raise ValueError(f"the reference does not handle {kind}")
    return Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in local])


def _bounds(shape: dict[str, Any], pose: dict[str, float]) -> tuple[float, ...]:
    if shape["type"] == "circle":
        r = shape["radius"]
        return (pose["x"] - r, pose["y"] - r, pose["x"] + r, pose["y"] + r)
    return tuple(footprint(shape, pose).bounds)


def _collides(a: BaseGeometry, b: BaseGeometry, clearance: float) -> tuple[bool, float]:
    """(collision, relative margin to the threshold)."""
    if clearance > 0:
        d = a.distance(b)
        return d < clearance, abs(d - clearance) / max(clearance, 1.0)
    small = min(a.area, b.area)
    inter = a.intersection(b).area
    return inter > OVERLAP_TOL * small, abs(inter - OVERLAP_TOL * small) / small


def _pair(shape_a: dict[str, Any], pose_a: dict[str, float], shape_b: dict[str, Any],
          pose_b: dict[str, float], clearance: float) -> tuple[bool, bool]:
    """(collision, decided). Circles: decided when the verdict is the same for the shape shrunk
    by the package's approximation error and for a polygon around the true circle."""
    circles = "circle" in (shape_a["type"], shape_b["type"])
    if not circles:
        hit, margin = _collides(footprint(shape_a, pose_a), footprint(shape_b, pose_b), clearance)
        return hit, margin > ROUND_OFF
    outer = 1.0 / math.cos(math.pi / 256)  # the 256-gon scaled to contain the true circle
    lo, m1 = _collides(footprint(shape_a, pose_a, 1 - CIRCLE_ERROR),
                       footprint(shape_b, pose_b, 1 - CIRCLE_ERROR), clearance)
    hi, m2 = _collides(footprint(shape_a, pose_a, outer), footprint(shape_b, pose_b, outer),
                       clearance)
    return hi, lo == hi and min(m1, m2) > ROUND_OFF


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
        decided &= abs(inside + eps) > ROUND_OFF * size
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


def mutate(plan: dict[str, Any], rng: np.random.Generator) -> tuple[str, dict[str, Any]]:
    """One mutation of a plan: its name and the mutated copy."""
    p = copy.deepcopy(plan)
    acts = p["actions"]
    kinds = ["pick", "place", "heading", "drop", "swap", "swap_adjacent", "repeat", "goal_of",
             "edge", "reverse"]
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
    return kind, p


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
    """Valid plans (checked by ``rearrange.validate``) of generated rectangle, polygon and circle
    scenes, some with a clearance."""
    from rearrange import plan, validate
    from rearrange.errors import InputError
    from rearrange.generate import generate

    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    k = 0
    while len(out) < count:
        k += 1
        shape = ["rectangle", "polygon", "circle"][k % 3]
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
