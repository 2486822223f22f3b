"""The outcome of a planner run: status, plan, cost, per-iteration statistics, runtime."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from rearrange.plans import Plan


class Status(StrEnum):
    """How a planner run ended: the contract's outcome vocabulary ("Outcomes").

    ``OPTIMAL`` and ``FEASIBLE`` come with a plan; ``INFEASIBLE`` is a proof that no valid plan
    exists at all; ``NO_PLAN`` claims nothing (gave up, ran out of time or iterations, or no plan
    over the planner's own candidates); ``UNSUPPORTED`` means the planner does not handle this
    scene; ``ERROR`` is a planner bug caught (e.g. a plan the simulator rejects).
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    NO_PLAN = "no plan found"
    UNSUPPORTED = "unsupported"
    ERROR = "internal error"

    @property
    def solved(self) -> bool:
        """True when there is a plan."""
        return self in (Status.OPTIMAL, Status.FEASIBLE)

    @classmethod
    def parse(cls, value: str) -> Status:
        """The status written as ``value``, including the words of older records
        (``"timeout"``, ``"proven infeasible"``, ``"error"``)."""
        return cls(_OLD_WORDS.get(value, value))


#: Status words written by earlier versions, and what they mean now.
_OLD_WORDS = {"timeout": "no plan found", "proven infeasible": "infeasible",
              "error": "internal error"}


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
