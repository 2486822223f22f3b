"""Same code, same plans: every planner's iteration-bound plan on the fixed scenes is the
recorded one (re-record on purpose with ``python -m tests.regression.record``)."""

from __future__ import annotations

from typing import Any

import pytest

from rearrange import Scene

from .cases import GROUPS, build_scenes, group_of, load, planner_names, run

CASES = [(g, name, p) for g in GROUPS for name in load(g)["scenes"] for p in planner_names()]


@pytest.fixture(scope="module")
def built() -> dict[str, Scene]:
    """The fixed scenes as the code builds them today."""
    return build_scenes()


@pytest.mark.parametrize("group", GROUPS)
def test_scenes_are_the_recorded_ones(group: str, built: dict[str, Scene]) -> None:
    recorded = load(group)["scenes"]
    mine = {name: s.to_dict() for name, s in built.items() if group_of(s) == group}
    assert sorted(mine) == sorted(recorded)
    for name, d in recorded.items():
        assert mine[name] == d, f"{name}: the scene builders changed"


def test_every_planner_is_recorded() -> None:
    for g in GROUPS:
        for runs in load(g)["runs"].values():
            assert sorted(runs) == sorted(planner_names())


@pytest.mark.parametrize(("group", "name", "planner"), CASES)
def test_plan_is_the_recorded_one(group: str, name: str, planner: str) -> None:
    data = load(group)
    scene = Scene.from_dict(data["scenes"][name])
    expected: dict[str, Any] = data["runs"][name][planner]
    assert run(scene, planner) == expected
