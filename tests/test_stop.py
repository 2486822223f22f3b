"""Stopping criteria: what each says when, and how the time budget is seen through wrappers."""

from __future__ import annotations

import math
import time

import pytest

from rearrange.stop import (
    AnyOf,
    MaxIterations,
    MaxRuntime,
    OnImprovement,
    make_stop,
    notify,
    remaining,
)


def test_max_iterations_allows_exactly_that_many() -> None:
    stop = MaxIterations(3)
    assert [stop(math.inf) for _ in range(5)] == [False, False, False, True, True]
    zero = MaxIterations(0)
    assert zero(math.inf)


def test_max_runtime_counts_from_construction() -> None:
    stop = MaxRuntime(0.05)
    assert not stop(math.inf) and 0 < stop.remaining() <= 0.05
    time.sleep(0.06)
    assert stop(math.inf) and stop.remaining() == 0.0


@pytest.mark.parametrize("bad", [(MaxRuntime, 0), (MaxRuntime, -1.0), (MaxIterations, -1)])
def test_bad_limits_are_refused(bad: tuple) -> None:
    cls, value = bad
    with pytest.raises(ValueError):
        cls(value)


def test_any_of_asks_every_criterion_and_stops_on_the_first() -> None:
    a, b = MaxIterations(1), MaxIterations(5)
    stop = AnyOf([a, b])
    assert not stop(math.inf)
    assert stop(math.inf)
    assert a._done == b._done == 2  # both counted both calls
    assert remaining(stop) == math.inf  # no clock inside


def test_remaining_sees_the_tightest_clock_and_wrappers() -> None:
    stop = AnyOf([MaxRuntime(100.0), MaxIterations(3), MaxRuntime(1.0)])
    assert 0 < remaining(stop) <= 1.0

    class Wrapper:  # e.g. a progress bar around a criterion
        def __init__(self, inner: AnyOf):
            self.inner = inner

        def __call__(self, best_cost: float) -> bool:
            return self.inner(best_cost)

        def remaining(self) -> float:
            return remaining(self.inner)

    assert 0 < remaining(Wrapper(stop)) <= 1.0
    assert remaining(lambda best: False) == math.inf


def test_make_stop() -> None:
    never = make_stop()
    assert not any(never(1.0) for _ in range(100)) and remaining(never) == math.inf
    capped = make_stop(iterations=2)
    assert [capped(1.0) for _ in range(3)] == [False, False, True]
    both = make_stop(time_limit=50.0, iterations=1)
    assert 0 < remaining(both) <= 50.0 and not both(1.0) and both(1.0)


def test_notify_reaches_listeners_through_wrappers() -> None:
    heard: list[tuple[object, float]] = []
    inner = MaxIterations(5)
    crit = AnyOf([OnImprovement(AnyOf([inner]), lambda p, s: heard.append((p, s))),
                  MaxIterations(9)])
    notify(crit, "plan-a")
    notify(crit, "plan-b")
    notify(MaxIterations(1), "nobody listens")  # a criterion without ``improved`` is skipped
    assert [p for p, _ in heard] == ["plan-a", "plan-b"]
    assert 0 <= heard[0][1] <= heard[1][1]
    assert not crit(0.0)  # the wrapper still answers with the criterion it wraps
