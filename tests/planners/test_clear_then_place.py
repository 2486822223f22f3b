"""Clear-then-place (paper, section 2.2): phases, buffers, exact ordering, seeds, home, stop."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from conftest import check, rect, scene_of
from rearrange import InputError, Result, Scene, plan, validate
from rearrange.bounds import dependency_graph
from rearrange.metrics import tool_path
from rearrange.placement import conflicts
from rearrange.planners import clear_then_place as ctp
from rearrange.result import Status
from rearrange.simulate import simulate
from rearrange.stop import MaxIterations, make_stop

generate = pytest.importorskip("rearrange.generate").generate


def run(scene: Scene, seed: int = 0, **params: object) -> Result:
    return ctp.plan(scene, make_stop(30.0), np.random.default_rng(seed),
                    ctp.Params(**params))  # type: ignore[arg-type]


def goals_covered(scene: Scene, k: int, pose: tuple[float, float, float]) -> list[int]:
    """Objects other than ``k`` whose goal footprint ``k`` at ``pose`` conflicts with."""
    others = [i for i in range(scene.n) if i != k]
    fp = scene.bodies[k].prints(np.array([pose] * len(others), dtype=float))
    hit = conflicts(fp, scene.goal_prints.take(others), scene.clearance)
    return [others[i] for i in np.flatnonzero(hit)]


def assert_two_phases(scene: Scene, result: Result) -> None:
    """Every blocker's first move comes before every move to a goal of a non-direct object."""
    assert result.plan is not None
    g = dependency_graph(scene)
    blockers = {j for j in g if g.out_degree(j) > 0}
    seen: set[int] = set()
    phase = 1
    for a in result.plan.actions:
        k = scene.index[a.object]
        first_move = k not in seen
        seen.add(k)
        if first_move and k in blockers:
            assert phase == 1, "a clearing move after a placement"
        else:
            phase = 2


def test_fixtures(swap_pair: Scene, trivial: Scene, cycle3: Scene, done: Scene,
                  example: Scene) -> None:
    for scene, actions, buffers in ((swap_pair, 4, 2), (trivial, 2, 0), (cycle3, 6, 3),
                                    (done, 0, 0)):
        r = run(scene)
        check(r)
        assert r.plan is not None
        m = validate(r.plan).metrics
        assert (m.actions, m.buffer_moves) == (actions, buffers)
        assert_two_phases(scene, r)
    r = run(example)
    check(r)
    assert_two_phases(example, r)
    assert r.info["blockers"] == sum(1 for j, d in dependency_graph(example).out_degree() if d)


def test_buffers_block_no_goal_when_there_is_room(swap_pair: Scene, example: Scene) -> None:
    for scene in (swap_pair, example):
        for strict in (True, False):
            r = run(scene, goal_overlap=not strict)
            check(r)
            assert r.plan is not None
            for a, to in zip(r.plan.actions, r.plan.targets(), strict=True):
                if to == "buffer":
                    assert goals_covered(scene, scene.index[a.object], a.place.as_tuple()) == []


def test_direct_move_for_a_blocker_with_a_free_goal() -> None:
    # A sits on B's goal; A's own goal is free: A goes straight there, no buffer at all.
    objs = [rect("A", 20, 20, (50, 50), (20, 20)), rect("B", 20, 20, (80, 80), (50, 50))]
    scene = scene_of(objs)
    r = run(scene)
    check(r)
    assert r.plan is not None
    assert [a.object for a in r.plan.actions] == ["A", "B"]
    assert r.plan.targets() == ["goal", "goal"] and r.info["direct"] == 1
    r = run(scene, direct=False)
    check(r)
    assert r.plan is not None and r.plan.targets().count("buffer") == 1 and len(r.plan) == 3


