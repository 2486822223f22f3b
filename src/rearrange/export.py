"""A plan as robot waypoints (contract: ``rearrange-waypoints/1``), with a cycle-time estimate.

Every action becomes the eight stages of the paper's Definition 1: ``approach`` (above the pick
pose), ``descend``, ``grasp``, ``lift`` (straight up to travel height), ``transfer`` (above the
place pose), ``descend``, ``release``, ``retract``. Poses are ``[x, y, z, yaw]`` of the tool tip
(the suction cup's face) in the robot base frame, metres and radians. Conventions: docs/robot.md.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rearrange.errors import InputError
from rearrange.geometry import Body
from rearrange.io import read_json, write_json, write_text
from rearrange.plans import Plan

WAYPOINTS_FORMAT: Literal["rearrange-waypoints/1"] = "rearrange-waypoints/1"

#: The eight stages of an action, in order (paper, Definition 1).
STAGES: tuple[str, ...] = (
    "approach", "descend", "grasp", "lift", "transfer", "descend", "release", "retract",
)
#: Gripper state during each stage (after the stage's command).
GRIPPER: tuple[str, ...] = (
    "open", "open", "closed", "closed", "closed", "closed", "open", "open",
)
#: Metres per scene unit for the unit names a scene may give; any other unit (e.g. ``px``)
#: gets :data:`DEFAULT_SCALE`.
UNIT_SCALES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
DEFAULT_SCALE = 0.001
#: Object height in metres when neither the scene nor a heights file gives one.
DEFAULT_HEIGHT = 0.02
#: Approach height above the object's top face, metres.
DEFAULT_APPROACH = 0.03
#: Gap between the carried object's bottom and the tallest top during transfer, metres.
TRAVEL_MARGIN = 0.02
#: Horizontal gap (metres) from an empty move within which an object or obstacle counts as
#: passed over: the move's ends are raised to the approach height above it.
TOOL_CLEARANCE = 0.02
DEFAULT_VMAX = 0.5
DEFAULT_AMAX = 2.0
#: Seconds for the gripper to close (grasp) or open (release).
DEFAULT_GRIP_TIME = 0.2

CSV_COLUMNS = ("step", "object", "stage", "x", "y", "z", "yaw", "gripper", "time_s")


def wrap(angle: float) -> float:
    """``angle`` (radians) wrapped into ``(-pi, pi]``."""
    a = math.remainder(angle, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


@dataclass(frozen=True)
class Frame:
    """The work plane in the robot base frame: ``p_base = origin + Rz(yaw) * scale * p_plane``.

    ``scale`` is metres per scene unit, ``origin`` (metres) is where the plane's (0, 0) lies in
    the base frame (its z is the table surface), ``yaw`` (degrees) turns the plane's x axis.
    """

    scale: float = DEFAULT_SCALE
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if not (self.scale > 0 and math.isfinite(self.scale)):
            raise InputError("scale", "must be a positive number of metres per scene unit")
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise InputError("origin", "must be three finite numbers X,Y,Z")
        if not math.isfinite(self.yaw):
            raise InputError("yaw", "must be a finite number of degrees")

    @classmethod
    def for_units(cls, units: str | None, **kw: Any) -> Frame:
        """A frame whose scale follows the scene's ``units`` (see :data:`UNIT_SCALES`)."""
        kw.setdefault("scale", UNIT_SCALES.get((units or "").strip().lower(), DEFAULT_SCALE))
        return cls(**kw)

    def point(self, x: float, y: float) -> tuple[float, float]:
        """A plane point in the base frame (metres)."""
        c, s = math.cos(math.radians(self.yaw)), math.sin(math.radians(self.yaw))
        return (
            self.origin[0] + self.scale * (c * x - s * y),
            self.origin[1] + self.scale * (s * x + c * y),
        )

    def heading(self, theta_deg: float) -> float:
        """A plane heading (degrees) as a base-frame yaw in radians, in ``(-pi, pi]``."""
        return wrap(math.radians(theta_deg + self.yaw))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: scale, origin, yaw in degrees and radians."""
        return {
            "scale": self.scale,
            "origin": list(self.origin),
            "yaw_deg": self.yaw,
            "yaw": math.radians(self.yaw),
        }


def trapezoid_time(distance: float, vmax: float, amax: float) -> float:
    """Duration of a rest-to-rest straight move with a trapezoidal (or triangular) speed profile."""
    d = abs(distance)
    if d == 0.0:
        return 0.0
    if d <= vmax * vmax / amax:  # never reaches vmax: triangle
        return 2.0 * math.sqrt(d / amax)
    return d / vmax + vmax / amax


def _positive(value: Any, field: str, source: str | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(field, "must be a number", source)
    v = float(value)
    if not (v > 0 and math.isfinite(v)):
        raise InputError(field, "must be a positive finite number", source)
    return v


def scene_heights(raw_plan: Any, scale: float) -> dict[str, float]:
    """``x-height`` (scene units) per object of a plan or scene document, in metres, by str(id).

    The scene model drops ``x-`` keys, so they are read from the parsed JSON document.
    """
    scene = raw_plan.get("scene", raw_plan) if isinstance(raw_plan, dict) else None
    objs = scene.get("objects") if isinstance(scene, dict) else None
    out: dict[str, float] = {}
    for k, o in enumerate(objs if isinstance(objs, list) else []):
        if isinstance(o, dict) and "x-height" in o:
            prefix = "scene." if scene is not raw_plan else ""
            h = _positive(o["x-height"], f"{prefix}objects[{k}].x-height")
            out[str(o.get("id"))] = h * scale
    return out


def load_heights(path: str | Path, scale: float = DEFAULT_SCALE) -> dict[str, float]:
    """A heights file: a JSON object mapping object id to height in metres, or a scene (or
    plan) file whose objects carry ``x-height`` (scene units, times ``scale``)."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise InputError("(top level)", "must be an object mapping id to height (m)", str(path))
    if isinstance(data.get("objects"), list) or isinstance(data.get("scene"), dict):
        try:
            return scene_heights(data, scale)
        except InputError as exc:
            raise exc.with_source(str(path)) from None
    return {str(k): _positive(v, str(k), str(path)) for k, v in data.items()}


