"""Small named scenes shared by the tests."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

from rearrange import Plan, Result, Scene, validate

DATA = Path(__file__).parent / "data"

# MuJoCo picks its OpenGL backend when first imported (by any test module): headless EGL unless
# the environment says otherwise, as rearrange.physics does.
os.environ.setdefault("MUJOCO_GL", "egl")

# Property tests draw the same examples on every run (a red CI must mean a real change, never a
# new random draw); `HYPOTHESIS_PROFILE=explore pytest` searches with fresh random examples.
settings.register_profile("repeatable", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


def rect(
    obj_id: Any, w: float, h: float, start: tuple[float, ...], goal: tuple[float, ...]
) -> dict[str, Any]:
    """An object dict with a rectangle footprint."""

    def pose(p: tuple[float, ...]) -> dict[str, float]:
        return {"x": p[0], "y": p[1], "theta": p[2] if len(p) > 2 else 0.0}

    return {
        "id": obj_id,
        "shape": {"type": "rectangle", "width": w, "height": h},
        "start": pose(start),
        "goal": pose(goal),
    }


def scene_of(objects: list[dict[str, Any]], size: float = 100.0, **extra: Any) -> Scene:
    """A scene in a ``size`` x ``size`` workspace."""
    return Scene.from_dict(
        {
            "workspace": {"xmin": 0, "ymin": 0, "xmax": size, "ymax": size},
            "objects": objects,
            **extra,
        }
    )


def check(result: Result) -> None:
    """The planner solved it and its plan passes the validator."""
    assert result.solved, result.message
    assert result.plan is not None
    v = validate(result.plan)
    assert v.valid, v.reason


@pytest.fixture
def example() -> Scene:
    """The bundled example (paper, Fig. 1)."""
    return Scene.load(DATA / "paper-fig1.json")


@pytest.fixture
def table4() -> Plan:
    """The paper's Table 4 plan on the bundled example."""
    return Plan.load(DATA / "paper-table4-plan.json")


@pytest.fixture
def swap_pair() -> Scene:
    """Two squares that must swap places: one buffer move is needed."""
    return scene_of([rect("a", 20, 20, (30, 50), (70, 50)), rect("b", 20, 20, (70, 50), (30, 50))])


@pytest.fixture
def trivial() -> Scene:
    """Two objects whose goals are free: no buffer needed."""
    return scene_of([rect(1, 10, 10, (10, 10), (80, 80)), rect(2, 10, 10, (10, 80), (80, 10))])


@pytest.fixture
def cycle3() -> Scene:
    """Three squares on a line rotating places: a 3-cycle, one buffer move."""
    return scene_of(
        [
            rect(1, 20, 20, (20, 50), (50, 50)),
            rect(2, 20, 20, (50, 50), (80, 50)),
            rect(3, 20, 20, (80, 50), (20, 50)),
        ]
    )


@pytest.fixture
def done() -> Scene:
    """Every object already at its goal: the empty plan is valid."""
    return scene_of([rect(1, 10, 10, (10, 10), (10, 10))])
