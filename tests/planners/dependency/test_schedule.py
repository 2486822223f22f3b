"""The dependency planner's schedules (schedule.py): order constraints reject invalid schedules."""

from __future__ import annotations

from dependency_support import valid

from rearrange import Scene
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.schedule import constraints


def test_constraints_reject_an_invalid_schedule(swap_pair: Scene) -> None:
    inst = Instance(swap_pair)
    # Both objects parked at the same spot at once.
    bad = [(0, (50.0, 80.0, 0.0)), (1, (50.0, 80.0, 0.0)), (0, (70.0, 50.0, 0.0)),
           (1, (30.0, 50.0, 0.0))]
    assert constraints(inst, bad) is None
    good = [(0, (50.0, 80.0, 0.0)), (1, (30.0, 50.0, 0.0)), (0, (70.0, 50.0, 0.0))]
    assert constraints(inst, good) is not None and valid(swap_pair, good)
