"""The dependency planner's complete search over a fixed candidate set (search.py)."""

from __future__ import annotations

import time

import numpy as np
from dependency_support import valid

from conftest import rect, scene_of
from rearrange import Scene
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.search import candidates, search


def test_candidate_search_solves_small_scenes(cycle3: Scene, swap_pair: Scene) -> None:
    for scene in (cycle3, swap_pair):
        inst = Instance(scene)
        cands = candidates(inst, np.random.default_rng(0), 16, 6)
        res = search(inst, cands, time.perf_counter() + 5)
        assert res.moves is not None and valid(scene, res.moves)


def test_candidate_search_exhausts_a_jammed_scene() -> None:
    scene = scene_of([rect("a", 50, 50, (25, 25), (75, 25)),
                      rect("b", 50, 50, (75, 25), (25, 25))], size=100)
    scene = scene.replace(workspace={"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 50})
    inst = Instance(scene)
    res = search(inst, candidates(inst, np.random.default_rng(0), 16, 6), time.perf_counter() + 5)
    assert res.moves is None and res.exhausted
