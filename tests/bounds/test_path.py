"""The path lower bound (bounds/path.py).

The sequence bound: equal to brute force on tiny scenes, never above a valid plan's path. The
assignment path bound (any size): never above a valid plan's path, checked against every plan of
tiny scenes (exhaustive enumeration, buffer spots included), the exact planner and
Hypothesis-generated scenes; tight where the optimum is known by hand."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import rect, scene_of
from rearrange import Plan, Scene, plan, validate
from rearrange.bounds import dependency_graph, is_acyclic_without
from rearrange.bounds.path import (
    POINT_SLACK,
    _moved_once,
    _order_forbids,
    _two_path_ancestors,
    assignment_bound,
    path_bound,
    relaxed_plans,
    robust_graph,
    separations,
)
from rearrange.generate import generate
from rearrange.geometry import Pose
from rearrange.metrics import direct_path, plan_metrics
from rearrange.planners.common import build_plan
from rearrange.plans import Action
from rearrange.simulate import at_pose, simulate


def brute_force(scene: Scene, actions: int) -> float:
    """Every broken set of any size <= actions - m, every event order, straight from the
    definition (docs/bounds.md, "The sequence bound")."""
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
            # below, from test_swap_through_a_touching_buffer_is_tight on).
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


def test_too_few_actions_gives_none_too_large_the_larger_any_size_bound(swap_pair: Scene
                                                                        ) -> None:
    assert path_bound(swap_pair, actions=2) is None  # a swap needs a third action
    scene = generate(20, 0.3, "circle", 0)
    pb = path_bound(scene, max_events=10)
    assert pb is not None and pb.value >= direct_path(scene)
    # Too large for Held-Karp: the larger of the assignment bound and the events bound.
    assign = assignment_bound(scene, pb.actions)
    assert assign is not None
    assert pb.method == "events" and pb.value > assign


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


# ---- the assignment bound (any size) -------------------------------------------------------------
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


def _disc_swap(a: float, b: float) -> Scene:
    """Discs A (at x = a) and B (at x = b) of radius 5 swapping places on the line y = 50."""
    disc = {"type": "circle", "radius": 5}
    return Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
        "objects": [
            {"id": "A", "shape": disc, "start": {"x": a, "y": 50}, "goal": {"x": b, "y": 50}},
            {"id": "B", "shape": disc, "start": {"x": b, "y": 50}, "goal": {"x": a, "y": 50}}]})


def test_swap_through_a_touching_buffer_is_tight() -> None:
    # A (radius 5) goes to a buffer touching B's start, B takes A's start, A takes B's: path 60.
    scene = _disc_swap(10, 30)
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


# The sequence bound at any size (bounds/sequence_lp.py): its linear relaxation with cuts.


def _events_of(scene: Scene, actions: int, carry: bool
               ) -> tuple[list[tuple[float, Any]], float] | None:
    """Every broken set's relaxed problem (``Events``) with its tolerance slack, and the exact
    shortest relaxed sequence over the sets (Held-Karp, the buffer points dropped)."""
    import networkx as nx

    from rearrange.bounds.path import _shortest_sequence
    from rearrange.bounds.sequence_lp import Events, broken_sets

    idx = np.flatnonzero(scene.misplaced)
    local = {int(v): t for t, v in enumerate(idx.tolist())}
    sub = nx.relabel_nodes(robust_graph(scene).subgraph(local), local)
    sets = broken_sets(sub, actions - len(idx))
    if not sets:
        return None
    s, g = scene.starts[idx, :2], scene.goals[idx, :2]
    preds = [sorted(sub.predecessors(i)) for i in range(len(idx))]
    home = None if scene.home is None else np.array([scene.home.x, scene.home.y])
    sep = separations(scene)[np.ix_(idx, idx)]
    out = []
    for b in sets:
        ev = Events(s, g, sep, preds, sorted(b), home, carry)
        out.append((_shortest_sequence(s, g, [list(p) for p in preds], sorted(b), home)[0], ev))
    return out, min(v for v, _ in out)


def test_sequence_program_is_never_above_held_karp() -> None:
    # Per broken set, the program (buffer points dropped) bounds that set's exact shortest
    # relaxed sequence from below; with every object moved once the cuts make it exact here.
    from rearrange.bounds.sequence_lp import _assign, sequence_lp

    compared = tight = raised = 0
    for seed in range(10):
        scene = generate(7, 0.45, "circle", seed)
        m = int(scene.misplaced.sum())
        fvs = relaxed_plans(scene)
        if not fvs:
            continue
        found = _events_of(scene, m + len(fvs[0].broken), carry=False)
        assert found is not None
        for exact, ev in found[0]:
            value = sequence_lp(ev, [(ev.cost, 0.0)])
            cheap = _assign(ev.cost, ev.forbid)
            assert cheap - 1e-6 <= value <= exact + 1e-6 * exact
            tight += value >= exact - 1e-6 * exact
            raised += value > cheap + 1e-6
            compared += 1
    assert compared >= 10 and tight >= 3 and raised >= 3


def test_sequence_program_cuts_subtours_and_orders() -> None:
    # Two far-apart pairs of squares; in each, one's goal lies next to the other's start and
    # back: the assignment closes a sub-tour inside each pair, the program must join them.
    from rearrange.bounds.sequence_lp import _assign, sequence_lp

    def pair(dx: float, dy: float, a: int) -> list[dict[str, Any]]:
        return [rect(a, 10, 10, (10 + dx, 10 + dy), (40 + dx, 10 + dy)),
                rect(a + 1, 10, 10, (40 + dx, 25 + dy), (10 + dx, 25 + dy))]

    scene = scene_of(pair(0, 0, 1) + pair(50, 60, 3))
    found = _events_of(scene, 4, carry=False)
    assert found is not None
    (exact, ev), = found[0]
    cheap = _assign(ev.cost, ev.forbid)
    value = sequence_lp(ev, [(ev.cost, 0.0)])
    assert cheap < exact - 40
    assert value == pytest.approx(exact, rel=1e-6)


@pytest.mark.parametrize("which", range(4))
def test_events_bound_never_above_any_enumerated_plan(which: int) -> None:
    from rearrange.bounds.path import _events_bound

    scene = _enumerated_scenes()[which]
    m = int(scene.misplaced.sum())
    g = robust_graph(scene)
    direct = _paths(scene, _direct_orders(scene))
    buffered = _paths(scene, _one_buffer_plans(scene))
    found = 0
    for actions, paths in ((m, direct), (m + 1, buffered)):
        ev = _events_bound(scene, actions, g)
        if ev is None or not paths:
            continue
        assert ev[0] <= min(paths) + 1e-9
        assert ev[0] >= direct_path(scene) - 2 * POINT_SLACK * m
        # path_bound without Held-Karp takes the larger of this and the assignment bound.
        pb = path_bound(scene, actions=actions, max_events=0)
        assert pb is not None and pb.value <= min(paths) + 1e-9
        assert pb.value == max(ev[0], assignment_bound(scene, actions) or 0.0)
        found += 1
    assert found >= 1


def test_carried_relaxation_beats_dropping_the_buffer_on_a_close_swap() -> None:
    # Two discs of radius 5 swapping 12 apart: dropping A's buffer point gives 3 x 12 = 36;
    # keeping A's carry (12) and the separations to and from its buffer (10 each) gives 44.
    # The best plan parks A 10 from both centres: 10 + 10 + 12 + 10 + 10 = 52.
    from rearrange.bounds.path import _events_bound
    from rearrange.bounds.sequence_lp import sequence_lp

    scene = _disc_swap(44, 56)
    moves: list[tuple[int, XYT]] = [(0, (50.0, 58.0, 0.0)), (1, (44.0, 50.0, 0.0)),
                                     (0, (56.0, 50.0, 0.0))]
    p = build_plan(scene, moves, "by hand")
    assert validate(p).valid
    assert plan_metrics(p).path_length == pytest.approx(52.0)
    carried = _events_of(scene, 3, carry=True)
    dropped = _events_of(scene, 3, carry=False)
    assert carried is not None and dropped is not None
    assert dropped[1] == pytest.approx(36.0)
    sep = float(separations(scene)[0, 1])
    assert min(sequence_lp(ev, [(ev.cost, 0.0)]) for _, ev in carried[0]) == pytest.approx(
        24.0 + 2 * sep)
    # One program for both (min t, t above each): never below either one alone.
    for (_, drop), (_, keep) in zip(dropped[0], carried[0], strict=True):
        both = sequence_lp(drop, [(drop.cost, 0.0), (keep.cost, 0.0)])
        alone = [sequence_lp(e, [(e.cost, 0.0)]) for e in (drop, keep)]
        assert both >= max(alone) - 1e-6 * max(alone)
    ev = _events_bound(scene, 3, robust_graph(scene))
    assert ev is not None
    assert 24.0 + 2 * sep - 2 * POINT_SLACK * 10 <= ev[0] <= 52.0


@pytest.mark.slow
def test_events_bound_never_above_a_valid_plan_beyond_held_karp() -> None:
    used = 0
    for shape, seed in (("circle", 0), ("circle", 1), ("circle", 2), ("mixed", 0)):
        scene = generate(20, 0.4, shape, seed)
        res = plan(scene, planner="dependency", seed=seed, iterations=3)
        assert res.solved and res.plan is not None and validate(res.plan).valid
        actions = len(res.plan.actions)
        pb = path_bound(scene, actions=actions)
        assert pb is not None
        assert pb.value <= plan_metrics(res.plan).path_length + 1e-9
        value = assignment_bound(scene, actions)
        assert value is not None and pb.value >= value
        used += pb.method == "events"
    assert used >= 1


def test_minimum_sets_are_every_minimum_feedback_vertex_set() -> None:
    import networkx as nx

    from rearrange.bounds.sequence_lp import _minimum_sets

    rng = np.random.default_rng(5)
    several = 0
    for _ in range(120):
        n = int(rng.integers(3, 9))
        g = nx.gnp_random_graph(n, float(rng.uniform(0.15, 0.5)), seed=int(rng.integers(1 << 30)),
                                directed=True)
        if rng.random() < 0.2:
            g.add_edge(0, 0)
        k = next(size for size in range(n + 1) if any(
            is_acyclic_without(g, set(c)) for c in itertools.combinations(g, size)))
        want = sorted((frozenset(c) for c in itertools.combinations(g, k)
                       if is_acyclic_without(g, set(c))), key=sorted)
        assert _minimum_sets(g, k) == want
        several += len(want) > 1
    assert several >= 20
