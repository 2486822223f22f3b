"""Figures: scenes, plans, step-by-step plans and the experiments' charts (matplotlib, Agg).

matplotlib is imported here and nowhere else in the package; figures are plain
:class:`~matplotlib.figure.Figure` objects with an Agg canvas, never pyplot's global state, so
drawing is safe in worker processes and leaves nothing behind.
"""

from __future__ import annotations

from rearrange.plotting.charts import bars, boxplots, convergence, heatmap, solution_traces
from rearrange.plotting.scene import (
    draw_plan,
    draw_plan_steps,
    draw_scene,
    new_axes,
    object_colors,
    plan_states,
    plan_title,
    png_bytes,
    render,
    save,
)

__all__ = [
    "bars",
    "boxplots",
    "convergence",
    "draw_plan",
    "draw_plan_steps",
    "draw_scene",
    "heatmap",
    "new_axes",
    "object_colors",
    "plan_states",
    "plan_title",
    "png_bytes",
    "render",
    "save",
    "solution_traces",
]
