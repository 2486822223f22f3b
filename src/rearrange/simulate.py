"""The one place where the rules of an action live (contract, "A valid plan").

An action picks an object at its current pose, lifts it above the others (transit is above the
plane, so only placements can collide) and sets it down. :func:`apply` checks and performs one
action on a :class:`~rearrange.geometry.Layout`; :func:`simulate` runs a whole action list from the
start poses. The validator and every planner go through these two functions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from rearrange.geometry import Layout
from rearrange.placement import same_pose
from rearrange.plans import Action
from rearrange.scene import Scene


class Reason(StrEnum):
    """Which rule of a valid plan (contract, "A valid plan") an action or the end state breaks."""

    UNKNOWN_OBJECT = "unknown object"
    NOT_AT_PICK = "not at pick pose"
    OUTSIDE_WORKSPACE = "outside workspace"
    HITS_OBSTACLE = "hits obstacle"
    HITS_OBJECT = "hits object"
    OUTSIDE_BUFFER_REGION = "outside buffer region"
    HITS_KEEP_OUT = "hits keep-out"
    NOT_AT_GOAL = "not at goal"


@dataclass(frozen=True)
class Failure:
    """Why a plan is not valid: ``step`` is 1-based, or None for the final goal check;
    ``kind`` names the broken rule, ``reason`` says it in words."""

    step: int | None
    object: int | str | None
    reason: str
    kind: Reason

    def __str__(self) -> str:
        where = f"step {self.step}" if self.step is not None else "after the last action"
        who = f" (object {self.object!r})" if self.object is not None and self.step else ""
        return f"{where}{who}: {self.reason}"


def at_pose(actual: np.ndarray, wanted: Sequence[float]) -> bool:
    """Is an object at ``actual`` (x, y, theta) at ``wanted`` within the contract's tolerances?"""
    return same_pose(actual, tuple(wanted))


def _fmt(p: Sequence[float]) -> str:
    return f"(x={p[0]:g}, y={p[1]:g}, theta={p[2]:g})"


def apply(
    scene: Scene, layout: Layout, k: int, pick: Sequence[float], place: Sequence[float]
) -> str | None:
    """Apply "pick object ``k`` at ``pick``, place it at ``place``" to ``layout``.

    Returns None and moves the object when the action is allowed; otherwise returns the reason
    and leaves ``layout`` unchanged.
    """
    broken = check(scene, layout, k, pick, place)
    return None if broken is None else broken[1]


def check(
    scene: Scene, layout: Layout, k: int, pick: Sequence[float], place: Sequence[float]
) -> tuple[Reason, str] | None:
    """:func:`apply`, answering with the broken rule and the reason in words."""
    cur = layout.poses[k]
    if not at_pose(cur, pick):
        return Reason.NOT_AT_PICK, (f"object is not at the pick pose {_fmt(pick)}; "
                                    f"it is at {_fmt(cur)}")
    why = layout.first_conflict(k, place)
    if why is None:
        layout.move(k, place)
        return None
    kind, j = why
    if kind == "workspace":
        return (Reason.OUTSIDE_WORKSPACE,
                f"placed footprint at {_fmt(place)} lies outside the workspace")
    if kind == "region":
        where = ("the workspace or one buffer zone" if scene.buffers_in_workspace
                 else "one buffer zone (buffers_in_workspace is false)")
        return (Reason.OUTSIDE_BUFFER_REGION,
                f"buffer placement at {_fmt(place)} does not lie entirely inside {where}")
    if kind == "keep-out":
        return (Reason.HITS_KEEP_OUT,
                f"buffer placement at {_fmt(place)} overlaps keep_out[{j}]")
    verb = (
        f"is closer than the clearance {scene.clearance:g} to"
        if scene.clearance > 0
        else "overlaps"
    )
    if kind == "obstacle":
        return Reason.HITS_OBSTACLE, f"placed footprint at {_fmt(place)} {verb} obstacle {j}"
    return (Reason.HITS_OBJECT,
            f"placed footprint at {_fmt(place)} {verb} object {scene.objects[j].id!r}")


@dataclass
class Simulation:
    """Outcome of :func:`simulate`: the final layout, the steps done and the first failure."""

    layout: Layout
    steps: int
    failure: Failure | None


def simulate(scene: Scene, actions: Sequence[Action], check_goal: bool = True) -> Simulation:
    """Execute ``actions`` from the start poses; stop at the first action that breaks a rule."""
    layout = scene.layout()
    for step, a in enumerate(actions, start=1):
        k = scene.index.get(a.object)
        if k is None:
            return Simulation(layout, step - 1, Failure(step, a.object, "no object with this id",
                                                        Reason.UNKNOWN_OBJECT))
        broken = check(scene, layout, k, a.pick.as_tuple(), a.place.as_tuple())
        if broken is not None:
            return Simulation(layout, step - 1, Failure(step, a.object, broken[1], broken[0]))
    if check_goal:
        failure = end_failure(scene, layout)
        if failure is not None:
            return Simulation(layout, len(actions), failure)
    return Simulation(layout, len(actions), None)


def end_failure(scene: Scene, layout: Layout) -> Failure | None:
    """Rule 3: every object at its goal pose; with the variants, every goal pose of a class
    holds an object of the class (any matching) and an object without a goal is anywhere."""
    for k, o in enumerate(scene.objects):
        if o.goal is None:
            continue
        g = o.goal.as_tuple()
        if o.class_ is None:
            if not at_pose(layout.poses[k], g):
                return Failure(None, o.id, f"object {o.id!r} is not at its goal pose {_fmt(g)}; "
                                           f"it is at {_fmt(layout.poses[k])}", Reason.NOT_AT_GOAL)
            continue
        if not any(at_pose(layout.poses[j], g) for j in scene.classes[o.class_]):
            return Failure(None, o.id, f"no object of class {o.class_!r} is at the goal pose "
                                       f"{_fmt(g)} (object {o.id!r}'s)", Reason.NOT_AT_GOAL)
    return None