def test_order_is_exact_on_small_scenes() -> None:
    # Seven objects with free goals and a home: the plan's path is the best of all 5040 orders.
    rng = np.random.default_rng(4)
    objs = [rect(k, 6, 6, (10 + 12 * k, float(rng.uniform(10, 40))),
                 (10 + 12 * k, float(rng.uniform(60, 90)))) for k in range(7)]
    rng.shuffle(objs)
    scene = scene_of(objs, home={"x": 50, "y": 0})
    r = run(scene)
    check(r)
    assert r.plan is not None
    got = validate(r.plan).metrics.path_length
    starts, goals = scene.starts, scene.goals
    best = min(sum(tool_path(starts[list(p)], goals[list(p)], (50, 0)))
               for p in itertools.permutations(range(7)))
    assert got == pytest.approx(best)


def test_dense_scene_needs_goal_overlap() -> None:
    scene = generate(30, 0.3, shape="rectangle", seed=1, width=500, height=500)
    strict = run(scene, goal_overlap=False)
    assert strict.status is Status.NO_PLAN and "blocks no goal" in strict.message
    r = run(scene)
    check(r)
    assert_two_phases(scene, r)
    assert r.info["precedences"] > 0
    assert r.plan is not None
    # Every buffered object covering a goal leaves before that goal is filled (else invalid,
    # which validate already rules out); and some buffer really does cover a goal.
    covering = [a for a, to in zip(r.plan.actions, r.plan.targets(), strict=True)
                if to == "buffer" and goals_covered(scene, scene.index[a.object],
                                                    a.place.as_tuple())]
    assert covering


def test_no_buffer_space_fails_clearly() -> None:
    objs = [rect(1, 50, 100, (25, 50), (75, 50)), rect(2, 50, 100, (75, 50), (25, 50))]
    t0 = time.perf_counter()
    r = run(scene_of(objs))
    assert time.perf_counter() - t0 < 5.0
    assert r.status is Status.NO_PLAN and r.plan is None
    assert "no buffer spot for object" in r.message


def test_same_seed_same_plan(example: Scene) -> None:
    a = plan(example, "clear-then-place", seed=2)
    b = plan(example, "clear-then-place", seed=2)
    assert a.plan is not None and b.plan is not None
    assert a.plan.actions == b.plan.actions


def test_home_is_start_and_end_of_the_tour(cycle3: Scene) -> None:
    scene = cycle3.replace(home={"x": 50, "y": 0})
    r = run(scene)
    check(r)
    assert r.plan is not None
    m = validate(r.plan).metrics
    acts = r.plan.actions
    picks = np.array([a.pick.as_tuple() for a in acts])
    places = np.array([a.place.as_tuple() for a in acts])
    assert m.path_length == pytest.approx(sum(tool_path(picks, places, (50, 0))))
    # The clearing moves are ordered exactly: no other valid order of them is shorter.
    clears = len(acts) // 2
    lengths = []
    for p in itertools.permutations(range(clears)):
        order = [*p, *range(clears, len(acts))]
        if simulate(scene, [acts[i] for i in order]).failure is None:
            lengths.append(sum(tool_path(picks[order], places[order], (50, 0))))
    assert m.path_length == pytest.approx(min(lengths))


def test_stop_and_params(example: Scene) -> None:
    r = ctp.plan(example, MaxIterations(0), np.random.default_rng(0), ctp.Params())
    assert r.status is Status.NO_PLAN and r.plan is None
    with pytest.raises(ValueError):
        ctp.Params(samples=0)
    with pytest.raises(InputError, match="samples"):
        plan(example, "clear-then-place", params={"samples": -1})


@pytest.mark.parametrize("shape", ["rectangle", "circle", "ellipse", "polygon", "mixed"])
def test_random_scenes_validate(shape: str) -> None:
    for seed, clearance in ((0, 0.0), (1, 2.0)):
        scene = generate(10, 0.2, shape=shape, seed=seed, width=300, height=300,
                         clearance=clearance)
        r = run(scene, seed=seed)
        check(r)
        assert_two_phases(scene, r)
