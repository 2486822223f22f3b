"""The dependency planner's improvement operators (operators.py): reorder, relocate, collapse,
perturb and merge visits keep plans valid and never make them worse."""

from __future__ import annotations

import numpy as np
import pytest
from dependency_support import valid, walked_scene

from rearrange import Scene
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.operators import (
    collapse,
    merge_visits,
    perturb,
    relocate,
    reorder,
)
from rearrange.planners.dependency.schedule import cost_key


@pytest.fixture
def walked() -> tuple[Scene, Instance, list]:
    return walked_scene()


def test_reorder_relocate_collapse_keep_plans_valid_and_never_worse(walked) -> None:
    scene, inst, moves = walked
    rng = np.random.default_rng(1)
    before = cost_key(inst, moves)
    for step in (lambda m: reorder(inst, m, 5.0), lambda m: relocate(inst, m, rng),
                 lambda m: collapse(inst, m), lambda m: merge_visits(inst, m, rng)):
        after = step(moves)
        assert valid(scene, after)
        assert cost_key(inst, after) <= before
        moves, before = after, cost_key(inst, after)


def test_perturbed_orders_stay_valid(walked) -> None:
    scene, inst, moves = walked
    rng = np.random.default_rng(2)
    for _ in range(5):
        kicked = perturb(inst, moves, rng, 6)
        assert sorted(kicked) == sorted(moves)
        assert valid(scene, kicked)


def test_collapse_drops_a_needless_buffer_visit(trivial: Scene) -> None:
    inst = Instance(trivial)
    moves = [(0, (50.0, 50.0, 0.0)), (0, (80.0, 80.0, 0.0)), (1, (80.0, 10.0, 0.0))]
    assert valid(trivial, moves)
    out = collapse(inst, moves)
    assert len(out) == 2 and valid(trivial, out)


def test_two_buffer_visits_in_a_row_become_one(trivial: Scene) -> None:
    inst = Instance(trivial)
    moves = [(0, (50.0, 50.0, 0.0)), (0, (50.0, 20.0, 0.0)), (0, (80.0, 80.0, 0.0)),
             (1, (80.0, 10.0, 0.0))]
    assert valid(trivial, moves)
    merged = merge_visits(inst, moves, np.random.default_rng(0))
    assert len(merged) == 3 and valid(trivial, merged)
    assert len(collapse(inst, merged)) == 2
