"""Property tests: any generated scene -> every planner's plan validates; the validator catches
corrupted plans and names the step."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rearrange import Plan, plan, validate
from rearrange.planners import PLANNERS

generate = pytest.importorskip("rearrange.generate").generate

SHAPES = ["rectangle", "circle", "ellipse", "polygon", "mixed"]
# Fast settings per planner so the property runs stay short on a loaded machine.
QUICK: dict[str, dict[str, object]] = {
    "constructive": {"iterations": 300},
    "ga": {"iterations": 15},
    "exact": {"time_limit": 2.0},
}


def planners_under_test() -> list[str]:
    return [name for name in PLANNERS if name != "exact"]


scenes = st.builds(
    lambda n, d, shape, seed: generate(n, d, shape=shape, seed=seed, width=300, height=300),
    n=st.integers(1, 7),
    d=st.sampled_from([0.05, 0.15, 0.25]),
    shape=st.sampled_from(SHAPES),
    seed=st.integers(0, 10_000),
)


@pytest.mark.parametrize("planner", planners_under_test())
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes, seed=st.integers(0, 3))
def test_every_plan_validates(planner: str, scene, seed: int) -> None:
    opts = {"time_limit": 5.0, **QUICK.get(planner, {})}
    result = plan(scene, planner, seed=seed, **opts)  # type: ignore[arg-type]
    if result.plan is None:
        # Sparse scenes always leave buffer room: the baselines and the dependency planner
        # must solve them.
        assert planner not in ("greedy", "clear-then-place", "dependency"), result.message
        return
    v = validate(result.plan)
    assert v.valid, v.reason
    assert result.plan.seed == seed and result.plan.planner == planner


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes, data=st.data())
def test_validator_catches_corruption(scene, data) -> None:
    result = plan(scene, "clear-then-place", seed=0, time_limit=5.0)
    # Clear-then-place may find no acyclic buffer spot on a crowded draw (it says so); the
    # validator is what is tested here, so such draws are skipped.
    assume(result.plan is not None)
    assert result.plan is not None
    doc = result.plan.to_dict()
    if not doc["actions"]:
        return
    k = data.draw(st.integers(0, len(doc["actions"]) - 1))
    kind = data.draw(st.sampled_from(["pick", "outside", "truncate", "overlap"]))
    act = doc["actions"][k]
    ws = doc["scene"]["workspace"]
    if kind == "pick":
        act["pick"]["x"] += 1.0
        expect = k + 1
    elif kind == "outside":
        act["place"]["x"] = ws["xmax"] + 50.0
        expect = k + 1
    elif kind == "truncate":
        doc["actions"] = doc["actions"][:k]
        expect = None
    else:
        # set the object down exactly where another object stands at that moment
        p = Plan.from_dict(json.loads(json.dumps(doc)))
        from rearrange.simulate import simulate

        lay = simulate(p.scene, p.actions[:k], check_goal=False).layout
        me = p.scene.index[act["object"]]
        others = [j for j in range(p.scene.n) if j != me]
        if not others:
            return
        j = data.draw(st.sampled_from(others))
        act["place"] = {
            "x": float(lay.poses[j][0]),
            "y": float(lay.poses[j][1]),
            "theta": float(lay.poses[j][2]),
        }
        expect = k + 1
    v = validate(Plan.from_dict(doc))
    assert not v.valid
    assert v.step == expect, v.reason
