"""Physics replay of a plan (extra ``physics``: MuJoCo): a robot arm executes the exported
waypoints on objects with mass, friction and height. See docs/robot.md."""

from __future__ import annotations

import os

# Offscreen rendering needs a GL platform before mujoco is imported; EGL (Mesa's software
# device on a machine without a GPU) unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

from rearrange.physics.replay import ROBOTS, Failure, Report, Tolerances, simulate

__all__ = ["ROBOTS", "Failure", "Report", "Tolerances", "simulate"]
