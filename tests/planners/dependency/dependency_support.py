"""Shared by the dependency planner's tests: a move list checked by the simulator, and a walked
scene (a first construction that the operators and the walk start from)."""

from __future__ import annotations

import numpy as np

from rearrange import Scene
from rearrange.bounds import minimum_fvs
from rearrange.generate import generate
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.walk import BuildParams, construct
from rearrange.simulate import simulate


def valid(scene: Scene, moves) -> bool:
    from rearrange.planners.common import build_plan

    return simulate(scene, build_plan(scene, moves, "test").actions).failure is None


def walked_scene() -> tuple[Scene, Instance, list]:
    scene = generate(12, 0.4, "circle", 1)
    inst = Instance(scene)
    moves, why = construct(inst, minimum_fvs(inst.graph).nodes, np.random.default_rng(0),
                           BuildParams())
    assert moves is not None, why
    assert valid(scene, moves)
    return scene, inst, moves
