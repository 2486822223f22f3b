"""Stopping criteria for anytime planners: small callables composed with :class:`AnyOf`.

A criterion is called once per iteration with the best cost so far and answers "stop now?". The
clock of a time limit starts when the criterion is built (``rearrange.plan`` builds it right
before the planner starts), so a planner's set-up work counts against its budget too.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from typing import Protocol


class Stop(Protocol):
    """``stop(best_cost) -> bool``: called once per iteration."""

    def __call__(self, best_cost: float) -> bool:
        """True when the planner should stop."""
        ...


class MaxRuntime:
    """Stop after ``seconds`` of wall-clock time, counted from construction."""

    def __init__(self, seconds: float):
        if not seconds > 0:
            raise ValueError("seconds must be > 0")
        self.seconds = float(seconds)
        self._start = time.perf_counter()

    def __call__(self, best_cost: float) -> bool:
        return time.perf_counter() - self._start >= self.seconds

    def remaining(self) -> float:
        """Seconds left."""
        return max(0.0, self.seconds - (time.perf_counter() - self._start))


class MaxIterations:
    """Stop after ``iterations`` calls."""

    def __init__(self, iterations: int):
        if iterations < 0:
            raise ValueError("iterations must be >= 0")
        self.iterations = int(iterations)
        self._done = 0

    def __call__(self, best_cost: float) -> bool:
        self._done += 1
        return self._done > self.iterations


class AnyOf:
    """Stop as soon as any of the criteria says so (all are called every time)."""

    def __init__(self, criteria: Iterable[Stop]):
        self.criteria = tuple(criteria)

    def __call__(self, best_cost: float) -> bool:
        answers = [c(best_cost) for c in self.criteria]
        return any(answers)

    def remaining(self) -> float:
        """Seconds left of the tightest time limit inside (infinity when there is none)."""
        return min((remaining(c) for c in self.criteria), default=math.inf)


def remaining(stop: Stop) -> float:
    """Seconds left on ``stop``'s clock (infinity when it has no time limit).

    Any criterion with a ``remaining()`` method takes part, so wrappers (e.g. a progress bar
    around a criterion) keep the time budget visible to planners.
    """
    fn = getattr(stop, "remaining", None)
    return float(fn()) if callable(fn) else math.inf


def make_stop(time_limit: float | None = None, iterations: int | None = None) -> Stop:
    """The usual criterion: a time limit and/or an iteration cap (neither: never stops)."""
    parts: list[Stop] = []
    if time_limit is not None:
        parts.append(MaxRuntime(time_limit))
    if iterations is not None:
        parts.append(MaxIterations(iterations))
    return AnyOf(parts)
