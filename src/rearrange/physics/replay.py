"""Execute a plan's waypoints with a robot arm in MuJoCo and check what happens to the objects.

The controller follows every stage of :mod:`rearrange.export` as a straight line with the same
trapezoidal timing, solving the arm's inverse kinematics at the control rate and feeding joint
targets (with velocity feed-forward) to position actuators. The suction cup is a weld between
the wrist and the object, switched on at ``grasp`` only when the cup touches the object's top face
and off at ``release``. Checks and tolerances: docs/robot.md.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rearrange.errors import InputError
from rearrange.export import Frame, Waypoints, trapezoid_time
from rearrange.geometry import angle_diff
from rearrange.physics.model import scene_mjcf
from rearrange.physics.robots import Gantry, Scara, joint_targets
from rearrange.physics.user_arm import PREFIX, UserArm
from rearrange.plans import Plan

ROBOTS = ("scara", "gantry")



def plan_leaves(plan: Plan) -> list[Any]:
    """Where the plan leaves each object (scene order): its goal in a valid plan, or, for
    objects of a class or without a goal, the pose the plan chose (the validator judges the
    plan; the replay judges whether the objects physically end there)."""
    final = {o.id: o.start for o in plan.scene.objects}
    for act in plan.actions:
        final[act.object] = act.place
    return [final[o.id] for o in plan.scene.objects]


def work_area(scene: Any, scale: float) -> tuple[float, float, float, float]:
    """``(xmin, ymin, xmax, ymax)`` in metres of everything the arm must reach and the table must
    carry: the workspace and every buffer zone (a tray beside the table)."""
    import shapely

    w = scene.workspace
    box = [w.xmin, w.ymin, w.xmax, w.ymax]
    regions = scene.rules.regions
    if regions is not None and len(regions.zones.geom):
        zx0, zy0, zx1, zy1 = shapely.total_bounds(regions.zones.geom)
        box = [min(box[0], zx0), min(box[1], zy0), max(box[2], zx1), max(box[3], zy1)]
    return (box[0] * scale, box[1] * scale, box[2] * scale, box[3] * scale)

@dataclass(frozen=True)
class Tolerances:
    """What counts as reached, settled, undisturbed. Lengths in metres, angles in degrees."""

    waypoint: float = 0.001
    waypoint_yaw: float = 1.0
    position: float = 0.002
    heading: float = 1.0
    disturbance: float = 0.002
    disturbance_heading: float = 1.0
    settle_time: float = 1.5


@dataclass
class Failure:
    """The first thing that went wrong: kind is unreachable, missed, collision, knocked,
    slipped or final pose error."""

    kind: str
    step: int | None
    stage: str | None
    message: str

    def __str__(self) -> str:
        where = f"step {self.step} ({self.stage}): " if self.step is not None else ""
        return f"{where}{self.kind}: {self.message}"


@dataclass
class Report:
    """Outcome of a replay; lengths in scene units unless named ``_m``."""

    robot: str
    failure: Failure | None
    actions_done: int
    actions: int
    objects: list[dict[str, Any]] = field(default_factory=list)
    max_disturbance: dict[str, Any] = field(default_factory=dict)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    physics_steps: int = 0
    timestep_s: float = 0.0
    control_dt_s: float = 0.0
    units: str = ""

    @property
    def ok(self) -> bool:
        """Every action executed, every object at its goal, nothing knocked."""
        return self.failure is None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        f = self.failure
        return {
            "format": "rearrange-replay/1",
            "ok": self.ok,
            "robot": self.robot,
            "failure": None if f is None else {
                "kind": f.kind, "step": f.step, "stage": f.stage, "message": f.message},
            "actions_done": self.actions_done,
            "actions": self.actions,
            "units": self.units,
            "objects": self.objects,
            "max_final_error": max((o["position_error"] for o in self.objects), default=0.0),
            "max_disturbance": self.max_disturbance,
            "sim_time_s": round(self.sim_time_s, 4),
            "wall_time_s": round(self.wall_time_s, 3),
            "real_time_factor": round(self.real_time_factor, 3),
            "physics_steps": self.physics_steps,
            "timestep_s": self.timestep_s,
            "control_dt_s": self.control_dt_s,
        }


class _Stop(Exception):
    def __init__(self, failure: Failure):
        self.failure = failure


def _yaw_of_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


class Replay:
    """One replay: the model, the data, the controller and the checks."""

    def __init__(
        self,
        plan: Plan,
        wp: Waypoints,
        robot: Scara | Gantry | UserArm,
        tol: Tolerances,
        timestep: float,
        control_every: int,
        obstacle_height: float,
        on_frame: Callable[[Any, Any], None] | None = None,
        frame_dt: float = 0.1,
    ):
        import mujoco

        self.mj = mujoco
        self.plan, self.wp, self.robot, self.tol = plan, wp, robot, tol
        self.scale = wp.frame.scale
        sc = plan.scene
        bounds = list(work_area(sc, self.scale))
        if isinstance(robot, Scara | UserArm):
            bounds[0] = min(bounds[0], robot.base[0] - 0.05)
            bounds[1] = min(bounds[1], robot.base[1] - 0.05)
            bounds[2] = max(bounds[2], robot.base[0] + 0.05)
        extent = (bounds[0], bounds[1], bounds[2], bounds[3])
        if isinstance(robot, UserArm):
            self.xml = scene_mjcf(sc, self.scale, wp.heights, obstacle_height, "", "", timestep,
                                  extent, tool_body=robot.tool_body)
            self.m = robot.compile_with(self.xml)
        else:
            body, act = robot.mjcf()
            self.xml = scene_mjcf(sc, self.scale, wp.heights, obstacle_height, body, act,
                                  timestep, extent)
            self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        self.control_every = control_every
        self.dtc = timestep * control_every
        m = self.m
        self.obj_body = np.array([m.body(f"obj{k}").id for k in range(sc.n)], dtype=int)
        self.qadr = np.array([m.jnt_qposadr[m.body_jntadr[b]] for b in self.obj_body], dtype=int)
        self.geom_obj = np.full(m.ngeom, -1, dtype=int)
        for k, b in enumerate(self.obj_body):
            self.geom_obj[m.geom_bodyid == b] = k
        if isinstance(robot, UserArm):
            self.tool_geoms = robot.arm_geoms(m)
            self.cup = m.geom(PREFIX + "cup").id
            self.site = m.site(robot.site_name).id
            self.wrist = m.body(robot.tool_body).id
        else:
            self.tool_geoms = {m.geom("cup").id, m.geom("shaft").id}
            self.cup = m.geom("cup").id
            self.site = m.site("tool").id
            self.wrist = m.body("wrist").id
        self.table = m.geom("table").id
        self.eq = [m.equality(f"grip{k}").id for k in range(sc.n)]
        self.qadr_arm = np.array([m.jnt_qposadr[m.joint(j).id] for j in robot.joint_names])
        self.dadr_arm = np.array([m.jnt_dofadr[m.joint(j).id] for j in robot.joint_names])
        self.ff = np.array([(kv + damp) / kp for kp, kv, damp in robot.gains])
        self.carried: int | None = None
        self.busy: int | None = None  # the object of the action under way
        self.step_no: int | None = None
        self.stage: str | None = None
        self.on_frame, self.frame_dt = on_frame, frame_dt
        self.next_frame = 0.0
        self.q_ref: tuple[float, ...] | None = None
        self.ref = np.zeros((sc.n, 3))
        self.max_dist: dict[str, Any] = {
            "value": 0.0, "heading_deg": 0.0, "object": None, "step": None, "stage": None}
        self.steps = 0

    # ---- state ----------------------------------------------------------------------
    def poses(self) -> np.ndarray:
        """``(n, 3)`` object poses: x, y in metres, yaw in radians."""
        q = self.d.qpos
        pos = q[self.qadr[:, None] + np.arange(2)]
        quat = q[self.qadr[:, None] + 3 + np.arange(4)]
        return np.column_stack([pos, _yaw_of_quat(quat)])

    def tool(self) -> tuple[float, float, float, float]:
        """Measured tool pose."""
        p = self.d.site_xpos[self.site]
        r = self.d.site_xmat[self.site]
        return (float(p[0]), float(p[1]), float(p[2]), math.atan2(r[3], r[0]))

    def fail(self, kind: str, message: str) -> None:
        raise _Stop(Failure(kind, self.step_no, self.stage, message))

    def _fmt(self, pose: tuple[float, ...]) -> str:
        return "[" + ", ".join(f"{v:.4f}" for v in pose) + "]"

    # ---- stepping and checks ----------------------------------------------------------
    def advance(self, ctrl: np.ndarray) -> None:
        """One control period: set the targets, step the physics, run the checks."""
        self.d.ctrl[:] = ctrl
        self.mj.mj_step(self.m, self.d, nstep=self.control_every)
        self.steps += self.control_every
        if self.on_frame is not None and self.d.time >= self.next_frame:
            self.on_frame(self.m, self.d)
            self.next_frame += self.frame_dt
        self.check_contacts()
        self.check_disturbance()

    def check_contacts(self) -> None:
        """The carried object touches nothing but the cup (and the table near its ends)."""
        k = self.carried
        if k is None or self.d.ncon == 0:
            return
        con = self.d.contact
        g1, g2, dist = con.geom1, con.geom2, con.dist
        own = self.geom_obj
        for i in np.flatnonzero(((own[g1] == k) | (own[g2] == k)) & (dist < 0)):
            other = int(g2[i] if own[g1[i]] == k else g1[i])
            if other in self.tool_geoms or own[other] == k:
                continue
            if other == self.table and self.stage != "transfer":
                continue
            self.fail("collision", f"object {self.plan.scene.ids[k]!r} hit {self._name(other)} "
                      f"(penetration {-dist[i] / self.scale:.3g} units)")

    def _name(self, g: int) -> str:
        j = self.geom_obj[g]
        if j >= 0:
            return f"object {self.plan.scene.ids[j]!r}"
        name = self.m.geom(g).name
        return "the table" if name == "table" else (name or f"geom {g}")

    def check_disturbance(self) -> None:
        """No object but the one in hand moves from where it rests."""
        p = self.poses()
        moved = np.hypot(p[:, 0] - self.ref[:, 0], p[:, 1] - self.ref[:, 1]) / self.scale
        turned = np.degrees(np.abs(np.remainder(p[:, 2] - self.ref[:, 2] + np.pi, 2 * np.pi)
                                   - np.pi))
        for skip in (self.carried, self.busy):
            if skip is not None:
                moved[skip] = turned[skip] = 0.0
        j = int(np.argmax(moved))
        if moved[j] > self.max_dist["value"]:
            self.max_dist.update(value=float(moved[j]), object=self.plan.scene.ids[j],
                                 step=self.step_no, stage=self.stage)
        self.max_dist["heading_deg"] = max(self.max_dist["heading_deg"], float(turned.max()))
        tol_units = self.tol.disturbance / self.scale
        bad = np.flatnonzero((moved > tol_units) | (turned > self.tol.disturbance_heading))
        if bad.size:
            b = int(bad[0])
            self.fail("knocked", f"object {self.plan.scene.ids[b]!r} moved {moved[b]:.3g} units "
                      f"and turned {turned[b]:.3g} deg (tolerance {tol_units:.3g} units, "
                      f"{self.tol.disturbance_heading:g} deg)")

    # ---- motion -----------------------------------------------------------------------
    def ik(self, pose: tuple[float, float, float, float], ref: tuple[float, ...] | None
           ) -> tuple[float, ...]:
        q = self.robot.ik(*pose, ref=ref)
        if q is None:
            self.fail("unreachable", f"tool pose {self._fmt(pose)} (x, y, z m, yaw rad) is out "
                      f"of the {self.robot.name}'s reach")
        assert q is not None
        return q

    def move(self, start: tuple[float, float, float, float],
             goal: tuple[float, float, float, float]) -> None:
        """A straight move with a trapezoidal profile, then hold until reached."""
        d = math.dist(start[:3], goal[:3])
        total = trapezoid_time(d, self.wp.vmax, self.wp.amax)
        n = max(1, math.ceil(total / self.dtc))
        s = _profile(np.arange(1, n + 1) * self.dtc, d, total, self.wp.vmax, self.wp.amax)
        a, b = np.asarray(start), np.asarray(goal)
        qs = []
        ref = self.q_ref
        for si in s:
            x, y, z, yaw = (float(v) for v in a + (b - a) * si)
            q = self.ik((x, y, z, yaw), ref)
            qs.append(q)
            ref = q
        targets = np.array([joint_targets(self.robot, q) for q in qs])
        vel = np.gradient(targets, self.dtc, axis=0) if len(targets) > 1 else np.zeros_like(
            targets)
        for t, v in zip(targets, vel, strict=True):
            self.advance(t + self.ff * v)
        self.q_ref = qs[-1]
        self.hold(goal, targets[-1])

    def hold(self, goal: tuple[float, float, float, float], target: np.ndarray) -> None:
        """Keep the last target until the tool is within tolerance of ``goal`` and at rest."""
        t_end = self.d.time + self.tol.settle_time
        while True:
            x, y, z, yaw = self.tool()
            err = math.dist((x, y, z), goal[:3])
            yaw_err = abs(math.remainder(yaw - goal[3], 2 * math.pi))
            speed = float(np.abs(self.d.qvel[self.dadr_arm]).max())
            if err <= self.tol.waypoint and math.degrees(yaw_err) <= self.tol.waypoint_yaw and (
                    speed < 0.01):
                return
            if self.d.time >= t_end:
                self.fail("unreachable", f"tool pose {self._fmt(goal)} not reached: "
                          f"{err * 1000:.2f} mm and {math.degrees(yaw_err):.2f} deg off after "
                          f"{self.tol.settle_time:g} s")
            self.advance(target)

    def wait(self, seconds: float, target: np.ndarray) -> None:
        for _ in range(max(1, math.ceil(seconds / self.dtc))):
            self.advance(target)

    # ---- gripper -----------------------------------------------------------------------
    def grasp(self, k: int) -> None:
        """Switch the suction on if the cup touches object ``k``'s top face."""
        con = self.d.contact
        g1, g2, dist = con.geom1, con.geom2, con.dist
        own = self.geom_obj
        hit = ((g1 == self.cup) & (own[g2] == k)) | ((g2 == self.cup) & (own[g1] == k))
        hit &= dist < 0.001
        normal_z = np.abs(con.frame[:, 2]) if self.d.ncon else np.zeros(0)
        if not np.any(hit & (normal_z > 0.9)):
            self.fail("missed", f"the suction cup does not touch the top face of object "
                      f"{self.plan.scene.ids[k]!r}")
        m, d = self.m, self.d
        b = self.obj_body[k]
        # The weld holds the object where it is now, relative to the wrist.
        rw = d.xmat[self.wrist].reshape(3, 3)
        rel = rw.T @ (d.xpos[b] - d.xpos[self.wrist])
        qw = d.xquat[self.wrist].copy()
        qw[1:] *= -1
        rq = _quat_mul(qw, d.xquat[b])
        m.eq_data[self.eq[k], 0:3] = 0.0
        m.eq_data[self.eq[k], 3:6] = rel
        m.eq_data[self.eq[k], 6:10] = rq
        m.eq_data[self.eq[k], 10] = 1.0
        d.eq_active[self.eq[k]] = 1
        self.carried = k

    def release(self, k: int) -> None:
        """Switch the suction off."""
        self.d.eq_active[self.eq[k]] = 0
        self.carried = None

    # ---- the whole plan -----------------------------------------------------------------
    def run(self) -> Report:
        t0 = time.perf_counter()
        sc = self.plan.scene
        report = Report(self.robot.name, None, 0, len(self.wp.actions),
                        timestep_s=float(self.m.opt.timestep), control_dt_s=self.dtc,
                        units=sc.units or "")
        try:
            self._run(report)
        except _Stop as stop:
            report.failure = stop.failure
        p = self.poses()
        for k, (o, want) in enumerate(zip(sc.objects, plan_leaves(self.plan), strict=True)):
            x, y = float(p[k, 0]) / self.scale, float(p[k, 1]) / self.scale
            report.objects.append({
                "id": o.id,
                "pose": {"x": round(x, 4), "y": round(y, 4),
                         "theta": round(math.degrees(p[k, 2]), 4)},
                "position_error": round(math.hypot(x - want.x, y - want.y), 6),
                "heading_error_deg": round(angle_diff(math.degrees(p[k, 2]), want.theta), 6),
            })
        report.max_disturbance = {k: (round(v, 6) if isinstance(v, float) else v)
                                  for k, v in self.max_dist.items()}
        report.sim_time_s = float(self.d.time)
        report.wall_time_s = time.perf_counter() - t0
        report.physics_steps = self.steps
        return report

    def _run(self, report: Report) -> None:
        sc = self.plan.scene
        first = self.wp.home or (self.wp.actions[0].stages[0].pose if self.wp.actions else None)
        if first is None:
            first = (0.0, 0.0, self.robot.z_top, 0.0)
        # The arm starts at home, else at the first approach (so that is where it may fail).
        if self.wp.home is None and self.wp.actions:
            self.step_no, self.stage = 1, "approach"
        else:
            self.stage = "home"
        q = self.ik(first, None)
        self.step_no = None
        tq = joint_targets(self.robot, q)
        self.d.qpos[self.qadr_arm] = tq
        self.d.ctrl[:] = tq
        self.mj.mj_forward(self.m, self.d)
        self.q_ref = q
        self.ref = self.poses()
        self.wait(0.2, tq)  # objects settle on the table
        self.ref = self.poses()
        here = first
        for a in self.wp.actions:
            k = sc.index[a.object]
            self.step_no, self.busy = a.step, k
            for si, s in enumerate(a.stages):
                self.stage = s.name if si != 5 else "descend to place"
                target = joint_targets(self.robot, self.q_ref) if self.q_ref else tq
                if s.name == "grasp":
                    self.grasp(k)
                    self.wait(self.wp.grip_time, target)
                elif s.name == "release":
                    self.release(k)
                    self.wait(self.wp.grip_time, target)
                else:
                    self.move(here, s.pose)
                here = s.pose
            self._settled(k, self.plan.actions[a.step - 1].place)
            self.busy = None
            report.actions_done = a.step
        self.step_no, self.stage = None, "final"
        if self.wp.home is not None:
            self.move(here, self.wp.home)
        self.wait(0.2, self.d.ctrl.copy())
        p = self.poses()
        for k, (o, want) in enumerate(zip(sc.objects, plan_leaves(self.plan), strict=True)):
            err = math.hypot(p[k, 0] / self.scale - want.x, p[k, 1] / self.scale - want.y)
            herr = angle_diff(math.degrees(p[k, 2]), want.theta)
            if err > self.tol.position / self.scale or herr > self.tol.heading:
                self.fail("final pose error", f"object {o.id!r} ends {err:.3g} units and "
                          f"{herr:.3g} deg from where the plan leaves it")

    def _settled(self, k: int, place: Any) -> None:
        """After the retract the placed object rests at its place pose."""
        p = self.poses()[k]
        err = math.hypot(p[0] / self.scale - place.x, p[1] / self.scale - place.y)
        herr = angle_diff(math.degrees(p[2]), place.theta)
        if err > self.tol.position / self.scale or herr > self.tol.heading:
            self.fail("slipped", f"object {self.plan.scene.ids[k]!r} settled {err:.3g} units "
                      f"and {herr:.3g} deg from its place pose")
        self.ref[k] = p


