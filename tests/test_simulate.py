"""simulate: the one place where the rules of an action live; a refused action changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import rect, scene_of
from rearrange import Plan, Scene
from rearrange.plans import Action
from rearrange.simulate import Reason, apply, at_pose, check, simulate


@pytest.fixture
def pair() -> Scene:
    # a at (20, 50) wants (80, 50); b sits at (50, 50) and wants (50, 20).
    return scene_of([rect("a", 10, 10, (20, 50), (80, 50)), rect("b", 10, 10, (50, 50), (50, 20))])


def test_at_pose_uses_the_contracts_tolerances() -> None:
    here = np.array([10.0, 20.0, 359.9995])
    assert at_pose(here, (10.0009, 19.9991, -0.0004))  # angles compared mod 360
    assert not at_pose(here, (10.0011, 20.0, 0.0))
    assert not at_pose(here, (10.0, 20.0, 0.01))


def test_apply_moves_the_object_or_leaves_the_layout_alone(pair: Scene) -> None:
    lay = pair.layout()
    before = lay.poses.copy()
    why = apply(pair, lay, 0, (20, 50, 0), (50, 50, 0))  # onto b
    assert why is not None and "overlaps object 'b'" in why
    assert (lay.poses == before).all()
    assert apply(pair, lay, 0, (20, 50, 0), (80, 50, 0)) is None
    assert tuple(lay.poses[0]) == (80.0, 50.0, 0.0)


@pytest.mark.parametrize(("pick", "place", "kind"), [
    ((21, 50, 0), (80, 50, 0), Reason.NOT_AT_PICK),
    ((20, 50, 0), (50, 50, 0), Reason.HITS_OBJECT),
    ((20, 50, 0), (98, 50, 0), Reason.OUTSIDE_WORKSPACE),
])
def test_check_names_the_broken_rule(pair: Scene, pick: tuple, place: tuple,
                                     kind: Reason) -> None:
    broken = check(pair, pair.layout(), 0, pick, place)
    assert broken is not None and broken[0] is kind and broken[1]


def test_obstacles_count(pair: Scene) -> None:
    walled = pair.replace(obstacles=[{"shape": {"type": "rectangle", "width": 4, "height": 4},
                                      "pose": {"x": 35, "y": 80}}])
    broken = check(walled, walled.layout(), 0, (20, 50, 0), (35, 80, 0))  # a buffer spot
    assert broken is not None and broken[0] is Reason.HITS_OBSTACLE


def test_simulate_runs_in_order_and_checks_the_goals(pair: Scene) -> None:
    a, b = pair.objects
    good = (Action(object="b", pick=b.start, place=b.goal),
            Action(object="a", pick=a.start, place=a.goal))
    sim = simulate(pair, good)
    assert sim.failure is None and sim.steps == 2
    assert Plan(scene=pair, actions=good).targets() == ["goal", "goal"]
    half = simulate(pair, good[:1])
    assert half.failure is not None and half.failure.kind is Reason.NOT_AT_GOAL
    assert half.failure.step is None and half.steps == 1
    assert simulate(pair, good[:1], check_goal=False).failure is None
    unknown = simulate(pair, (Action(object="z", pick=a.start, place=a.goal),))
    assert unknown.failure is not None and unknown.failure.kind is Reason.UNKNOWN_OBJECT
    assert str(unknown.failure).startswith("step 1 (object 'z'): no object with this id")
