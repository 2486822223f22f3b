"""The reversed scene: start and goal swapped, nothing else."""

from __future__ import annotations

import numpy as np

from rearrange.generate import generate
from rearrange.planners.dependency.reverse import reversed_scene


def test_reversed_scene_swaps_start_and_goal_only() -> None:
    sc = generate(5, 0.4, "mixed", 3)
    rev = reversed_scene(sc)
    assert np.array_equal(rev.starts, sc.goals) and np.array_equal(rev.goals, sc.starts)
    assert [o.id for o in rev.objects] == [o.id for o in sc.objects]
    assert [o.shape for o in rev.objects] == [o.shape for o in sc.objects]
    assert reversed_scene(rev).model_dump() == sc.model_dump()
