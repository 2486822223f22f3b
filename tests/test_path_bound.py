"""The path lower bound: equal to brute force on tiny scenes, never above a valid plan's path."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from conftest import rect, scene_of
from rearrange import Plan, Scene, plan, validate
from rearrange.bounds import dependency_graph, is_acyclic_without
from rearrange.bounds.path import (
    POINT_SLACK,
    assignment_bound,
    path_bound,
    relaxed_plans,
    robust_graph,
)
from rearrange.generate import generate
from rearrange.metrics import direct_path, plan_metrics


def brute_force(scene: Scene, actions: int) -> float:
    """Every broken set of any size <= actions - m, every event order, straight from the
    definition (module docstring of rearrange.bounds.path)."""
    idx = np.flatnonzero(scene.misplaced).tolist()
    m = len(idx)
    g = robust_graph(scene)
    s = {i: scene.starts[i, :2] for i in idx}
    gl = {i: scene.goals[i, :2] for i in idx}
    home = None if scene.home is None else np.array([scene.home.x, scene.home.y])
    best = math.inf
    for k in range(0, min(actions - m, m) + 1):
        for broken in itertools.combinations(idx, k):
            if not is_acyclic_without(g, set(broken)):
                continue
            events = [("D", i) for i in idx if i not in broken]
            events += [("S", i) for i in broken] + [("G", i) for i in broken]
            for order in itertools.permutations(events):
                pos = {e: t for t, e in enumerate(order)}

                def pick(j: int, pos: dict = pos) -> int:
                    return pos[("D", j)] if ("D", j) in pos else pos[("S", j)]

                def place(i: int, pos: dict = pos) -> int:
                    return pos[("D", i)] if ("D", i) in pos else pos[("G", i)]

                if any(pos[("S", i)] > pos[("G", i)] for i in broken):
                    continue
                if any(pick(j) >= place(i) for j, i in g.edges()):
                    continue
                pts: list[np.ndarray] = [] if home is None else [home]
                for kind, i in order:
                    pts += [s[i], gl[i]] if kind == "D" else [s[i] if kind == "S" else gl[i]]
                if home is not None:
                    pts.append(home)
                best = min(best, sum(float(np.hypot(*(a - b))) for a, b in
                                     itertools.pairwise(pts)))
    return best


def slacked(scene: Scene, value: float, events: int) -> tuple[float, float]:
    """The range a bound of raw sequence length ``value`` may take: at most the raw value (or
    the direct path), at least that minus the tolerance slack of every possible segment."""
    top = max(value, direct_path(scene))
    return top - 2 * POINT_SLACK * (2 * events + 2), top


def test_matches_brute_force_on_tiny_scenes() -> None:
    compared = 0
    for seed in range(12):
        scene = generate(4, 0.45, "circle", seed)
        m = int(scene.misplaced.sum())
        for extra in (0, 1, 2):
            pb = path_bound(scene, actions=m + extra)
            want = brute_force(scene, m + extra)
            if math.isinf(want):
                assert pb is None
                continue
            assert pb is not None
            plans = relaxed_plans(scene, actions=m + extra)
            assert plans and plans[0].value == pytest.approx(want, rel=1e-9)
            lo, hi = slacked(scene, want, m + extra)
            assert lo <= pb.value
            # The larger of the sequence bound and the assignment bound (its own tests:
            # tests/test_path_bound_any_size.py).
            if pb.method == "sequence":
                assert pb.value <= hi
            else:
                assert pb.value == assignment_bound(scene, m + extra)
            compared += 1
    assert compared >= 20


def test_home_pose_is_counted(cycle3: Scene) -> None:
    with_home = cycle3.replace(home={"x": 0.0, "y": 0.0})
    a, b = path_bound(cycle3), path_bound(with_home)
    assert a is not None and b is not None
    lo, hi = slacked(with_home, brute_force(with_home, b.actions), b.actions)
    assert lo <= b.value <= hi
    assert b.value > a.value


def test_free_scene_is_direct_plus_shortest_empty_travel(trivial: Scene) -> None:
    pb = path_bound(trivial)
    assert pb is not None and pb.actions == 2 and not pb.broken
    s, g = trivial.starts[:, :2], trivial.goals[:, :2]
    empty = min(float(np.hypot(*(g[0] - s[1]))), float(np.hypot(*(g[1] - s[0]))))
    assert pb.value == pytest.approx(direct_path(trivial) + empty, abs=1e-2)
    assert pb.value <= direct_path(trivial) + empty


def test_cycle_needs_a_broken_object(swap_pair: Scene) -> None:
    pb = path_bound(swap_pair)
    assert pb is not None and pb.actions == 3 and len(pb.broken) == 1
    # Relaxed: pick one, pick the other and carry it over, then the first from "its buffer".
    lo, hi = slacked(swap_pair, brute_force(swap_pair, 3), 3)
    assert lo <= pb.value <= hi
    assert pb.value >= direct_path(swap_pair)


@pytest.mark.parametrize("planner", ["dependency", "greedy", "exact"])
def test_never_above_a_valid_plan(planner: str) -> None:
    # Bounded by work, not seconds (greedy ends on its own).
    work: dict[str, dict[str, Any]] = {
        "dependency": {"iterations": 5},
        "greedy": {},
        "exact": {"iterations": 3000, "params": {"seed_iterations": 20}},
    }
    checked = 0
    for seed in range(6):
        scene = generate(6, 0.4, "circle", seed)
        res = plan(scene, planner=planner, seed=seed, time_limit=None, **work[planner])
        if not res.solved or res.plan is None:
            continue
        pb = path_bound(scene, actions=len(res.plan.actions))
        assert pb is not None
        assert plan_metrics(res.plan).path_length >= pb.value - 1e-6
        checked += 1
    assert checked >= 3


def test_too_few_actions_gives_none_too_large_the_assignment_bound(swap_pair: Scene) -> None:
    assert path_bound(swap_pair, actions=2) is None  # a swap needs a third action
    scene = generate(20, 0.3, "circle", 0)
    pb = path_bound(scene, max_events=10)
    assert pb is not None and pb.method == "assignment" and pb.value >= direct_path(scene)


def test_rectangles_and_clearance() -> None:
    scene = scene_of([rect(1, 20, 20, (20, 50), (50, 50)), rect(2, 20, 20, (50, 50), (80, 50)),
                      rect(3, 20, 20, (80, 50), (20, 20))], clearance=2.0)
    pb = path_bound(scene)
    assert pb is not None
    lo, hi = slacked(scene, brute_force(scene, pb.actions), pb.actions)
    assert lo <= pb.value <= hi


def test_relaxed_orders_are_legal_and_as_long_as_said() -> None:
    for seed in range(6):
        scene = generate(6, 0.45, "circle", seed)
        plans = relaxed_plans(scene)
        assert plans
        g = robust_graph(scene)
        for rp in plans:
            kinds = {(k, i) for k, i in rp.events}
            assert {i for k, i in rp.events if k == "S"} == rp.broken
            assert len(rp.events) == len(kinds) == int(scene.misplaced.sum()) + len(rp.broken)
            at = {e: t for t, e in enumerate(rp.events)}
            for j, i in g.edges():
                pick = at.get(("D", j), at.get(("S", j)))
                place = at.get(("D", i), at.get(("G", i)))
                assert pick is not None and place is not None and pick < place
            pts: list[np.ndarray] = []
            for k, i in rp.events:
                if k in "DS":
                    pts.append(scene.starts[i, :2])
                if k in "DG":
                    pts.append(scene.goals[i, :2])
            length = sum(float(np.hypot(*(a - b))) for a, b in itertools.pairwise(pts))
            assert length == pytest.approx(rp.value)
        assert [p.value for p in plans] == sorted(p.value for p in plans)


def test_overlaps_within_the_tolerance_give_no_precedence() -> None:
    # A's goal overlaps B's start by 5e-4, less than the position tolerance: a valid plan places
    # A a hair off its goal first, so the bound must not insist that B moves first.
    scene = scene_of([rect("A", 1, 1, (10, 50), (30, 50)),
                      rect("B", 1, 1, (30.9995, 50), (50, 50))])
    assert dependency_graph(scene).number_of_edges() == 1
    assert robust_graph(scene).number_of_edges() == 0
    moves = [("A", (29.99905, 50.0)), ("B", (50.0, 50.0))]
    actions = []
    for obj, (x, y) in moves:
        o = scene.objects[scene.index[obj]]
        actions.append({"object": obj, "pick": o.start.model_dump(),
                        "place": {"x": x, "y": y, "theta": 0.0}})
    p = Plan.from_dict({"format": "rearrange-plan/1", "scene": scene.to_dict(),
                        "actions": actions})
    assert validate(p).valid
    pb = path_bound(scene, actions=2)
    assert pb is not None and pb.value <= plan_metrics(p).path_length


def test_robust_precedences_survive_every_tolerated_goal_pose() -> None:
    # A clear overlap stays an edge; with a clearance, a gap just below it minus the tolerance
    # stays one, a gap within the tolerance of the clearance does not.
    deep = scene_of([rect("A", 10, 10, (10, 50), (30, 50)), rect("B", 10, 10, (35, 50), (60, 50))])
    assert robust_graph(deep).number_of_edges() == 1
    near = scene_of([rect("A", 10, 10, (10, 50), (30, 50)),
                     rect("B", 10, 10, (41.9995, 50), (60, 50))], clearance=2.0)
    assert dependency_graph(near).number_of_edges() == 1
    assert robust_graph(near).number_of_edges() == 0
