"""The one-shot first construction for crowded scenes (oneshot.py) and its place in the
planner's first plan."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from dependency_support import valid

import rearrange
from rearrange.generate import generate
from rearrange.planners.dependency import oneshot
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.oneshot import one_shot
from rearrange.planners.dependency.walk import BuildParams, Walk, small_fvs


@pytest.mark.parametrize("seed", [1, 2])
def test_one_shot_plan_validates_on_dense_scenes(seed: int) -> None:
    scene = generate(8, 0.5, "circle", seed)
    inst = Instance(scene)
    assert not nx.is_directed_acyclic_graph(inst.graph)  # buffers are needed
    moves = one_shot(inst, small_fvs(inst.graph), np.random.default_rng(0), BuildParams())
    assert moves is not None
    assert valid(scene, moves)
    # Every misplaced object ends at its goal, with at most the move cap.
    assert len(moves) <= 2 * len(inst.misplaced) + len(small_fvs(inst.graph)) + 4
    assert {k for k, _ in moves} == set(inst.misplaced.tolist())


def test_one_shot_is_seeded() -> None:
    inst = Instance(generate(8, 0.5, "circle", 1))
    plan = small_fvs(inst.graph)
    a = one_shot(inst, plan, np.random.default_rng(3), BuildParams())
    b = one_shot(inst, plan, np.random.default_rng(3), BuildParams())
    assert a is not None and a == b


def test_one_shot_gives_up_after_few_failed_allocations(monkeypatch) -> None:
    inst = Instance(generate(8, 0.5, "circle", 1))
    calls: list[int] = []

    def nowhere(self, j, up, many=1, factors=()):  # no free pose anywhere
        calls.append(j)
        return []

    monkeypatch.setattr(Walk, "allocate", nowhere)
    got = one_shot(inst, small_fvs(inst.graph), np.random.default_rng(0), BuildParams(),
                   max_failed=3)
    assert got is None
    assert 1 <= len(calls) <= 4


def test_one_shot_stuck_scene_returns_none_cheaply(monkeypatch) -> None:
    scene = generate(6, 0.5, "circle", 0)  # the one-shot finds no way here
    inst = Instance(scene)
    calls: list[int] = []
    real = Walk.allocate

    def counted(self, *args, **kwargs):
        calls.append(1)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Walk, "allocate", counted)
    got = one_shot(inst, small_fvs(inst.graph), np.random.default_rng(0), BuildParams())
    assert got is None
    # Bounded work: failed allocations plus at most one successful one per move.
    assert len(calls) <= oneshot.MAX_FAILED + 1 + (2 * 6 + 6 + 4) * (6 + oneshot.OTHERS)


def test_planner_emits_the_one_shot_plan_first_on_dense_scenes() -> None:
    scene = generate(8, 0.5, "circle", 1)
    heard: list[rearrange.Plan] = []
    res = rearrange.plan(scene, "dependency", seed=0, iterations=1, on_plan=heard.append)
    assert res.plan is not None and rearrange.validate(res.plan, scene).valid
    assert res.info.get("first_one_shot") is True
    assert heard and all(rearrange.validate(p, scene).valid for p in heard)
    # The stream only improves: actions, then path.
    keys = [(len(p.actions), rearrange.validate(p, scene).metrics.path_length) for p in heard]
    assert keys == sorted(keys, reverse=True) and len(set(keys)) == len(keys)


def test_sparse_scenes_skip_the_one_shot() -> None:
    scene = generate(8, 0.3, "circle", 1)
    res = rearrange.plan(scene, "dependency", seed=0, iterations=2)
    assert res.plan is not None and rearrange.validate(res.plan, scene).valid
    assert "first_one_shot" not in res.info
