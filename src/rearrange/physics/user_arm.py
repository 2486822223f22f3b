"""A user's own MJCF arm, driven through the waypoints by differential inverse kinematics (mink).

Conventions (docs/robot.md): the file's world frame is the arm's base frame; the tool site's z
axis points out of the tool (down onto the object when picking) and its x axis is the tool's
heading. Every actuator is a position actuator on one joint; those joints are the arm's. The
project adds a suction cup whose face is centred on the site.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rearrange.errors import InputError

PREFIX = "arm/"


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat_of_yaw(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


class UserArm:
    """An MJCF arm from ``path`` with tool site ``site``, its base at ``base`` (x, y, z, yaw in
    the simulation's world: metres, radians)."""

    name = "user arm"

    def __init__(self, path: str | Path, site: str, base: tuple[float, float, float, float],
                 cup_radius: float, z_top: float):
        import mujoco

        self.path, self.base, self.cup_radius, self.z_top = str(path), base, cup_radius, z_top
        try:
            spec = mujoco.MjSpec.from_file(self.path)
            model = spec.compile()
        except (ValueError, RuntimeError, OSError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else "cannot load"
            raise InputError("", f"not a loadable MJCF model ({first})", self.path) from None
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if sid < 0:
            raise InputError("--site", f"no site {site!r} in {self.path}")
        joints = []
        gains = []
        for a in range(model.nu):
            j = int(model.actuator_trnid[a, 0])
            kp = float(model.actuator_gainprm[a, 0])
            bias = model.actuator_biasprm[a]
            if (model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or kp <= 0
                    or not math.isclose(float(bias[1]), -kp)):
                raise InputError(
                    "--robot", f"{self.path}: actuator {a} is not a position actuator on a joint")
            joints.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j))
            gains.append((kp, float(-bias[2]), float(model.dof_damping[model.jnt_dofadr[j]])))
        if not joints:
            raise InputError("--robot", f"{self.path}: no actuators to drive the arm")
        self.site_name = PREFIX + site
        self.tool_body = PREFIX + str(mujoco.mj_id2name(
            model, mujoco.mjtObj.mjOBJ_BODY, int(model.site_bodyid[sid])))
        self.joint_names = tuple(PREFIX + j for j in joints)
        self.gains = tuple(gains)
        self._spec_site = site
        # The arm alone, placed as in the scene, for the inverse kinematics.
        self.ik_model = self._compose(mujoco.MjSpec()).compile()
        self._setup_ik()

    def _with_cup(self) -> Any:
        """The user's spec with the suction cup on the tool site's body."""
        import mujoco

        spec = mujoco.MjSpec.from_file(self.path)
        site = spec.site(self._spec_site)
        body = site.parent
        q = np.asarray(site.quat, dtype=float)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q / np.linalg.norm(q))
        axis = rot.reshape(3, 3)[:, 2]
        half = 0.003
        body.add_geom(name="cup", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      size=[self.cup_radius, half, 0], pos=np.asarray(site.pos) - half * axis,
                      quat=q, rgba=[0.15, 0.15, 0.17, 1], contype=2, conaffinity=1,
                      margin=0.002, gap=0.002, mass=0.02)
        return spec

    def _compose(self, parent: Any) -> Any:
        bx, by, bz, yaw = self.base
        frame = parent.worldbody.add_frame(pos=[bx, by, bz], quat=_quat_of_yaw(yaw))
        parent.attach(self._with_cup(), prefix=PREFIX, frame=frame)
        return parent

    def compile_with(self, scene_xml: str) -> Any:
        """The scene model with this arm attached."""
        import mujoco

        return self._compose(mujoco.MjSpec.from_string(scene_xml)).compile()

    def arm_geoms(self, model: Any) -> set[int]:
        """Geoms of the arm (they may touch the carried object)."""
        names = [model.geom(g).name for g in range(model.ngeom)]
        bodies = [model.body(int(model.geom_bodyid[g])).name for g in range(model.ngeom)]
        return {g for g in range(model.ngeom)
                if names[g].startswith(PREFIX) or bodies[g].startswith(PREFIX)}

    # ---- inverse kinematics -----------------------------------------------------------
    def _setup_ik(self) -> None:
        import mink
        import mujoco

        m = self.ik_model
        self.cfg = mink.Configuration(m)
        self.task = mink.FrameTask(self.site_name, "site", position_cost=1.0,
                                   orientation_cost=0.5, lm_damping=1e-6)
        self.limits = [mink.ConfigurationLimit(m)]
        self.qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                              for j in self.joint_names])
        self.q0 = m.key_qpos[0].copy() if m.nkey else m.qpos0.copy()

    def ik(self, x: float, y: float, z: float, yaw: float, ref: tuple[float, ...] | None = None
           ) -> tuple[float, ...] | None:
        """Joint targets for the tool pose by damped differential IK from ``ref`` (or the
        file's first keyframe); None when it does not converge within 0.1 mm and 0.1 deg."""
        import mink

        q = self.q0.copy()
        if ref is not None:
            q[self.qadr] = ref
        self.cfg.update(q)
        rot = _rz(yaw) @ np.diag([1.0, -1.0, -1.0])  # z down, x along the heading
        self.task.set_target(mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(rot), np.array([x, y, z])))
        iters = 200 if ref is None else 30
        for _ in range(iters):
            err = self.task.compute_error(self.cfg)
            if np.linalg.norm(err[:3]) < 1e-4 and np.linalg.norm(err[3:]) < math.radians(0.1):
                return tuple(float(v) for v in self.cfg.q[self.qadr])
            v = mink.solve_ik(self.cfg, [self.task], 0.1, "daqp", damping=1e-4,
                              limits=self.limits)
            self.cfg.integrate_inplace(v, 0.1)
        return None

    def fk(self, q: tuple[float, ...]) -> tuple[float, float, float, float]:
        """Tool pose of joint values ``q``."""
        import mujoco

        full = self.q0.copy()
        full[self.qadr] = q
        d = mujoco.MjData(self.ik_model)
        d.qpos[:] = full
        mujoco.mj_kinematics(self.ik_model, d)
        sid = self.ik_model.site(self.site_name).id
        p, r = d.site_xpos[sid], d.site_xmat[sid]
        return (float(p[0]), float(p[1]), float(p[2]), math.atan2(r[3], r[0]))
