"""The 3D tool path of exported waypoints (:mod:`rearrange.export`), with the objects' outlines."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rearrange.export import Frame, Waypoints
from rearrange.plans import Plan
from rearrange.plotting.scene import object_colors


def _outline(plan: Plan, frame: Frame, k: int, pose: Any) -> np.ndarray:
    body = plan.scene.bodies[k]
    pts = body.outline(pose.x, pose.y, pose.theta)
    return np.array([frame.point(x, y) for x, y in pts])


def draw_tool_path(plan: Plan, wp: Waypoints, ax: Any = None) -> Any:
    """Tool path (empty moves grey, carrying moves in the object's colour) with the objects'
    top faces at start (solid) and goal (dashed), in the robot base frame (metres)."""
    if ax is None:
        fig = Figure(figsize=(7.5, 6.0))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(projection="3d")
    colors = object_colors(plan.scene)
    z0 = wp.frame.origin[2]
    for k, o in enumerate(plan.scene.objects):
        for pose, style in ((o.start, "-"), (o.goal, "--")):
            xy = _outline(plan, wp.frame, k, pose)
            xy = np.vstack([xy, xy[:1]])
            top = z0 + wp.heights[str(o.id)]
            ax.plot(xy[:, 0], xy[:, 1], np.full(len(xy), top), style, color=colors[k], lw=0.9)
    here = wp.home
    idx = plan.scene.index
    for a in wp.actions:
        for s in a.stages:
            if here is not None:
                carrying = s.name in ("lift", "transfer") or (
                    s.name == "descend" and s is a.stages[5])
                c = colors[idx[a.object]] if carrying else (0.55, 0.55, 0.55, 1.0)
                ax.plot([here[0], s.pose[0]], [here[1], s.pose[1]], [here[2], s.pose[2]],
                        color=c, lw=2.0 if carrying else 1.0)
            here = s.pose
        g = a.stage("grasp").pose
        ax.text(g[0], g[1], g[2] + 0.01, str(a.step), fontsize=7)
    if wp.home is not None and here is not None:
        ax.plot([here[0], wp.home[0]], [here[1], wp.home[1]], [here[2], wp.home[2]],
                color=(0.55, 0.55, 0.55, 1.0), lw=1.0)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    xs = [s.pose[0] for a in wp.actions for s in a.stages] or [0.0]
    ys = [s.pose[1] for a in wp.actions for s in a.stages] or [0.0]
    zs = [s.pose[2] for a in wp.actions for s in a.stages] or [z0]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1e-9)
    ax.set_box_aspect((1.0, (max(ys) - min(ys)) / span or 1.0,
                       max(0.25, (max(zs) - z0) / span)))
    ax.set_zlim(z0, max(zs))
    ax.view_init(elev=28, azim=-60)
    ax.set_title(f"tool path: {len(wp.actions)} actions, cycle {wp.cycle_time_s:.1f} s",
                 fontsize=10)
    return ax
