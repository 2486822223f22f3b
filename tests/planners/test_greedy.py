"""The greedy search (paper, section 3): rules, validity, stalls, seeds, home, stop."""

from __future__ import annotations

import time

import numpy as np
import pytest

from conftest import check, rect, scene_of
from rearrange import InputError, Result, Scene, lower_bounds, plan, validate
from rearrange.geometry import sample_free_poses
from rearrange.placement import conflicts
from rearrange.planners import greedy
from rearrange.result import Status
from rearrange.simulate import at_pose
from rearrange.stop import MaxIterations, MaxRuntime, make_stop

generate = pytest.importorskip("rearrange.generate").generate


def run(scene: Scene, seed: int = 0, **params: object) -> Result:
    return greedy.plan(scene, make_stop(30.0), np.random.default_rng(seed),
                       greedy.Params(**params))  # type: ignore[arg-type]


def buffer_blocks_open_goal(scene: Scene, result: Result) -> bool:
    """Does any buffer placement conflict with the goal of another object not yet at its goal?"""
    assert result.plan is not None
    at_goal = ~scene.misplaced.copy()
    for a in result.plan.actions:
        k = scene.index[a.object]
        if not a.place.same(scene.objects[k].goal):
            others = [i for i in range(scene.n) if i != k and not at_goal[i]]
            fp = scene.bodies[k].prints(np.array([a.place.as_tuple()] * len(others)))
            hit = conflicts(fp, scene.goal_prints.take(others), scene.clearance)
            if hit.any():
                return True
        at_goal[k] = at_pose(np.array(a.place.as_tuple()), scene.goals[k])
    return False


def test_fixtures_give_valid_minimal_plans(swap_pair: Scene, trivial: Scene, cycle3: Scene,
                                           done: Scene) -> None:
    for scene, actions, buffers in ((swap_pair, 3, 1), (trivial, 2, 0), (cycle3, 4, 1),
                                    (done, 0, 0)):
        r = run(scene)
        check(r)
        assert r.plan is not None
        m = validate(r.plan).metrics
        assert (m.actions, m.buffer_moves) == (actions, buffers)
        assert m.actions == lower_bounds(scene).action_bound


def test_example_scene(example: Scene) -> None:
    r = run(example)
    check(r)
    assert r.plan is not None
    assert len(r.plan) >= lower_bounds(example).action_bound
    assert not buffer_blocks_open_goal(example, r)


def test_rule1_closest_to_tool_from_home() -> None:
    # Both goals are free; with home at the top right, object 2 (nearer) goes first.
    objs = [rect(1, 10, 10, (10, 10), (10, 40)), rect(2, 10, 10, (80, 80), (50, 80))]
    scene = scene_of(objs, home={"x": 100, "y": 100})
    r = run(scene)
    check(r)
    assert r.plan is not None
    assert [a.object for a in r.plan.actions] == [2, 1]
    # Without home the tool starts at the first pick: the shorter carry (object 2: 30) wins, then
    # object 1 regardless of distance.
    objs = [rect(1, 10, 10, (10, 10), (10, 50)), rect(2, 10, 10, (80, 80), (50, 80))]
    r = run(scene_of(objs))
    assert r.plan is not None and [a.object for a in r.plan.actions] == [2, 1]
    m = validate(r.plan).metrics
    assert m.empty_path == pytest.approx(np.hypot(50 - 10, 80 - 10))


def test_rule2_moves_the_object_blocking_most_goals() -> None:
    # A covers the goals of B and C; B covers A's goal: no goal is free. A blocks 2, B blocks 1.
    objs = [rect("A", 30, 10, (50, 50), (25, 20)), rect("B", 10, 10, (20, 20), (40, 50)),
            rect("C", 10, 10, (80, 20), (60, 50))]
    scene = scene_of(objs)
    r = run(scene)
    check(r)
    assert r.plan is not None
    first = r.plan.actions[0]
    assert first.object == "A" and r.plan.targets()[0] == "buffer"
    assert not buffer_blocks_open_goal(scene, r)
    # The spot is the closest free one that blocks no goal, up to sampling: compare with a dense
    # search over the same headings.
    lay = scene.layout()
    k = scene.index["A"]
    blockers = scene.goal_prints.take([scene.index[i] for i in ("B", "C")])
    dense = sample_free_poses(lay, k, np.random.default_rng(9), count=40000,
                              thetas=[scene.starts[k, 2], scene.goals[k, 2]], blockers=blockers)
    best = np.hypot(*(dense[:, :2] - scene.starts[k, :2]).T).min()
    got = np.hypot(first.place.x - 50, first.place.y - 50)
    assert got <= best + scene.min_dim


