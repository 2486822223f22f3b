"""The one-call API: the anytime stream of improving plans (``on_plan``)."""

from __future__ import annotations

from rearrange import Plan, plan, validate
from rearrange.generate import generate
from rearrange.metrics import plan_metrics


def key(p: Plan) -> tuple[int, float]:
    m = plan_metrics(p)
    return m.actions, m.path_length


def test_the_stream_is_valid_strictly_improving_and_ends_at_the_result() -> None:
    scene = generate(12, 0.4, "circle", 3)
    stream: list[Plan] = []
    result = plan(scene, "dependency", seed=2, time_limit=None, iterations=12,
                  on_plan=stream.append)
    assert result.plan is not None and stream
    assert all(validate(p).valid for p in stream)
    keys = [key(p) for p in stream]
    assert all(b[0] < a[0] or (b[0] == a[0] and b[1] < a[1]) for a, b in zip(keys, keys[1:]))
    assert stream[-1].actions == result.plan.actions
    times = [p.planning_time_s for p in stream]
    assert all(t is not None for t in times) and times == sorted(times)  # type: ignore[type-var]
    assert {(p.planner, p.seed) for p in stream} == {("dependency", 2)}
    # The first plan comes from the quick construction, before the loop.
    assert result.info["first_plan_s"] is not None


def test_the_stream_does_not_change_the_plan() -> None:
    scene = generate(10, 0.4, "rectangle", 1)
    quiet = plan(scene, "dependency", seed=0, time_limit=None, iterations=8)
    heard = plan(scene, "dependency", seed=0, time_limit=None, iterations=8,
                 on_plan=lambda p: None)
    assert quiet.plan is not None and heard.plan is not None
    assert quiet.plan.actions == heard.plan.actions


def test_a_one_shot_planner_reports_its_plan_once() -> None:
    scene = generate(8, 0.3, "rectangle", 0)
    stream: list[Plan] = []
    result = plan(scene, "greedy", seed=0, on_plan=stream.append)
    assert result.plan is not None
    assert len(stream) == 1 and stream[0].actions == result.plan.actions


def test_a_tiny_time_limit_still_gives_a_valid_plan() -> None:
    # The first construction may overrun the limit by ``first_grace``: a plan, not "no plan".
    for seed in range(3):
        scene = generate(20, 0.4, "circle", seed)
        result = plan(scene, "dependency", seed=0, time_limit=0.01)
        assert result.plan is not None, result.message
        assert validate(result.plan).valid
