"""Actions and the immutable, self-contained plan (contract: ``rearrange-plan/1``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from rearrange.errors import InputError, check_format, parse_model
from rearrange.geometry import Pose
from rearrange.io import read_json, write_json
from rearrange.metrics import plan_metrics
from rearrange.scene import ObjectId, Scene

PLAN_FORMAT: Literal["rearrange-plan/1"] = "rearrange-plan/1"


class Action(BaseModel):
    """One pick-and-place (paper, Definition 1): pick ``object`` at ``pick``, set it at ``place``.

    Whether it goes to the goal or a buffer is derived from the scene (see :meth:`Plan.targets`);
    a ``to`` key in a file is accepted and recomputed on save.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")
    object: ObjectId
    pick: Pose
    place: Pose

    @model_validator(mode="before")
    @classmethod
    def _drop_to(cls, data: Any) -> Any:
        if isinstance(data, dict) and "to" in data:
            if data["to"] not in ("goal", "buffer"):
                raise InputError("to", "must be 'goal' or 'buffer'")
            data = {k: v for k, v in data.items() if k != "to"}
        return data


class Plan(BaseModel):
    """A sequence of actions with the scene it was planned for, who planned it and how."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    format: Literal["rearrange-plan/1"] = PLAN_FORMAT
    planner: str = ""
    seed: int | None = None
    parameters: dict[str, Any] = Field(default_factory=dict)
    scene: Scene
    actions: tuple[Action, ...] = ()
    planning_time_s: float | None = None

    @model_validator(mode="before")
    @classmethod
    def _metrics(cls, data: Any) -> Any:
        # Metrics in a file are derived data: only the planning time cannot be recomputed.
        if isinstance(data, dict) and "metrics" in data:
            data = dict(data)
            m = data.pop("metrics")
            if isinstance(m, dict) and isinstance(m.get("planning_time_s"), int | float):
                data.setdefault("planning_time_s", float(m["planning_time_s"]))
        return data

    @classmethod
    def from_dict(cls, data: Any, source: str | None = None) -> Plan:
        """Build a plan from parsed JSON; errors are :class:`InputError` naming the field."""
        return parse_model(cls, data, source)

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan file."""
        data = read_json(path)
        check_format(data, PLAN_FORMAT, str(path))
        return cls.from_dict(data, str(path))

    def targets(self) -> list[str]:
        """``"goal"`` or ``"buffer"`` per action: goal when the place pose is the object's goal."""
        out = []
        for a in self.actions:
            k = self.scene.index.get(a.object)
            is_goal = k is not None and self.scene.is_goal_pose(k, a.place)
            out.append("goal" if is_goal else "buffer")
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with ``to`` per action and the metrics recomputed."""
        actions = []
        for a, to in zip(self.actions, self.targets(), strict=True):
            d = a.model_dump(mode="json")
            d["to"] = to
            actions.append(d)
        out: dict[str, Any] = {"format": PLAN_FORMAT, "planner": self.planner}
        if self.seed is not None:
            out["seed"] = self.seed
        out["parameters"] = self.parameters
        out["scene"] = self.scene.to_dict()
        out["actions"] = actions
        metrics = plan_metrics(self).as_dict()
        if self.planning_time_s is not None:
            metrics["planning_time_s"] = round(self.planning_time_s, 4)
        out["metrics"] = metrics
        return out

    def save(self, path: str | Path) -> None:
        """Write the plan atomically."""
        write_json(path, self.to_dict())

    def __len__(self) -> int:
        return len(self.actions)
