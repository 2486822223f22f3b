"""Stopping criteria for anytime planners: small callables composed with :class:`AnyOf`.

A criterion is called once per iteration with the best cost so far and answers "stop now?". The
clock of a time limit starts when the criterion is built (``rearrange.plan`` builds it right
before the planner starts), so a planner's set-up work counts against its budget too.

Anytime planners also tell the criterion of every better plan they find (:func:`notify`): a
criterion with an ``improved(plan)`` method hears of it (:class:`OnImprovement` passes it to a
callback, ``rearrange.plan(on_plan=...)``), wrappers pass it on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from typing import Any, Protocol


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

    def improved(self, plan: Any) -> None:
        """Pass a better plan on to every criterion that listens (:func:`notify`)."""
        for c in self.criteria:
            notify(c, plan)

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


def notify(stop: Stop, plan: Any) -> None:
    """Tell ``stop`` of a better valid plan (a :class:`rearrange.plans.Plan`), when it listens
    (has an ``improved`` method); planners call this for every improvement they keep."""
    fn = getattr(stop, "improved", None)
    if callable(fn):
        fn(plan)


class OnImprovement:
    """Wraps a criterion; ``callback(plan, seconds)`` hears of every better plan, with the
    seconds since this wrapper was built."""

    def __init__(self, inner: Stop, callback: Callable[[Any, float], None]):
        self.inner, self.callback = inner, callback
        self._start = time.perf_counter()

    def __call__(self, best_cost: float) -> bool:
        return bool(self.inner(best_cost))

    def remaining(self) -> float:
        """Seconds left on the wrapped criterion's clock."""
        return remaining(self.inner)

    def improved(self, plan: Any) -> None:
        """Report ``plan`` to the callback, then to the wrapped criterion."""
        self.callback(plan, time.perf_counter() - self._start)
        notify(self.inner, plan)


def make_stop(time_limit: float | None = None, iterations: int | None = None) -> Stop:
    """The usual criterion: a time limit and/or an iteration cap (neither: never stops)."""
    parts: list[Stop] = []
    if time_limit is not None:
        parts.append(MaxRuntime(time_limit))
    if iterations is not None:
        parts.append(MaxIterations(iterations))
    return AnyOf(parts)