def test_no_free_space_returns_no_plan_fast() -> None:
    # Two halves of the workspace swap places: nowhere to put either.
    objs = [rect(1, 50, 100, (25, 50), (75, 50)), rect(2, 50, 100, (75, 50), (25, 50))]
    scene = scene_of(objs)
    t0 = time.perf_counter()
    r = run(scene)
    assert time.perf_counter() - t0 < 5.0
    assert r.status is Status.NO_PLAN and r.plan is None
    assert "stalled after 0 actions" in r.message


def test_same_seed_same_plan(example: Scene) -> None:
    a = plan(example, "greedy", seed=3)
    b = plan(example, "greedy", seed=3)
    assert a.plan is not None and b.plan is not None
    assert a.plan.actions == b.plan.actions
    assert a.plan.seed == 3 and a.plan.planner == "greedy"


def test_home_counts_in_the_path(swap_pair: Scene) -> None:
    home = swap_pair.replace(home={"x": 0, "y": 0})
    r = run(home)
    check(r)
    assert r.plan is not None
    m = validate(r.plan).metrics
    first, last = r.plan.actions[0], r.plan.actions[-1]
    legs = np.hypot(first.pick.x, first.pick.y) + np.hypot(last.place.x, last.place.y)
    inner = sum(np.hypot(b.pick.x - a.place.x, b.pick.y - a.place.y)
                for a, b in zip(r.plan.actions, r.plan.actions[1:], strict=False))
    assert m.empty_path == pytest.approx(legs + inner)
    # Rule 2 breaks the count tie (each blocks one goal) by distance to home: "a" at x=30.
    assert first.object == "a"


def test_runs_keep_the_best_and_record_stats(example: Scene) -> None:
    one = run(example, seed=1)
    many = greedy.plan(example, make_stop(30.0), np.random.default_rng(1), greedy.Params(runs=4))
    check(many)
    assert many.iterations == 4 and len(many.stats) == 4
    assert many.cost <= one.cost + 1e-9
    assert [s["best"] for s in many.stats] == sorted((s["best"] for s in many.stats),
                                                     reverse=True)


def test_stop_is_honoured(example: Scene) -> None:
    r = greedy.plan(example, MaxIterations(0), np.random.default_rng(0), greedy.Params())
    assert r.status is Status.NO_PLAN and r.plan is None
    r = greedy.plan(example, make_stop(1e-9), np.random.default_rng(0), greedy.Params())
    assert r.status is Status.NO_PLAN and r.plan is None

    class Spent(MaxRuntime):
        """A time limit already used up that still lets the first construction start."""

        def __call__(self, best_cost: float) -> bool:
            return False

    # The budget is checked before every action: none is taken.
    r = greedy.plan(example, Spent(1e-9), np.random.default_rng(0), greedy.Params())
    assert r.status is Status.NO_PLAN and "after 0 actions" in r.message


def test_params_validate_themselves(example: Scene) -> None:
    for bad in ({"samples": 0}, {"runs": 0}, {"tries": 0}, {"samples": 2.5}):
        with pytest.raises(ValueError):
            greedy.Params(**bad)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="samples"):
        plan(example, "greedy", params={"samples": 0})


def test_clearance_and_obstacle_are_respected() -> None:
    objs = [rect("a", 20, 20, (30, 50), (70, 50)), rect("b", 20, 20, (70, 50), (30, 50))]
    wall = {"shape": {"type": "rectangle", "width": 100, "height": 10}, "pose": {"x": 50, "y": 5}}
    scene = scene_of(objs, clearance=3.0, obstacles=[wall])
    r = run(scene)
    check(r)
    assert not buffer_blocks_open_goal(scene, r)


@pytest.mark.parametrize("shape", ["rectangle", "circle", "ellipse", "polygon", "mixed"])
def test_random_scenes_validate(shape: str) -> None:
    for seed in range(2):
        scene = generate(8, 0.2, shape=shape, seed=seed, width=300, height=300)
        r = run(scene, seed=seed)
        check(r)
        assert not buffer_blocks_open_goal(scene, r)
        assert r.plan is not None
        assert len(r.plan) <= 2 * int(scene.misplaced.sum())
