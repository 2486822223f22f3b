"""Plan metrics (contract, "Metrics"): the tool path and its parts, counts, ``direct_path``.

The lower bounds plans are reported against live in :mod:`rearrange.bounds`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from rearrange.scene import Scene


class PlanLike(Protocol):
    """What :func:`plan_metrics` reads of a plan (a :class:`~rearrange.plans.Plan`); a protocol,
    so that this module does not import the plan module, which imports it."""

    @property
    def scene(self) -> Scene: ...

    @property
    def actions(self) -> Sequence[Any]: ...


@dataclass(frozen=True)
class PlanMetrics:
    """Path lengths and counts of one plan."""

    path_length: float
    loaded_path: float
    empty_path: float
    actions: int
    buffer_moves: int

    def as_dict(self) -> dict[str, float | int]:
        """The contract's ``metrics`` keys (lengths rounded to 1e-6)."""
        return {
            "path_length": round(self.path_length, 6),
            "loaded_path": round(self.loaded_path, 6),
            "empty_path": round(self.empty_path, 6),
            "actions": self.actions,
            "buffer_moves": self.buffer_moves,
        }


def tool_path(
    picks: NDArray[np.float64], places: NDArray[np.float64], home: Sequence[float] | None = None
) -> tuple[float, float]:
    """``(loaded, empty)`` path of a tool visiting ``picks[k] -> places[k]`` in order.

    ``picks`` and ``places`` are ``(m, 2+)`` arrays (only x, y are used).
    """
    if len(picks) == 0:
        return 0.0, 0.0
    a = np.asarray(picks, dtype=float)[:, :2]
    b = np.asarray(places, dtype=float)[:, :2]
    loaded = float(np.hypot(*(b - a).T).sum())
    empty = float(np.hypot(*(a[1:] - b[:-1]).T).sum()) if len(a) > 1 else 0.0
    if home is not None:
        h = np.asarray(home, dtype=float)[:2]
        empty += float(np.hypot(*(a[0] - h)) + np.hypot(*(b[-1] - h)))
    return loaded, empty


def plan_metrics(plan: PlanLike, scene: Scene | None = None) -> PlanMetrics:
    """Metrics of ``plan`` (against ``scene``, default the plan's own)."""
    sc = plan.scene if scene is None else scene
    picks = np.array([[a.pick.x, a.pick.y] for a in plan.actions]).reshape(-1, 2)
    places = np.array([[a.place.x, a.place.y] for a in plan.actions]).reshape(-1, 2)
    home = (sc.home.x, sc.home.y) if sc.home is not None else None
    loaded, empty = tool_path(picks, places, home)
    goal = 0
    for a in plan.actions:
        k = sc.index.get(a.object)
        if k is not None and sc.is_goal_pose(k, a.place):
            goal += 1
    n = len(plan.actions)
    return PlanMetrics(loaded + empty, loaded, empty, n, n - goal)


def direct_path(scene: Scene) -> float:
    """Sum of start-goal distances of misplaced objects: a lower bound on any loaded path.

    With interchangeable objects (a class) the sum over the class is that of the optimal
    assignment of its objects to its goal poses; an object without a goal counts 0
    (docs/variants.md has the proof that this stays a lower bound)."""
    if not {"class", "no-goal"} & scene.variants:
        d = scene.goals[:, :2] - scene.starts[:, :2]
        return float(np.hypot(d[:, 0], d[:, 1])[scene.misplaced].sum())
    from scipy.optimize import linear_sum_assignment

    total = 0.0
    for members, owners in scene.groups:
        if not owners:
            continue
        s = scene.starts[list(members), :2]
        g = scene.goals[list(owners), :2]
        cost = np.hypot(s[:, None, 0] - g[None, :, 0], s[:, None, 1] - g[None, :, 1])
        rows, cols = linear_sum_assignment(cost)
        total += float(cost[rows, cols].sum())
    return total
