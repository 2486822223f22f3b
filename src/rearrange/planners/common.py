"""What planners share: turning index-based moves into a checked :class:`Plan` and a Result."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, is_dataclass
from typing import Any

import numpy as np

from rearrange.geometry import Pose
from rearrange.metrics import plan_metrics
from rearrange.plans import Action, Plan
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.simulate import at_pose, simulate

Move = tuple[int, Sequence[float]]


def _pose(scene: Scene, k: int, p: Sequence[float]) -> Pose:
    """The scene's own goal/start Pose when ``p`` means it (exact copies), else a new Pose."""
    o = scene.objects[k]
    if o.goal is not None and at_pose(np.asarray(p, dtype=float), o.goal.as_tuple()):
        return o.goal
    if at_pose(np.asarray(p, dtype=float), o.start.as_tuple()):
        return o.start
    return Pose(x=float(p[0]), y=float(p[1]), theta=float(p[2]))


def build_plan(scene: Scene, moves: Sequence[Move], planner: str, params: Any = None) -> Plan:
    """A plan from ``(object index, place pose)`` moves; pick poses follow from the moves."""
    current = [o.start for o in scene.objects]
    actions = []
    for k, place in moves:
        dest = _pose(scene, k, place)
        actions.append(Action(object=scene.objects[k].id, pick=current[k], place=dest))
        current[k] = dest
    if params is not None and is_dataclass(params) and not isinstance(params, type):
        par = asdict(params)
    else:
        par = dict(params or {})
    return Plan(planner=planner, parameters=par, scene=scene, actions=tuple(actions))


def solved(
    scene: Scene,
    moves: Sequence[Move],
    planner: str,
    params: Any = None,
    status: Status = Status.FEASIBLE,
    **kwargs: Any,
) -> Result:
    """A Result for a finished move list; checked by :func:`simulate` so no planner can return
    an invalid plan (a failure here is a planner bug and is reported as such)."""
    plan = build_plan(scene, moves, planner, params)
    sim = simulate(scene, plan.actions)
    if sim.failure is not None:
        return Result(
            Status.ERROR,
            None,
            message=f"internal error: {planner} built an invalid plan ({sim.failure})",
            **kwargs,
        )
    return Result(status, plan, cost=plan_metrics(plan).path_length, **kwargs)


def failed(message: str, status: Status = Status.NO_PLAN, **kwargs: Any) -> Result:
    """A Result without a plan, saying why."""
    return Result(status, None, message=message, **kwargs)