def resolve_heights(
    plan: Plan,
    heights: float | Mapping[Any, float] | None = None,
    default: float = DEFAULT_HEIGHT,
) -> dict[str, float]:
    """Height (metres) of every object, by ``str(id)``: from ``heights`` when it names the
    object (a mapping) or is one number, else ``default``. Unknown ids are bad input."""
    known = {str(i) for i in plan.scene.ids}
    default = _positive(default, "height")
    table: dict[str, float] = {}
    if isinstance(heights, Mapping):
        table = {str(k): _positive(v, f"heights.{k}") for k, v in heights.items()}
    elif heights is not None:
        default = _positive(heights, "height")
    for k in table:
        if k not in known:
            raise InputError(f"heights.{k}", "no object with this id in the plan's scene")
    return {i: table.get(i, default) for i in (str(x) for x in plan.scene.ids)}


@dataclass(frozen=True)
class Stage:
    """One stage: its name, the tool pose ``[x, y, z, yaw]`` at its end, gripper, duration."""

    name: str
    pose: tuple[float, float, float, float]
    gripper: str
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "stage": self.name,
            "pose": [round(v, 9) for v in self.pose],
            "gripper": self.gripper,
            "time_s": round(self.time_s, 6),
        }


@dataclass(frozen=True)
class ActionWaypoints:
    """The eight stages of one action."""

    step: int
    object: int | str
    to: str
    height: float
    travel_z: float
    stages: tuple[Stage, ...]

    @property
    def time_s(self) -> float:
        """Cycle time of the action."""
        return sum(s.time_s for s in self.stages)

    def stage(self, name: str, nth: int = 0) -> Stage:
        """The ``nth`` stage called ``name`` (``descend`` occurs twice)."""
        return [s for s in self.stages if s.name == name][nth]


