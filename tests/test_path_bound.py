"""The path lower bound: equal to brute force on tiny scenes, never above a valid plan's path."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from conftest import rect, scene_of
from rearrange import Scene, plan
from rearrange.generate import generate
from rearrange.metrics import dependency_graph, direct_path, is_acyclic_without, plan_metrics
from rearrange.path_bound import path_bound


def brute_force(scene: Scene, actions: int) -> float:
    """Every broken set of any size <= actions - m, every event order, straight from the
    definition (module docstring of rearrange.path_bound)."""
    idx = np.flatnonzero(scene.misplaced).tolist()
    m = len(idx)
    g = dependency_graph(scene)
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
            assert pb.value == pytest.approx(max(want, direct_path(scene)), rel=1e-9)
            compared += 1
    assert compared >= 20


def test_home_pose_is_counted(cycle3: Scene) -> None:
    with_home = cycle3.replace(home={"x": 0.0, "y": 0.0})
    a, b = path_bound(cycle3), path_bound(with_home)
    assert a is not None and b is not None
    assert b.value == pytest.approx(max(brute_force(with_home, b.actions), direct_path(cycle3)))
    assert b.value > a.value


def test_free_scene_is_direct_plus_shortest_empty_travel(trivial: Scene) -> None:
    pb = path_bound(trivial)
    assert pb is not None and pb.actions == 2 and not pb.broken
    s, g = trivial.starts[:, :2], trivial.goals[:, :2]
    empty = min(float(np.hypot(*(g[0] - s[1]))), float(np.hypot(*(g[1] - s[0]))))
    assert pb.value == pytest.approx(direct_path(trivial) + empty)


def test_cycle_needs_a_broken_object(swap_pair: Scene) -> None:
    pb = path_bound(swap_pair)
    assert pb is not None and pb.actions == 3 and len(pb.broken) == 1
    # Relaxed: pick one, pick the other and carry it over, then the first from "its buffer".
    assert pb.value == pytest.approx(max(brute_force(swap_pair, 3), direct_path(swap_pair)))
    assert pb.value >= direct_path(swap_pair)


@pytest.mark.parametrize("planner", ["dependency", "greedy", "exact"])
def test_never_above_a_valid_plan(planner: str) -> None:
    checked = 0
    for seed in range(6):
        scene = generate(6, 0.4, "circle", seed)
        res = plan(scene, planner=planner, seed=seed, time_limit=1.0)
        if not res.solved or res.plan is None:
            continue
        pb = path_bound(scene, actions=len(res.plan.actions))
        assert pb is not None
        assert plan_metrics(res.plan).path_length >= pb.value - 1e-6
        checked += 1
    assert checked >= 3


def test_too_large_or_too_few_actions_gives_none(swap_pair: Scene) -> None:
    assert path_bound(swap_pair, actions=2) is None  # a swap needs a third action
    scene = generate(20, 0.3, "circle", 0)
    assert path_bound(scene, max_events=10) is None


def test_rectangles_and_clearance() -> None:
    scene = scene_of([rect(1, 20, 20, (20, 50), (50, 50)), rect(2, 20, 20, (50, 50), (80, 50)),
                      rect(3, 20, 20, (80, 50), (20, 20))], clearance=2.0)
    pb = path_bound(scene)
    assert pb is not None
    assert pb.value == pytest.approx(max(brute_force(scene, pb.actions), direct_path(scene)))


def test_relaxed_orders_are_legal_and_as_long_as_said() -> None:
    from rearrange.path_bound import relaxed_plans

    for seed in range(6):
        scene = generate(6, 0.45, "circle", seed)
        plans = relaxed_plans(scene)
        assert plans
        g = dependency_graph(scene)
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
