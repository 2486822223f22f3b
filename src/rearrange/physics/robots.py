"""The project's own arms in MJCF, with analytic inverse kinematics: a SCARA and a gantry.

Both carry the same tool: a vertical shaft ending in a suction cup, whose face centre is the site
``tool`` (the point the waypoints of :mod:`rearrange.export` describe). The joints are driven by
position actuators; the arm's own bodies are gravity-compensated, so a held pose has no sag.
World frame: metres, the table surface at z = 0, the plane's axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Joint position targets of the four joints (what the actuators are given).
Joints = tuple[float, ...]

_TOOL = """
          <geom name="shaft" type="cylinder" size="{shaft_r:.5f} {shaft_half:.5f}"
                pos="0 0 {shaft_z:.5f}" rgba="0.55 0.57 0.6 1" contype="2" conaffinity="1"
                mass="0.05"/>
          <geom name="cup" type="cylinder" size="{cup_r:.5f} {cup_half:.5f}"
                pos="0 0 {cup_half:.5f}" rgba="0.15 0.15 0.17 1" contype="2" conaffinity="1"
                margin="0.002" gap="0.002" friction="1.0 0.01 0.001" mass="0.02"/>
          <site name="tool" pos="0 0 0" size="0.002" rgba="1 0 0 1"/>"""


_WRIST = f"{-4.5 * math.pi:.5f} {4.5 * math.pi:.5f}"


def _nearest(angle: float, ref: float) -> float:
    """``angle`` plus a multiple of 2 pi, as close as possible to ``ref``."""
    return ref + math.remainder(angle - ref, 2.0 * math.pi)


@dataclass(frozen=True)
class Scara:
    """A SCARA arm: shoulder and elbow about z, a vertical quill (prismatic), a wrist yaw.

    ``base`` is the shoulder axis in the world (x, y); ``l1``, ``l2`` the link lengths;
    ``z_top`` the tool height with the quill fully up; the quill strokes down to the table.
    The elbow is always bent the same way (``q2 > 0``), so straight moves never flip it.
    """

    base: tuple[float, float]
    l1: float
    l2: float
    z_top: float
    cup_radius: float
    q1_range: tuple[float, float] = (-math.radians(170), math.radians(170))
    q2_range: tuple[float, float] = (math.radians(1.0), math.radians(170))
    name: str = "scara"
    #: (kp, kv, joint damping) per joint; the controller feeds the velocity forward with them.
    gains: tuple[tuple[float, float, float], ...] = (
        (3000.0, 150.0, 2.0), (2000.0, 80.0, 1.0), (8000.0, 400.0, 20.0), (20.0, 0.6, 0.05))

    @classmethod
    def sized(
        cls, bounds: tuple[float, float, float, float], z_top: float, cup_radius: float,
        reach: float | None = None,
    ) -> Scara:
        """A SCARA in front of the workspace ``(xmin, ymin, xmax, ymax)`` (metres), centred
        below its lower edge, with equal links long enough for every corner, or ``reach``
        (``l1 + l2``) when given."""
        xmin, ymin, xmax, ymax = bounds
        w, h = xmax - xmin, ymax - ymin
        off = 0.2 * max(w, h) + 0.03
        base = ((xmin + xmax) / 2.0, ymin - off)
        need = math.hypot(w / 2.0, h + off) * 1.03 + cup_radius
        r = reach if reach is not None else need
        return cls(base, r / 2.0, r / 2.0, z_top, cup_radius)

    @property
    def joint_names(self) -> tuple[str, str, str, str]:
        """Names of the four joints, actuated in this order."""
        return ("j1", "j2", "j3", "j4")

    def ik(self, x: float, y: float, z: float, yaw: float, ref: Joints | None = None
           ) -> Joints | None:
        """Joint targets that put the tool at ``(x, y, z)`` with heading ``yaw``; None when the
        pose is out of reach or outside a joint range. The wrist angle is the equivalent
        closest to ``ref``'s."""
        dx, dy = x - self.base[0], y - self.base[1]
        r2 = dx * dx + dy * dy
        c2 = (r2 - self.l1**2 - self.l2**2) / (2.0 * self.l1 * self.l2)
        if not -1.0 <= c2 <= 1.0:
            return None
        q2 = math.acos(c2)
        q1 = math.atan2(dy, dx) - math.atan2(self.l2 * math.sin(q2), self.l1 + self.l2 * c2)
        q1 = math.remainder(q1, 2.0 * math.pi)
        q3 = self.z_top - z
        if not (self.q1_range[0] <= q1 <= self.q1_range[1]
                and self.q2_range[0] <= q2 <= self.q2_range[1]
                and -1e-9 <= q3 <= self.z_top + 1e-9):
            return None
        q4 = yaw - q1 - q2
        q4 = _nearest(q4, ref[3]) if ref is not None else math.remainder(q4, 2.0 * math.pi)
        if abs(q4) > 4.0 * math.pi:
            q4 = math.remainder(q4, 2.0 * math.pi)
        return (q1, q2, max(q3, 0.0), q4)

    def fk(self, q: Joints) -> tuple[float, float, float, float]:
        """Tool pose of joint values ``q``."""
        q1, q2, q3, q4 = q
        x = self.base[0] + self.l1 * math.cos(q1) + self.l2 * math.cos(q1 + q2)
        y = self.base[1] + self.l1 * math.sin(q1) + self.l2 * math.sin(q1 + q2)
        return (x, y, self.z_top - q3, q1 + q2 + q4)

    def mjcf(self) -> tuple[str, str]:
        """The arm's ``<worldbody>`` fragment and its ``<actuator>`` block."""
        link_z = self.z_top + 0.06  # links ride above the top of the quill's stroke
        shaft_len = link_z + 0.02  # reaches the links when the quill is fully down
        column = link_z - 0.03
        rl = max(0.006, 0.018 * (self.l1 + self.l2))
        tool = _TOOL.format(
            shaft_r=min(0.006, 0.6 * self.cup_radius), shaft_half=shaft_len / 2,
            shaft_z=0.006 + shaft_len / 2, cup_r=self.cup_radius, cup_half=0.003,
        )
        bx, by = self.base
        r1 = f"{self.q1_range[0]:.5f} {self.q1_range[1]:.5f}"
        r2 = f"{self.q2_range[0] - 0.05:.5f} {self.q2_range[1] + 0.05:.5f}"
        body = f"""
    <body name="scara_base" pos="{bx:.9f} {by:.9f} 0">
      <geom type="cylinder" size="{1.5 * rl:.4f} {column / 2:.5f}" pos="0 0 {column / 2:.5f}"
            rgba="0.18 0.18 0.2 1" contype="0" conaffinity="0"/>
      <body name="link1" pos="0 0 {link_z:.9f}" gravcomp="1">
        <joint name="j1" type="hinge" axis="0 0 1" range="{r1}"
               damping="2" armature="0.05"/>
        <geom type="capsule" fromto="0 0 0 {self.l1:.9f} 0 0" size="{rl:.4f}"
              rgba="0.25 0.26 0.29 1" contype="0" conaffinity="0" mass="1.0"/>
        <body name="link2" pos="{self.l1:.9f} 0 0" gravcomp="1">
          <joint name="j2" type="hinge" axis="0 0 1" range="{r2}"
                 damping="1" armature="0.02"/>
          <geom type="capsule" fromto="0 0 0 {self.l2:.9f} 0 0" size="{0.8 * rl:.4f}"
                rgba="0.34 0.35 0.39 1" contype="0" conaffinity="0" mass="0.6"/>
          <body name="quill" pos="{self.l2:.9f} 0 {-link_z + self.z_top:.9f}" gravcomp="1">
            <joint name="j3" type="slide" axis="0 0 -1" range="-0.001 {self.z_top + 0.01:.5f}"
                   damping="20" armature="0.5"/>
            <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
            <body name="wrist" gravcomp="1">
              <joint name="j4" type="hinge" axis="0 0 1" range="{_WRIST}"
                     damping="0.05" armature="0.002"/>{tool}
            </body>
          </body>
        </body>
      </body>
    </body>"""
        return body, _actuators(self.joint_names, self.gains)


