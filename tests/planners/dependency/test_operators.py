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
    sample_around,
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


def test_sample_around_draws_what_one_normal_call_per_ring_and_a_uniform_call_draw() -> None:
    """The vectorised draw gives exactly the numbers (and leaves the generator in exactly the
    state) of the plain calls: ``normal`` per attractor and ring, ``uniform``, ``integers``."""
    from rearrange.planners.dependency.operators import RING_SCALES

    att = np.array([[1.0, 2.0], [50.0, -3.0], [7.5, 7.5]])
    bounds = (-10.0, 0.0, 90.0, 40.0)
    for thetas, per, uniform in (([0.0], 5, 7), ([0.0, 90.0, 33.0], 3, 0), ([12.0, 5.0], 0, 9)):
        got_rng, ref_rng = np.random.default_rng(11), np.random.default_rng(11)
        got = sample_around(got_rng, att, 2.5, thetas, per, bounds, uniform=uniform)
        xy = [ref_rng.normal(a, s * 2.5, size=(per, 2)) for a in att for s in RING_SCALES]
        xy.append(ref_rng.uniform(bounds[:2], bounds[2:], size=(uniform, 2)))
        ref = np.vstack(xy)
        th = (np.full(len(ref), thetas[0]) if len(thetas) == 1
              else np.asarray(thetas)[ref_rng.integers(0, len(thetas), size=len(ref))])
        assert got.shape == (len(att) * len(RING_SCALES) * per + uniform, 3)
        assert np.array_equal(got, np.column_stack([ref, th]))
        assert got_rng.random() == ref_rng.random()
