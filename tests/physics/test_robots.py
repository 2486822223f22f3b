"""The project's arms (physics/robots.py): the analytic inverse kinematics puts MuJoCo's tool site
of the arm's own MJCF exactly at the asked pose, and refuses poses out of reach."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

if not os.environ.get("CI"):  # CI installs the physics extra: there a missing mujoco fails
    pytest.importorskip("mujoco")

from rearrange.physics.robots import Gantry, Scara, joint_targets

BOUNDS = (0.0, 0.0, 0.3, 0.2)  # a 0.3 x 0.2 m workspace
Z_TOP = 0.12


def _site_pose(robot: Scara | Gantry, q: tuple[float, ...]) -> tuple[float, float, float, float]:
    """The tool site's pose in MuJoCo with the joints at ``q``."""
    import mujoco

    body, act = robot.mjcf()
    xml = (f'<mujoco><compiler angle="radian" autolimits="true"/><worldbody>{body}'
           f"</worldbody><actuator>{act}</actuator></mujoco>")
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for name, v in zip(robot.joint_names, joint_targets(robot, q), strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
    mujoco.mj_kinematics(m, d)
    p, r = d.site("tool").xpos, d.site("tool").xmat
    return (float(p[0]), float(p[1]), float(p[2]), math.atan2(r[3], r[0]))


@pytest.mark.parametrize("kind", ["scara", "gantry"])
def test_ik_puts_the_mjcf_tool_site_at_the_pose(kind: str) -> None:
    robot: Scara | Gantry = (Scara if kind == "scara" else Gantry).sized(BOUNDS, Z_TOP, 0.005)
    rng = np.random.default_rng(7)
    for x, y, z, yaw in zip(rng.uniform(0.0, 0.3, 8), rng.uniform(0.0, 0.2, 8),
                            rng.uniform(0.01, Z_TOP, 8), rng.uniform(-math.pi, math.pi, 8),
                            strict=True):
        q = robot.ik(float(x), float(y), float(z), float(yaw))
        assert q is not None, (x, y)
        sx, sy, sz, syaw = _site_pose(robot, q)
        assert (sx, sy, sz) == pytest.approx((x, y, z), abs=1e-9)
        assert abs(math.remainder(syaw - yaw, 2 * math.pi)) < 1e-9
        assert robot.fk(q)[:3] == pytest.approx((x, y, z), abs=1e-12)


def test_the_sized_scara_reaches_every_corner_and_nothing_far_away() -> None:
    arm = Scara.sized(BOUNDS, Z_TOP, 0.005)
    for x, y in ((0.0, 0.0), (0.3, 0.0), (0.0, 0.2), (0.3, 0.2)):
        assert arm.ik(x, y, 0.02, 0.0) is not None, (x, y)
    assert arm.ik(0.15, 0.2 + arm.l1 + arm.l2, 0.02, 0.0) is None  # beyond l1 + l2
    assert arm.ik(0.15, 0.1, Z_TOP + 0.01, 0.0) is None  # above the quill's stroke
    short = Scara.sized(BOUNDS, Z_TOP, 0.005, reach=0.2)
    assert short.l1 + short.l2 == pytest.approx(0.2)
    assert short.ik(0.3, 0.2, 0.02, 0.0) is None


def test_the_gantry_refuses_poses_outside_its_carriages() -> None:
    g = Gantry.sized(BOUNDS, Z_TOP, 0.005)
    assert g.ik(0.3, 0.2, 0.02, 0.0) is not None
    assert g.ik(0.31, 0.1, 0.02, 0.0) is None  # 2 % margin is 6 mm
    assert g.ik(0.1, -0.007, 0.02, 0.0) is None