def _profile(t: np.ndarray, d: float, total: float, vmax: float, amax: float) -> np.ndarray:
    """Fraction of a straight move of length ``d`` done at times ``t`` (trapezoidal profile)."""
    if d <= 0 or total <= 0:
        return np.ones_like(t)
    t = np.minimum(t, total)
    v = min(vmax, math.sqrt(d * amax))
    ta = v / amax
    s = np.where(
        t < ta, 0.5 * amax * t**2,
        np.where(t < total - ta, 0.5 * amax * ta**2 + v * (t - ta),
                 d - 0.5 * amax * (total - t) ** 2))
    return np.clip(s / d, 0.0, 1.0)


def simulate(
    plan: Plan,
    robot: str = "scara",
    scale: float | None = None,
    heights: float | dict[Any, float] | None = None,
    default_height: float | None = None,
    approach: float | None = None,
    travel: float | None = None,
    vmax: float | None = None,
    amax: float | None = None,
    reach: float | None = None,
    site: str | None = None,
    base: tuple[float, float, float, float] | None = None,
    tol: Tolerances | None = None,
    timestep: float = 0.002,
    control_every: int = 5,
    on_frame: Callable[[Any, Any], None] | None = None,
    frame_dt: float = 0.1,
    waypoints: Waypoints | None = None,
) -> Report:
    """Replay ``plan`` with the project's ``robot`` (``scara`` or ``gantry``) in MuJoCo, or
    with a user's MJCF arm (``robot`` a path ending in ``.xml``, ``site`` its tool site, ``base``
    its base pose (x, y, z metres, yaw radians) in the scaled plane; default: where the SCARA's
    shoulder stands, facing +y).

    Heights, approach, travel, vmax and amax mean what they mean in
    :func:`rearrange.export.waypoints` (metres). ``reach`` sizes the arm (SCARA: ``l1 + l2``;
    gantry: the side of its square of travel) instead of fitting it to the workspace.
    ``on_frame(model, data)`` is called every ``frame_dt`` simulated seconds (for video).
    ``waypoints``: drive the arm through these (e.g. exported with other heights, or edited)
    instead of the plan's own export; the objects keep the heights given here.
    """
    from rearrange import export

    user = robot.lower().endswith(".xml")
    if robot not in ROBOTS and not user:
        raise ValueError(f"unknown robot {robot!r}")
    if user and not site:
        raise InputError("--site", "a user's MJCF arm needs its tool site (--site NAME)")
    frame = Frame.for_units(plan.scene.units) if scale is None else Frame(scale=scale)
    kw: dict[str, Any] = {}
    for name, v in (("approach", approach), ("travel", travel), ("vmax", vmax), ("amax", amax)):
        if v is not None:
            kw[name] = v
    wp = export.waypoints(plan, frame, heights,
                          default_height=default_height or export.DEFAULT_HEIGHT, **kw)
    tallest = max(wp.heights.values(), default=export.DEFAULT_HEIGHT)
    if waypoints is not None:
        wp = dataclasses.replace(waypoints, heights=wp.heights)
    zs = [s.pose[2] for a in wp.actions for s in a.stages] + [tallest]
    z_top = max(zs) + 0.02
    sc = plan.scene
    min_dim = sc.min_dim * frame.scale
    cup = min(0.012, max(0.003, 0.25 * min_dim))
    bounds = work_area(sc, frame.scale)
    arm: Scara | Gantry | UserArm
    if user:
        assert site is not None
        if base is None:
            sb = Scara.sized(bounds, z_top, cup).base
            base = (sb[0], sb[1], 0.0, math.pi / 2)
        arm = UserArm(robot, site, base, cup, z_top)
    elif robot == "scara":
        arm = Scara.sized(bounds, z_top, cup, reach)
    else:
        arm = Gantry.sized(bounds, z_top, cup, reach)
    rep = Replay(plan, wp, arm, tol or Tolerances(), timestep, control_every, tallest,
                 on_frame, frame_dt)
    return rep.run()
