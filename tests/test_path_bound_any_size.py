"""The assignment path bound (any size): never above a valid plan's path, checked against every
plan of tiny scenes (exhaustive enumeration, buffer spots included), the exact planner and
Hypothesis-generated scenes; tight where the optimum is known by hand."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import rect, scene_of
from rearrange import Scene, plan, validate
from rearrange.bounds.path import (
    POINT_SLACK,
    _moved_once,
    _order_forbids,
    _two_path_ancestors,
    assignment_bound,
    path_bound,
    robust_graph,
    separations,
)
from rearrange.generate import generate
from rearrange.geometry import Pose
from rearrange.metrics import direct_path, plan_metrics
from rearrange.planners.common import build_plan
from rearrange.plans import Action
from rearrange.simulate import at_pose, simulate

XYT = tuple[float, float, float]


def _paths(scene: Scene, plans: list[list[tuple[int, XYT]]]) -> list[float]:
    """The tool paths of the valid ones among ``plans``: checked by the simulator, the
    validator's own rule (plan objects are slow to build), and the shortest one by the
    validator as well."""
    out = []
    best: tuple[float, list[tuple[int, XYT]]] | None = None
    for moves in plans:
        current = [o.start for o in scene.objects]
        actions = []
        for k, place in moves:
            dest = Pose(x=place[0], y=place[1], theta=place[2])
            if at_pose(np.asarray(place), scene.objects[k].goal.as_tuple()):
                dest = scene.objects[k].goal
            actions.append(Action(object=scene.objects[k].id, pick=current[k], place=dest))
            current[k] = dest
        if simulate(scene, actions).failure is None:
            pts = [(a.pick.x, a.pick.y, a.place.x, a.place.y) for a in actions]
            length = sum(math.hypot(x1 - x0, y1 - y0) for x0, y0, x1, y1 in pts)
            length += sum(math.hypot(b[0] - a[2], b[1] - a[3]) for a, b in itertools.pairwise(pts))
            if scene.home is not None:
                hx, hy = scene.home.x, scene.home.y
                length += math.hypot(pts[0][0] - hx, pts[0][1] - hy)
                length += math.hypot(pts[-1][2] - hx, pts[-1][3] - hy)
            out.append(length)
            if best is None or length < best[0]:
                best = (length, moves)
    if best is not None:
        p = build_plan(scene, best[1], "enumerated")
        assert validate(p).valid
        assert plan_metrics(p).path_length == pytest.approx(best[0])
    return out


def _direct_orders(scene: Scene) -> list[list[tuple[int, XYT]]]:
    """Every order of moving each misplaced object once, straight to its goal."""
    idx = np.flatnonzero(scene.misplaced).tolist()
    goal = {i: tuple(map(float, scene.goals[i])) for i in idx}
    return [[(i, goal[i]) for i in order] for order in itertools.permutations(idx)]


def _buffer_spots(scene: Scene, o: int) -> list[XYT]:
    """Candidate buffer poses of object ``o`` (at its start heading): nine grid points, and
    spots touching the start and goal of every other object (where the bound's separations are
    tight)."""
    ws = scene.workspace
    th = float(scene.starts[o, 2])
    spots = [(float(x), float(y), th) for x in np.linspace(ws.xmin, ws.xmax, 5)[1:-1]
             for y in np.linspace(ws.ymin, ws.ymax, 5)[1:-1]]
    r = scene.bodies[o].inner_radius
    for j in range(scene.n):
        if j == o:
            continue
        for p in (scene.starts[j], scene.goals[j]):
            gap = r + scene.bodies[j].inner_radius
            for ang in (0.25 * math.pi, 1.25 * math.pi):
                spots.append((float(p[0] + gap * math.cos(ang)),
                              float(p[1] + gap * math.sin(ang)), th))
    return spots


def _one_buffer_plans(scene: Scene) -> list[list[tuple[int, XYT]]]:
    """Every plan with one buffer visit (one object via one candidate spot, any order)."""
    idx = np.flatnonzero(scene.misplaced).tolist()
    goal = {i: tuple(map(float, scene.goals[i])) for i in idx}
    out = []
    for o in idx:
        for spot in _buffer_spots(scene, o):
            items = [*idx, -1]  # -1: o's move to the buffer, o itself: its move to the goal
            for order in itertools.permutations(items):
                if order.index(-1) > order.index(o):
                    continue
                out.append([(o, spot) if i == -1 else (i, goal[i]) for i in order])
    return out


def test_swap_through_a_touching_buffer_is_tight() -> None:
    # A (radius 5) goes to a buffer touching B's start, B takes A's start, A takes B's: path 60.
    disc = {"type": "circle", "radius": 5}
    scene = Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
        "objects": [
            {"id": "A", "shape": disc, "start": {"x": 10, "y": 50}, "goal": {"x": 30, "y": 50}},
            {"id": "B", "shape": disc, "start": {"x": 30, "y": 50}, "goal": {"x": 10, "y": 50}}]})
    moves: list[tuple[int, XYT]] = [(0, (20.0, 50.0, 0.0)), (1, (10.0, 50.0, 0.0)),
                                     (0, (30.0, 50.0, 0.0))]
    p = build_plan(scene, moves, "by hand")
    assert validate(p).valid
    assert plan_metrics(p).path_length == pytest.approx(60.0)
    value = assignment_bound(scene, 3)
    assert value is not None
    assert 60.0 - 2 * POINT_SLACK * 10 <= value <= 60.0
    assert assignment_bound(scene, 2) is None  # the swap needs a third action


def test_separations_are_the_touching_distances() -> None:
    scene = generate(5, 0.3, "mixed", 1)
    sep = separations(scene)
    r = np.array([b.inner_radius for b in scene.bodies])
    want = r[:, None] + r[None, :]
    np.fill_diagonal(want, 0.0)
    # Below the touching distance only by the overlap the placement rule tolerates.
    assert np.all(sep <= want + 1e-12)
    assert np.all(sep >= want - 1e-2 * np.maximum(want, 1.0))
    clear = scene.replace(clearance=2.0)
    assert np.allclose(separations(clear), np.where(want > 0, want + 2.0, 0.0))


def _enumerated_scenes() -> list[Scene]:
    """Tiny scenes with room for buffers: a swap, a 3-cycle, free goals, a chain of discs."""
    disc = {"type": "circle", "radius": 7}
    chain = Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100}, "home": {"x": 0, "y": 0},
        "objects": [{"id": k, "shape": disc, "start": {"x": 20 + 15 * k, "y": 40},
                     "goal": {"x": 30 + 15 * k, "y": 45 + 5 * (k % 2)}} for k in range(3)]})
    return [
        scene_of([rect("a", 12, 12, (30, 50), (70, 50)), rect("b", 12, 12, (70, 50), (30, 50))]),
        scene_of([rect(1, 12, 12, (20, 50), (50, 50)), rect(2, 12, 12, (50, 50), (80, 50)),
                  rect(3, 12, 12, (80, 50), (20, 50))]),
        scene_of([rect(1, 10, 10, (10, 10), (80, 80)), rect(2, 10, 10, (10, 80), (80, 10))],
                 clearance=2.0),
        chain,
    ]


@pytest.mark.slow
@pytest.mark.parametrize("which", range(4))
def test_never_above_any_enumerated_plan(which: int) -> None:
    scene = _enumerated_scenes()[which]
    m = int(scene.misplaced.sum())
    direct = _paths(scene, _direct_orders(scene))
    buffered = _paths(scene, _one_buffer_plans(scene))
    assert direct or buffered
    for actions, paths in ((m, direct), (m + 1, buffered)):
        value = assignment_bound(scene, actions)
        if not paths:
            continue
        assert value is not None
        assert value <= min(paths) + 1e-9
        # A bound for "at most this many actions": plans with fewer obey it too.
        if direct:
            assert value <= min(direct) + 1e-9
        assert value >= direct_path(scene) - 2 * POINT_SLACK * m


@pytest.mark.slow
def test_never_above_the_exact_optimum() -> None:
    checked = 0
    for seed in range(3):
        scene = generate(4, 0.35, "circle", seed)
        res = plan(scene, planner="exact", seed=seed, time_limit=0.5)
        if not res.solved or res.plan is None:
            continue
        assert validate(res.plan).valid
        actions = len(res.plan.actions)
        pb = path_bound(scene, actions=actions)
        value = assignment_bound(scene, actions)
        assert pb is not None and value is not None
        assert value <= pb.value <= plan_metrics(res.plan).path_length + 1e-9
        assert value >= direct_path(scene) - 2 * POINT_SLACK * scene.n
        checked += 1
    assert checked >= 2


def test_order_forbids_make_it_exact_on_a_chain() -> None:
    # Three squares on a line each moving right onto the next one's start: the only order is
    # 3, 2, 1 (no buffer), so the bound is that plan's path.
    scene = scene_of([rect(1, 10, 10, (10, 50), (20, 50)), rect(2, 10, 10, (20, 50), (30, 50)),
                      rect(3, 10, 10, (30, 50), (40, 50))], home={"x": 0.0, "y": 0.0})
    assert robust_graph(scene).number_of_edges() == 2
    paths = _paths(scene, _direct_orders(scene))
    assert len(paths) == 1
    value = assignment_bound(scene, 3)
    assert value is not None
    assert paths[0] - 2 * POINT_SLACK * 10 <= value <= paths[0]


def test_large_scene_gets_a_bound() -> None:
    scene = generate(60, 0.3, "circle", 0)
    res = plan(scene, planner="greedy", seed=0, time_limit=5.0)
    assert res.solved and res.plan is not None and validate(res.plan).valid
    pb = path_bound(scene, actions=len(res.plan.actions))
    assert pb is not None and pb.method == "assignment"
    assert direct_path(scene) < pb.value <= plan_metrics(res.plan).path_length


@pytest.mark.slow
@settings(max_examples=6, deadline=None)
@given(n=st.integers(2, 3), density=st.floats(0.15, 0.5),
       shape=st.sampled_from(["circle", "rectangle", "ellipse", "polygon", "mixed"]),
       seed=st.integers(0, 10_000), clearance=st.sampled_from([0.0, 3.0]),
       home=st.booleans())
def test_generated_scenes_never_above_a_valid_plan(n: int, density: float, shape: str,
                                                    seed: int, clearance: float,
                                                    home: bool) -> None:
    scene = generate(n, density, shape, seed)
    if clearance or home:
        try:
            scene = scene.replace(clearance=clearance, home={"x": 0.0, "y": 0.0} if home else None)
        except Exception:  # the generated poses leave too little room for the clearance
            return
    m = int(scene.misplaced.sum())
    for actions, plans in ((m, _direct_orders(scene)), (m + 1, _one_buffer_plans(scene)[::6])):
        paths = _paths(scene, plans)
        value = assignment_bound(scene, actions)
        if paths:
            assert value is not None and value <= min(paths) + 1e-9
    res = plan(scene, planner="dependency", seed=seed, iterations=3)
    if res.solved and res.plan is not None:
        assert validate(res.plan).valid
        pb = path_bound(scene, actions=len(res.plan.actions))
        assert pb is not None and pb.value <= plan_metrics(res.plan).path_length + 1e-9


@pytest.mark.slow
def test_two_disjoint_paths_order_the_ends_with_one_spare_action() -> None:
    # j's start is under the goals of l1 and l2, whose starts are under i's goal: with one spare
    # action one of j -> l1 -> i, j -> l2 -> i keeps only objects moved once inside.
    disc = {"type": "circle", "radius": 5}

    def obj(oid: str, s: tuple[float, float], g: tuple[float, float]) -> dict[str, object]:
        return {"id": oid, "shape": disc, "start": {"x": s[0], "y": s[1]},
                "goal": {"x": g[0], "y": g[1]}}

    scene = Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
        "objects": [obj("j", (50, 50), (90, 90)), obj("l1", (42, 30), (50, 45)),
                    obj("l2", (58, 30), (50, 55)), obj("i", (10, 10), (50, 30))]})
    g = robust_graph(scene)
    assert sorted(g.edges()) == [(0, 1), (0, 2), (1, 3), (2, 3)]
    two = _two_path_ancestors(g, {v: v for v in range(4)})
    assert two[3, 0] and not two[0, 3]
    value = assignment_bound(scene, 5)
    paths = _paths(scene, _one_buffer_plans(scene)[::8]) + _paths(scene, _direct_orders(scene))
    assert value is not None and paths
    assert value <= min(paths) + 1e-9


@pytest.mark.slow
def test_objects_on_no_cycle_keep_their_order_with_the_fewest_actions() -> None:
    # A swap (one buffer: k = |MFVS| = 1) beside a chain c3 -> c2 -> c1: with the fewest
    # actions the chain objects move once, so c3's first pick precedes c1's last place.
    disc = {"type": "circle", "radius": 5}

    def obj(oid: str, s: tuple[float, float], g: tuple[float, float]) -> dict[str, object]:
        return {"id": oid, "shape": disc, "start": {"x": s[0], "y": s[1]},
                "goal": {"x": g[0], "y": g[1]}}

    scene = Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
        "objects": [obj("a", (10, 80), (30, 80)), obj("b", (30, 80), (10, 80)),
                    obj("c1", (20, 20), (30, 20)), obj("c2", (30, 20), (40, 20)),
                    obj("c3", (40, 20), (50, 20))]})
    g = robust_graph(scene)
    local = {v: v for v in range(5)}
    once = _moved_once(g, 1)
    assert once == {2, 3, 4}
    before, _ = _order_forbids(g, local, once)
    assert before[2, 4] and before[2, 3] and before[0, 1] and not before[0, 4]
    value = assignment_bound(scene, 6)
    assert value is not None
    res = plan(scene, planner="exact", seed=0, time_limit=1.0)
    assert res.solved and res.plan is not None and validate(res.plan).valid
    paths = [plan_metrics(res.plan).path_length]
    paths += _paths(scene, _one_buffer_plans(scene)[::150])
    assert value <= min(paths) + 1e-9
