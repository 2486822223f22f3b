"""What the dependency planner derives once from a scene (instance.py): its fast overlap test
errs only towards conflict."""

from __future__ import annotations

import itertools

import numpy as np

from rearrange.generate import generate
from rearrange.planners.dependency.instance import Instance, pair_conflicts


def test_fast_overlap_test_errs_only_towards_conflict() -> None:
    from rearrange.placement import conflicts

    scene = generate(6, 0.3, "mixed", 7)
    inst = Instance(scene)
    rng = np.random.default_rng(3)
    k = len(scene.objects)
    obj = np.repeat(np.arange(k), 40)
    poses = np.column_stack([rng.uniform(100, 900, (len(obj), 2)),
                             rng.uniform(0, 360, len(obj))])
    geoms = np.array([inst.footprint(int(o), p) for o, p in zip(obj, poses, strict=True)])
    a, b = np.array(list(itertools.combinations(range(len(obj)), 2))).T
    a, b = a[obj[a] != obj[b]], b[obj[a] != obj[b]]
    fast = pair_conflicts(inst, obj[a], poses[a], geoms[a], obj[b], poses[b], geoms[b])
    exact = conflicts(inst.prints(obj[a], poses[a], geoms[a]),
                      inst.prints(obj[b], poses[b], geoms[b]), 0.0)
    assert not np.any(exact & ~fast)
    assert np.mean(fast == exact) > 0.99