@dataclass(frozen=True)
class Waypoints:
    """A plan as robot waypoints (``rearrange-waypoints/1``)."""

    frame: Frame
    heights: dict[str, float]
    approach: float
    vmax: float
    amax: float
    grip_time: float
    home: tuple[float, float, float, float] | None
    actions: tuple[ActionWaypoints, ...]
    return_s: float
    source: dict[str, Any] = field(default_factory=dict)

    @property
    def cycle_time_s(self) -> float:
        """Total estimated time: every action plus the way back home."""
        return sum(a.time_s for a in self.actions) + self.return_s

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready document."""
        return {
            "format": WAYPOINTS_FORMAT,
            "plan": self.source,
            "units": {"length": "m", "angle": "rad", "time": "s"},
            "frame": self.frame.to_dict(),
            "heights": self.heights,
            "approach": self.approach,
            "limits": {"vmax": self.vmax, "amax": self.amax, "grip_time": self.grip_time},
            "home": None if self.home is None else [round(v, 9) for v in self.home],
            "actions": [
                {
                    "step": a.step,
                    "object": a.object,
                    "to": a.to,
                    "height": a.height,
                    "travel_z": round(a.travel_z, 9),
                    "time_s": round(a.time_s, 6),
                    "stages": [s.to_dict() for s in a.stages],
                }
                for a in self.actions
            ],
            "return_s": round(self.return_s, 6),
            "cycle_time_s": round(self.cycle_time_s, 6),
        }

    def to_csv(self) -> str:
        """One row per stage (columns :data:`CSV_COLUMNS`)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for a in self.actions:
            for s in a.stages:
                d = s.to_dict()
                w.writerow([a.step, a.object, s.name, *d["pose"], s.gripper, d["time_s"]])
        return buf.getvalue()

    def save(self, path: str | Path) -> None:
        """Write ``.json`` or ``.csv`` (by suffix), atomically."""
        if Path(path).suffix.lower() == ".csv":
            write_text(path, self.to_csv())
        else:
            write_json(path, self.to_dict())


def _move_time(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float], vmax: float,
    amax: float,
) -> float:
    return trapezoid_time(math.dist(a[:3], b[:3]), vmax, amax)


def waypoints(
    plan: Plan,
    frame: Frame | None = None,
    heights: float | Mapping[Any, float] | None = None,
    approach: float = DEFAULT_APPROACH,
    travel: float | None = None,
    vmax: float = DEFAULT_VMAX,
    amax: float = DEFAULT_AMAX,
    grip_time: float = DEFAULT_GRIP_TIME,
    obstacle_height: float | None = None,
    default_height: float = DEFAULT_HEIGHT,
) -> Waypoints:
    """The plan's actions as robot waypoints.

    ``frame`` defaults to :meth:`Frame.for_units` of the scene. ``heights`` (metres) is one
    number or a mapping id -> height, ``default_height`` for ids it does not name (see
    :func:`resolve_heights`). ``approach`` is the height
    above the object's top face where the tool starts and ends its vertical moves. ``travel``
    (metres above the table) fixes the transfer height; by default it is the tallest object or
    obstacle plus the carried object's height plus :data:`TRAVEL_MARGIN`. Obstacles are
    ``obstacle_height`` tall (default: the tallest object). The tool's yaw is the object's
    heading at the pick; during the transfer it turns by the shortest angle to the place
    heading, so the grasp stays fixed relative to the object.
    """
    fr = frame if frame is not None else Frame.for_units(plan.scene.units)
    h = resolve_heights(plan, heights, default_height)
    approach = _positive(approach, "approach")
    vmax, amax = _positive(vmax, "vmax"), _positive(amax, "amax")
    if not (grip_time >= 0 and math.isfinite(grip_time)):
        raise InputError("grip_time", "must be >= 0")
    if travel is not None:
        travel = _positive(travel, "travel")
    tallest = max(h.values(), default=0.0)
    if plan.scene.obstacles:
        tallest = max(tallest, obstacle_height if obstacle_height is not None else tallest)
    z0 = fr.origin[2]
    home: tuple[float, float, float, float] | None = None
    sc = plan.scene
    if sc.home is not None:
        hx, hy = fr.point(sc.home.x, sc.home.y)
        first_yaw = fr.heading(plan.actions[0].pick.theta) if plan.actions else 0.0
        home = (hx, hy, z0 + tallest + approach, first_yaw)
    actions: list[ActionWaypoints] = []
    here = home
    over = _PassedOver(plan, h, obstacle_height if obstacle_height is not None else tallest,
                       TOOL_CLEARANCE / fr.scale)
    acts = plan.actions
    for step, (act, to) in enumerate(zip(acts, plan.targets(), strict=True), start=1):
        hk = h[str(act.object)]
        top = z0 + hk
        # The empty moves to this pick and from this place pass over the tallest thing near
        # their line at least ``approach`` above it (both ends raised, so the whole line is).
        before = over.height(None if step == 1 else acts[step - 2].place, act.pick)
        over.move(act)
        after = over.height(act.place, None if step == len(acts) else acts[step].pick)
        up = top + approach
        up_in = max(up, z0 + before + approach)
        up_out = max(up, z0 + after + approach)
        tz = z0 + travel if travel is not None else z0 + tallest + hk + TRAVEL_MARGIN
        px, py = fr.point(act.pick.x, act.pick.y)
        qx, qy = fr.point(act.place.x, act.place.y)
        yaw0 = fr.heading(act.pick.theta)
        yaw1 = yaw0 + wrap(math.radians(act.place.theta - act.pick.theta))
        poses = (
            (px, py, up_in, yaw0), (px, py, top, yaw0), (px, py, top, yaw0), (px, py, tz, yaw0),
            (qx, qy, tz, yaw1), (qx, qy, top, yaw1), (qx, qy, top, yaw1), (qx, qy, up_out, yaw1),
        )
        stages = []
        for name, grip, pose in zip(STAGES, GRIPPER, poses, strict=True):
            if name in ("grasp", "release"):
                t = grip_time
            else:
                t = _move_time(here, pose, vmax, amax) if here is not None else 0.0
            stages.append(Stage(name, pose, grip, t))
            here = pose
        actions.append(ActionWaypoints(step, act.object, to, hk, tz, tuple(stages)))
    back = _move_time(here, home, vmax, amax) if home is not None and here is not None else 0.0
    source = {"planner": plan.planner, "seed": plan.seed, "scene": sc.name, "units": sc.units}
    return Waypoints(
        fr, h, approach, vmax, amax, grip_time, home, tuple(actions), back, source
    )