@dataclass(frozen=True)
class Gantry:
    """A Cartesian gantry: x and y carriages on a bridge, a vertical quill, a wrist yaw."""

    bounds: tuple[float, float, float, float]
    z_top: float
    cup_radius: float
    name: str = "gantry"
    gains: tuple[tuple[float, float, float], ...] = (
        (8000.0, 400.0, 20.0), (8000.0, 400.0, 20.0), (8000.0, 400.0, 20.0), (20.0, 0.6, 0.05))

    @classmethod
    def sized(
        cls, bounds: tuple[float, float, float, float], z_top: float, cup_radius: float,
        reach: float | None = None,
    ) -> Gantry:
        """A gantry whose carriages span the workspace ``bounds`` (metres) plus 2 %, or a
        square of side ``reach`` centred on the workspace when given."""
        xmin, ymin, xmax, ymax = bounds
        if reach is not None:
            cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
            return cls((cx - reach / 2, cy - reach / 2, cx + reach / 2, cy + reach / 2), z_top,
                       cup_radius)
        m = 0.02 * max(xmax - xmin, ymax - ymin)
        return cls((xmin - m, ymin - m, xmax + m, ymax + m), z_top, cup_radius)

    @property
    def joint_names(self) -> tuple[str, str, str, str]:
        """Names of the four joints, actuated in this order."""
        return ("gx", "gy", "j3", "j4")

    def ik(self, x: float, y: float, z: float, yaw: float, ref: Joints | None = None
           ) -> Joints | None:
        """Joint targets for the tool pose, or None outside the carriages' travel."""
        xmin, ymin, xmax, ymax = self.bounds
        q3 = self.z_top - z
        if not (xmin <= x <= xmax and ymin <= y <= ymax and -1e-9 <= q3 <= self.z_top + 1e-9):
            return None
        q4 = _nearest(yaw, ref[3]) if ref is not None else math.remainder(yaw, 2 * math.pi)
        return (x, y, max(q3, 0.0), q4)

    def fk(self, q: Joints) -> tuple[float, float, float, float]:
        """Tool pose of joint values ``q``."""
        return (q[0], q[1], self.z_top - q[2], q[3])

    def mjcf(self) -> tuple[str, str]:
        """The gantry's ``<worldbody>`` fragment and its ``<actuator>`` block."""
        xmin, ymin, xmax, ymax = self.bounds
        bz = self.z_top + 0.06
        shaft_len = bz + 0.02
        tool = _TOOL.format(
            shaft_r=min(0.006, 0.6 * self.cup_radius), shaft_half=shaft_len / 2,
            shaft_z=0.006 + shaft_len / 2, cup_r=self.cup_radius, cup_half=0.003,
        )
        w, h = xmax - xmin, ymax - ymin
        rail = 0.012
        legs = "".join(
            f'\n    <geom type="box" size="{rail:.3f} {rail:.3f} {bz / 2:.5f}" '
            f'pos="{x:.5f} {y:.5f} {bz / 2:.5f}" rgba="0.3 0.35 0.45 1" contype="0" '
            'conaffinity="0"/>'
            for x in (xmin - 2 * rail, xmax + 2 * rail) for y in (ymin - 2 * rail, ymax + 2 * rail)
        )
        rails = "".join(
            f'\n    <geom type="box" size="{rail:.3f} {h / 2 + 2 * rail:.5f} {rail:.3f}" '
            f'pos="{x:.5f} {(ymin + ymax) / 2:.5f} {bz + rail:.5f}" rgba="0.3 0.35 0.45 1" '
            'contype="0" conaffinity="0"/>'
            for x in (xmin - 2 * rail, xmax + 2 * rail)
        )
        body = f"""{legs}{rails}
    <body name="bridge" pos="0 {ymin:.9f} {bz + 2 * rail:.9f}" gravcomp="1">
      <joint name="gy" type="slide" axis="0 1 0" range="-0.001 {h + 0.001:.5f}" damping="20"
             armature="0.5"/>
      <geom type="box" size="{w / 2 + 3 * rail:.5f} {rail:.3f} {rail:.3f}"
            pos="{(xmin + xmax) / 2:.5f} 0 0" rgba="0.25 0.26 0.29 1" contype="0"
            conaffinity="0" mass="2"/>
      <body name="carriage" pos="{xmin:.9f} 0 0" gravcomp="1">
        <joint name="gx" type="slide" axis="1 0 0" range="-0.001 {w + 0.001:.5f}" damping="20"
               armature="0.5"/>
        <geom type="box" size="{2 * rail:.3f} {2 * rail:.3f} {1.5 * rail:.3f}"
              rgba="0.34 0.35 0.39 1" contype="0" conaffinity="0" mass="0.5"/>
        <body name="quill" pos="0 0 {self.z_top - bz - 2 * rail:.9f}" gravcomp="1">
          <joint name="j3" type="slide" axis="0 0 -1" range="-0.001 {self.z_top + 0.01:.5f}"
                 damping="20" armature="0.5"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
          <body name="wrist" gravcomp="1">
            <joint name="j4" type="hinge" axis="0 0 1" range="{_WRIST}"
                   damping="0.05" armature="0.002"/>{tool}
          </body>
        </body>
      </body>
    </body>"""
        return body, _actuators(self.joint_names, self.gains)

    def to_joint_values(self, q: Joints) -> Joints:
        """Actuator targets: the carriages' joints count from the workspace's lower corner."""
        return (q[0] - self.bounds[0], q[1] - self.bounds[1], q[2], q[3])


def _actuators(joints: tuple[str, ...], gains: tuple[tuple[float, float, float], ...]) -> str:
    return "".join(
        f'\n    <position name="act_{j}" joint="{j}" kp="{kp:g}" kv="{kv:g}"/>'
        for j, (kp, kv, _) in zip(joints, gains, strict=True)
    )


def joint_targets(robot: Any, q: tuple[float, ...]) -> np.ndarray:
    """The actuator targets of joint values ``q``."""
    if isinstance(robot, Gantry):
        q = robot.to_joint_values(q)
    return np.asarray(q, dtype=float)
