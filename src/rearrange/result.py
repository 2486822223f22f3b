"""The outcome of a planner run: status, plan, cost, per-iteration statistics, runtime."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from rearrange.plan import Plan


class Status(StrEnum):
    """What a planner could say of its answer."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    NO_PLAN = "no plan found"
    INFEASIBLE = "proven infeasible"
    TIMEOUT = "timeout"

    @property
    def solved(self) -> bool:
        """True when there is a plan."""
        return self in (Status.OPTIMAL, Status.FEASIBLE)


@dataclass
class Result:
    """A planner's answer. ``plan`` is None unless ``status.solved``.

    ``stats`` holds one dict per iteration (e.g. ``{"best": ..., "mean": ...}``) for convergence
    plots; ``info`` holds planner-specific facts (candidate sets, proven gaps, reasons).
    """

    status: Status
    plan: Plan | None
    cost: float = math.inf
    runtime: float = 0.0
    iterations: int = 0
    message: str = ""
    stats: list[dict[str, float]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        """True when a plan was found."""
        return self.plan is not None and self.status.solved

    def summary(self) -> str:
        """One paragraph for humans."""
        from rearrange.metrics import plan_metrics

        lines = [f"status: {self.status.value}"]
        if self.plan is not None:
            m = plan_metrics(self.plan)
            lines.append(
                f"actions: {m.actions} ({m.buffer_moves} to buffers), "
                f"path_length: {m.path_length:.2f} (loaded {m.loaded_path:.2f}, "
                f"empty {m.empty_path:.2f})"
            )
        lines.append(f"runtime: {self.runtime:.3f} s, iterations: {self.iterations}")
        if self.message:
            lines.append(self.message)
        return "\n".join(lines)