class _PassedOver:
    """Where every object stands as the plan runs, and the height of the tallest object or
    obstacle within ``gap`` (scene units) of an empty move's line (circumscribed discs: a
    conservative test)."""

    def __init__(self, plan: Plan, heights: Mapping[str, float], obstacle_height: float,
                 gap: float) -> None:
        sc = plan.scene
        self.index = sc.index
        self.xy = np.array([[o.start.x, o.start.y] for o in sc.objects], dtype=float)
        self.reach = np.array([b.radius for b in sc.bodies], dtype=float) + gap
        self.tall = np.array([heights[str(i)] for i in sc.ids], dtype=float)
        self.obs_xy = np.array([[o.pose.x, o.pose.y] for o in sc.obstacles],
                               dtype=float).reshape(-1, 2)
        self.obs_reach = np.array([Body(o.shape).radius for o in sc.obstacles],
                                  dtype=float) + gap
        self.obs_tall = obstacle_height
        self.home = None if sc.home is None else (sc.home.x, sc.home.y)

    def move(self, act: Any) -> None:
        """The object of ``act`` now stands at its place."""
        self.xy[self.index[act.object]] = (act.place.x, act.place.y)

    def height(self, a: Any, b: Any) -> float:
        """Height of the tallest thing near the line from pose ``a`` to pose ``b`` (None: the
        scene's home, or no move when there is no home)."""
        ends = [(p.x, p.y) if p is not None else self.home for p in (a, b)]
        if ends[0] is None or ends[1] is None:
            return 0.0
        p0, p1 = np.array(ends[0], dtype=float), np.array(ends[1], dtype=float)
        best = 0.0
        for xy, reach, tall in ((self.xy, self.reach, self.tall),
                                (self.obs_xy, self.obs_reach, None)):
            if not len(xy):
                continue
            near = _segment_distance(xy, p0, p1) <= reach
            if near.any():
                best = max(best, self.obs_tall if tall is None else float(tall[near].max()))
        return best


def _segment_distance(pts: NDArray[np.float64], a: NDArray[np.float64],
                      b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each point of ``pts`` ``(k, 2)`` to the segment ``a``-``b``."""
    d = b - a
    den = float(d @ d)
    t = np.zeros(len(pts)) if den == 0 else np.clip((pts - a) @ d / den, 0.0, 1.0)
    return np.asarray(np.hypot(*(pts - (a + t[:, None] * d)).T))


def parse_origin(text: str) -> tuple[float, float, float]:
    """``"X,Y,Z"`` (metres) -> a tuple; bad text is an :class:`InputError` for ``--origin``."""
    parts = text.split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise InputError("--origin", f"expected three numbers X,Y,Z (metres), got {text!r}")
    return (vals[0], vals[1], vals[2])
