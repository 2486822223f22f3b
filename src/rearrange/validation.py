"""Plan validation, built on :mod:`rearrange.simulate` so the two can never disagree."""

from __future__ import annotations

from dataclasses import dataclass

from rearrange.metrics import PlanMetrics, plan_metrics
from rearrange.plans import Plan
from rearrange.scene import Scene
from rearrange.simulate import Failure, Reason, simulate


@dataclass(frozen=True)
class Validation:
    """Result of :func:`validate`: ``valid``, the first failure (step and reason) and metrics."""

    valid: bool
    failure: Failure | None
    metrics: PlanMetrics

    @property
    def kind(self) -> Reason | None:
        """The broken rule (None when valid)."""
        return self.failure.kind if self.failure else None

    @property
    def step(self) -> int | None:
        """1-based failing step (None when valid or when only the goal check failed)."""
        return self.failure.step if self.failure else None

    @property
    def reason(self) -> str:
        """Human-readable reason, empty when valid."""
        return str(self.failure) if self.failure else ""

    def __bool__(self) -> bool:
        return self.valid


def validate(plan: Plan, scene: Scene | None = None) -> Validation:
    """Check ``plan`` against ``scene`` (default: the scene the plan carries)."""
    sc = plan.scene if scene is None else scene
    sim = simulate(sc, plan.actions)
    return Validation(sim.failure is None, sim.failure, plan_metrics(plan, sc))
