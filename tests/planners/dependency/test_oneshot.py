"""The one-shot first construction for crowded scenes (oneshot.py) and its place in the
planner's first plan."""

from __future__ import annotations

import time

import networkx as nx
import numpy as np
import pytest
from dependency_support import valid

import rearrange
from rearrange.generate import generate
from rearrange.planners.common import build_plan
from rearrange.planners.dependency import oneshot
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.oneshot import one_shot
from rearrange.planners.dependency.walk import GOAL, BuildParams, Walk, small_fvs
from rearrange.simulate import simulate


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


def planned_one_shot_first(scene: rearrange.Scene) -> list[rearrange.Plan]:
    """Plan ``scene`` for one iteration; check the plan and every plan of the anytime stream
    valid and the first plan the one-shot's; the stream."""
    heard: list[rearrange.Plan] = []
    res = rearrange.plan(scene, "dependency", seed=0, iterations=1, on_plan=heard.append)
    assert res.plan is not None and rearrange.validate(res.plan, scene).valid
    assert res.info.get("first_one_shot") is True
    assert heard and all(rearrange.validate(p, scene).valid for p in heard)
    return heard


def test_planner_emits_the_one_shot_plan_first_on_dense_scenes() -> None:
    scene = generate(8, 0.5, "circle", 1)
    heard = planned_one_shot_first(scene)
    # The stream only improves: actions, then path.
    keys = [(len(p.actions), rearrange.validate(p, scene).metrics.path_length) for p in heard]
    assert keys == sorted(keys, reverse=True) and len(set(keys)) == len(keys)


def test_sparse_scenes_skip_the_one_shot() -> None:
    scene = generate(8, 0.3, "circle", 1)
    res = rearrange.plan(scene, "dependency", seed=0, iterations=2)
    assert res.plan is not None and rearrange.validate(res.plan, scene).valid
    assert "first_one_shot" not in res.info


def test_exact_shifts_plan_a_tight_scene_the_samples_do_not() -> None:
    scene = generate(6, 0.5, "circle", 2)  # free space only in the objects' own pockets
    inst = Instance(scene)
    assert oneshot.shifts_apply(inst)
    plan = small_fvs(inst.graph)
    assert one_shot(inst, plan, np.random.default_rng(0), BuildParams()) is None
    moves = one_shot(inst, plan, np.random.default_rng(0), BuildParams(), shifts=True)
    assert moves is not None
    assert valid(scene, moves)
    assert len(moves) <= 2 * len(inst.misplaced) + len(plan) + 4
    again = one_shot(inst, plan, np.random.default_rng(0), BuildParams(), shifts=True)
    assert again == moves  # seeded


def test_a_shift_moves_a_blocker_and_uncovers_a_goal() -> None:
    inst = Instance(generate(6, 0.5, "circle", 2))
    walk = Walk(inst, small_fvs(inst.graph), BuildParams(), np.random.default_rng(0))
    assert walk._best_goal() is None  # stuck at the start: no goal is free
    found = oneshot.shift(walk, oneshot._Generator(inst, oneshot.SHIFT_CORNERS))
    assert found is not None
    k, spot = found
    assert walk.covers[k] and not walk.covers[k] <= set(spot.covered)
    # The shift is placeable where the others stand, and covers exactly what it says.
    walk.buffer_move(k, spot)
    moved = [(int(j), tuple(map(float, walk.poses[j]))) for j in range(inst.n)
             if not np.array_equal(walk.poses[j], inst.starts[j])]
    assert moved == [(k, tuple(map(float, spot.pose)))]
    actions = build_plan(inst.scene, walk.moves, "test").actions
    assert simulate(inst.scene, actions, check_goal=False).failure is None
    _, g = walk.goals.hits(k, spot.pose[None, :])
    assert set(spot.covered) == {int(i) for i in g if walk.loc[i] != GOAL}


def test_shifts_only_on_small_all_disc_scenes() -> None:
    assert oneshot.shifts_apply(Instance(generate(8, 0.5, "circle", 1)))
    assert not oneshot.shifts_apply(Instance(generate(oneshot.SHIFT_UP_TO + 1, 0.5, "circle", 1)))
    assert not oneshot.shifts_apply(Instance(generate(8, 0.5, "rectangle", 1)))


def test_planner_takes_the_shifted_one_shot_on_a_tight_scene() -> None:
    planned_one_shot_first(generate(6, 0.5, "circle", 2))


def test_stalled_walks_still_get_the_rescue_within_the_limit(monkeypatch) -> None:
    """Here the one-shot plans and both first walks stall: a short budget still runs the rescue
    (as without the one-shot, whose plan may be the worse one), bounded by the deadline instead
    of the grace past it."""
    from rearrange.planners.dependency import planner as dependency_planner

    ends: list[float] = []
    real = dependency_planner.rescue

    def spy(inst, rng, end, *args, **kwargs):
        ends.append(end)
        return real(inst, rng, end, *args, **kwargs)

    monkeypatch.setattr(dependency_planner, "rescue", spy)
    scene = generate(6, 0.5, "circle", 2)
    before = time.perf_counter()
    res = rearrange.plan(scene, "dependency", seed=0, time_limit=1.0)
    assert res.plan is not None and rearrange.validate(res.plan, scene).valid
    assert res.info.get("first_one_shot") is True
    grace = dependency_planner.Params().first_grace
    assert len(ends) == 1 and ends[0] < before + 1.0 + grace / 2
