"""The exact planner against brute force over the same candidate set, its bounds and its limits."""

from __future__ import annotations

import itertools
import math
import time

import networkx as nx
import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from conftest import rect, scene_of
from rearrange import InputError, Scene, plan, validate
from rearrange.bounds import dependency_graph, lower_bounds, minimum_fvs
from rearrange.metrics import plan_metrics
from rearrange.placement import POLYGON, Footprints, conflicts
from rearrange.planners import PLANNERS, exact
from rearrange.planners.exact.search import Search
from rearrange.result import Status
from rearrange.stop import MaxIterations, MaxRuntime, make_stop

generate = pytest.importorskip("rearrange.generate").generate

#: A small candidate set keeps brute force fast: 4x4 grid cells at two headings + 3 samples
#: (no seed plan: brute force enumerates the same candidate set).
SMALL = exact.Params(grid=4, samples=3, seed_share=0)


def brute_force(
    scene: Scene, cands: exact.CandidateSet, max_actions: int
) -> tuple[int | None, float]:
    """Fewest actions, then shortest path, by enumerating every action sequence.

    Sequences are generated one action at a time, each object to any of its candidate locations
    (consecutive moves of one object included), checked with :func:`conflicts` in the
    simulator's argument order; sequences that reach the same arrangement with the tool at the
    same place are merged keeping the shortest path (the rest of the cost depends on nothing
    else). Returns ``(None, inf)`` when no sequence of at most ``max_actions`` works.
    """
    n = scene.n
    poses = cands.poses
    prints = [scene.bodies[k].prints(np.asarray(poses[k], dtype=float)) for k in range(n)]
    bad = {}
    for k, j in itertools.permutations(range(n), 2):
        nk, nj = len(prints[k]), len(prints[j])
        a = prints[k].take(np.repeat(np.arange(nk), nj))
        b = prints[j].take(np.tile(np.arange(nj), nk))
        bad[k, j] = conflicts(a, b, scene.clearance).reshape(nk, nj)
    home = None if scene.home is None else np.array([scene.home.x, scene.home.y])
    layer: dict[tuple[tuple[int, ...], int], float] = {(tuple(cands.start), -1): 0.0}
    for actions in range(max_actions + 1):
        best = math.inf
        for (locs, last), path in layer.items():
            if not any(locs):
                back = 0.0
                if home is not None and last >= 0:
                    back = float(np.hypot(*(poses[last][locs[last], :2] - home)))
                best = min(best, path + back)
        if best < math.inf:
            return actions, best
        nxt: dict[tuple[tuple[int, ...], int], float] = {}
        for (locs, last), path in layer.items():
            tool = poses[last][locs[last], :2] if last >= 0 else home
            for k in range(n):
                src = poses[k][locs[k], :2]
                reach = path + (float(np.hypot(*(src - tool))) if tool is not None else 0.0)
                for loc in range(len(poses[k])):
                    if loc == locs[k] or any(bad[k, j][loc, locs[j]] for j in range(n) if j != k):
                        continue
                    key = ((*locs[:k], loc, *locs[k + 1:]), k)
                    cost = reach + float(np.hypot(*(poses[k][loc, :2] - src)))
                    if cost < nxt.get(key, math.inf):
                        nxt[key] = cost
        layer = nxt
    return None, math.inf


def run(scene: Scene, params: exact.Params = SMALL, seed: int = 0, seconds: float = 60.0):
    return exact.plan(scene, make_stop(seconds), np.random.default_rng(seed), params)


#: Three large ellipses in a 100 x 100 box: 3 misplaced, action bound 4, but 8 actions are
#: needed over the (grid 6, 2 samples) candidate set (a planner regression: the greedy dive fails
#: here and depth-limited searches once wrongly claimed there was no plan at all).
DENSE_ELLIPSES = {
    "workspace": {"xmin": 0.0, "ymin": 0.0, "xmax": 100.0, "ymax": 100.0},
    "home": {"x": 88.033, "y": 50.979},
    "objects": [
        {"id": 1, "shape": {"type": "ellipse", "width": 49.864, "height": 29.79},
         "start": {"x": 72.556, "y": 48.248, "theta": 87.337},
         "goal": {"x": 38.937, "y": 67.333, "theta": 219.329}},
        {"id": 2, "shape": {"type": "ellipse", "width": 57.189, "height": 25.975},
         "start": {"x": 43.526, "y": 28.284, "theta": 78.851},
         "goal": {"x": 72.95, "y": 31.614, "theta": 108.506}},
        {"id": 3, "shape": {"type": "ellipse", "width": 48.685, "height": 30.511},
         "start": {"x": 15.611, "y": 44.16, "theta": 100.055},
         "goal": {"x": 27.523, "y": 28.224, "theta": 222.42}},
    ],
}
DENSE_PARAMS = exact.Params(grid=6, samples=2, seed_share=0)


def tiny_scenes() -> list[tuple[str, Scene]]:
    """Hand-made and generated 2-4 object scenes where buffers and order matter."""
    out = [
        ("swap", scene_of([rect("a", 20, 20, (30, 50), (70, 50)),
                           rect("b", 20, 20, (70, 50), (30, 50))])),
        ("cycle3", scene_of([rect(1, 20, 20, (20, 50), (50, 50)),
                             rect(2, 20, 20, (50, 50), (80, 50)),
                             rect(3, 20, 20, (80, 50), (20, 50))])),
        ("home-obstacle-rotated", scene_of(
            [rect(1, 30, 14, (30, 30, 0), (60, 62, 90)), rect(2, 30, 14, (60, 62, 0), (30, 30, 45)),
             rect(3, 12, 12, (80, 20), (60, 35))],
            home={"x": 5, "y": 95},
            obstacles=[{"shape": {"type": "rectangle", "width": 10, "height": 40},
                        "pose": {"x": 12, "y": 70}}])),
        ("clearance", scene_of([rect(1, 20, 20, (25, 50), (60, 50)),
                                rect(2, 20, 20, (60, 50), (25, 50))], clearance=4.0)),
    ]
    for n, seed in [(2, 0), (3, 1), (3, 4), (4, 2)]:
        s = generate(n, 0.25, shape="rectangle", seed=seed, width=100, height=100)
        out.append((f"generated-n{n}-s{seed}", s))
    out.append(("dense-ellipses", Scene.from_dict(DENSE_ELLIPSES)))
    return out


#: Three objects with a 4x4 grid make brute force slow; a 3x3 grid still leaves buffers.
TINY = exact.Params(grid=3, samples=2, seed_share=0)
_OPTIMA: dict[str, tuple[int | None, float]] = {}


def params_for(name: str) -> exact.Params:
    if name == "dense-ellipses":
        return DENSE_PARAMS
    return TINY if name in ("cycle3", "home-obstacle-rotated") else SMALL


def optimum(name: str, scene: Scene, limit: int) -> tuple[int | None, float]:
    """Brute force over the named scene's candidate set (seed 0), computed once per run."""
    if name not in _OPTIMA:
        cands = exact.candidate_set(scene, params_for(name), np.random.default_rng(0))
        _OPTIMA[name] = brute_force(scene, cands, limit)
    return _OPTIMA[name]


@pytest.mark.parametrize(("name", "scene"), tiny_scenes(), ids=[n for n, _ in tiny_scenes()])
def test_matches_brute_force(name: str, scene: Scene) -> None:
    params = params_for(name)
    result = run(scene, params)
    cands = exact.candidate_set(scene, params, np.random.default_rng(0))
    limit = int(scene.misplaced.sum()) * 2 + 2
    actions, path = optimum(name, scene, limit)
    if actions is None:
        assert result.plan is None or len(result.plan.actions) > limit
        return
    assert result.status is Status.OPTIMAL, result.message
    assert "optimal over the candidate set" in result.message
    assert result.plan is not None
    v = validate(result.plan)
    assert v.valid, v.reason
    assert v.metrics.actions == actions
    assert v.metrics.path_length == pytest.approx(path, abs=1e-6)
    assert result.cost == pytest.approx(path, abs=1e-6)
    assert result.info["lower_bound_actions"] == actions
    assert result.info["lower_bound_path"] == pytest.approx(path, abs=1e-6)
    # The root bounds are admissible.
    assert result.info["action_bound"] <= actions
    s = Search(scene, cands, make_stop(1.0))
    assert s.path_bound(list(cands.start), actions) <= path + 1e-6


def test_needs_actions_beyond_the_dependency_bound() -> None:
    """Deepening goes past misplaced + MFVS when buffers are scarce, and still proves optimality."""
    scene = Scene.from_dict(DENSE_ELLIPSES)
    result = run(scene, DENSE_PARAMS)
    assert result.status is Status.OPTIMAL and result.plan is not None
    bound = lower_bounds(scene).action_bound
    assert result.info["action_bound"] == bound
    assert len(result.plan.actions) == result.info["lower_bound_actions"] >= bound + 2


def test_root_action_bound_is_the_contracts() -> None:
    for n, seed in [(5, 0), (6, 1), (7, 3)]:
        scene = generate(n, 0.3, shape="mixed", seed=seed, width=300, height=300)
        cands = exact.candidate_set(scene, SMALL, np.random.default_rng(0))
        s = Search(scene, cands, make_stop(1.0))
        assert s.action_bound(list(cands.start)) == lower_bounds(scene).action_bound


@st.composite
def digraphs(draw: st.DrawFn) -> tuple[int, ...]:
    n = draw(st.integers(1, 8))
    out = draw(st.lists(st.integers(0, (1 << n) - 1), min_size=n, max_size=n))
    # No self loops: an object never blocks itself.
    return tuple(m & ~(1 << v) for v, m in enumerate(out))


@settings(max_examples=150, deadline=None)
@given(digraphs())
def test_mfvs_size_matches_the_ilp(out: tuple[int, ...]) -> None:
    g = nx.DiGraph()
    g.add_nodes_from(range(len(out)))
    g.add_edges_from((u, v) for u in range(len(out)) for v in range(len(out)) if out[u] >> v & 1)
    fvs = minimum_fvs(g, time_limit=5.0)
    assert fvs.optimal
    assert exact.mfvs_size(out) == fvs.size


def test_conflict_pairs_match_pairwise_rule() -> None:
    rng = np.random.default_rng(7)
    for clearance in (0.0, 2.0):
        k = 120
        w, h = rng.uniform(4, 20, k), rng.uniform(4, 20, k)
        xy, th = rng.uniform(0, 60, (k, 2)), rng.uniform(0, 360, k)
        geoms = np.array([shapely.affinity.rotate(shapely.box(x - a / 2, y - b / 2, x + a / 2,
                                                              y + b / 2), t, origin=(x, y))
                          for (x, y), a, b, t in zip(xy, w, h, th, strict=True)], dtype=object)
        # Exactly touching neighbours too: the borderline the shortcut must leave to the rule.
        geoms[1] = shapely.box(0, 0, 10, 10)
        geoms[2] = shapely.box(10, 0, 20, 10)
        areas = shapely.area(geoms)
        owner = np.arange(k) % 3
        prints = Footprints(np.full(k, POLYGON, dtype=np.int8), np.zeros((k, 3)),
                            np.zeros((k, 2)), areas, geoms)
        qa, qb = exact.conflict_pairs(prints, owner, clearance)
        got = set(zip(qa.tolist(), qb.tolist(), strict=True))
        want = set()
        for a, b in itertools.combinations(range(k), 2):
            if owner[a] == owner[b]:
                continue
            ga, gb = prints.take([a]), prints.take([b])
            if conflicts(ga, gb, clearance)[0] or conflicts(gb, ga, clearance)[0]:
                want.add((a, b))
        assert got == want
        assert ((1, 2) in got) == (clearance > 0)


def test_example_scene_reaches_the_action_bound(example: Scene) -> None:
    result = run(example, exact.Params())
    assert result.status is Status.OPTIMAL, result.message
    assert result.plan is not None
    v = validate(result.plan)
    assert v.valid, v.reason
    bound = lower_bounds(example).action_bound
    assert v.metrics.actions == bound == result.info["lower_bound_actions"]
    assert result.info["lower_bound_path"] == pytest.approx(v.metrics.path_length)
    cands = result.info["candidates"]
    assert cands["count"] == sum(cands["per_object"]) > 0 and "grid" in cands["how"]
    # The search never does worse than its own constructive dive.
    dive = result.info["dive"]
    assert dive is None or (dive["actions"], dive["path"]) >= (v.metrics.actions,
                                                               v.metrics.path_length - 1e-9)


def test_iteration_limit_returns_best_so_far(example: Scene) -> None:
    result = exact.plan(example, MaxIterations(3), np.random.default_rng(0),
                        exact.Params(grid=8, samples=8))
    assert result.status in (Status.FEASIBLE, Status.NO_PLAN)
    assert result.iterations <= 4
    if result.plan is not None:
        v = validate(result.plan)
        assert v.valid, v.reason
        assert result.info["lower_bound_actions"] <= v.metrics.actions
        assert result.info["lower_bound_path"] <= v.metrics.path_length + 1e-9
        assert "proven over the candidate set" in result.message


@pytest.mark.parametrize("name", ["cycle3", "home-obstacle-rotated", "dense-ellipses"])
def test_interrupted_bounds_are_valid(name: str) -> None:
    """Stopped after any number of expansions, the reported bounds never exceed the optimum."""
    scene = dict(tiny_scenes())[name]
    params = params_for(name)
    actions, path = optimum(name, scene, int(scene.misplaced.sum()) * 2 + 2)
    assert actions is not None
    for budget in (1, 2, 4, 8, 16, 32, 64, 256):
        result = exact.plan(scene, MaxIterations(budget), np.random.default_rng(0), params)
        info = result.info
        assert info["lower_bound_actions"] <= actions
        assert info["lower_bound_path"] <= path + 1e-6
        if result.plan is not None:
            m = plan_metrics(result.plan)
            assert validate(result.plan).valid
            assert (m.actions, m.path_length) >= (actions, path - 1e-6)
            if result.status is Status.OPTIMAL:
                assert m.actions == actions and m.path_length == pytest.approx(path, abs=1e-6)


@pytest.mark.parametrize("params", [exact.Params(grid=8, samples=8), exact.Params()])
def test_time_limit_is_prompt(params: exact.Params) -> None:
    # Proving this scene takes seconds; 0.2 s leaves at most the dive's plan.
    scene = generate(8, 0.3, shape="rectangle", seed=1, width=300, height=300)
    t0 = time.perf_counter()
    result = exact.plan(scene, MaxRuntime(0.2), np.random.default_rng(0), params)
    elapsed = time.perf_counter() - t0
    assert result.status in (Status.OPTIMAL, Status.FEASIBLE, Status.NO_PLAN)
    # Candidate precomputation is not interruptible; the search itself must stop at once.
    assert elapsed < 15.0
    if result.plan is not None:
        assert validate(result.plan).valid
    if result.status is not Status.OPTIMAL:
        assert result.info["lower_bound_actions"] >= lower_bounds(scene).action_bound


@settings(max_examples=10, deadline=None)
@given(n=st.integers(1, 6), density=st.sampled_from([0.1, 0.25, 0.4]),
       shape=st.sampled_from(["rectangle", "circle", "ellipse", "polygon", "mixed"]),
       seed=st.integers(0, 10_000), clearance=st.sampled_from([0.0, 3.0]))
def test_any_generated_scene_gives_a_valid_answer(
    n: int, density: float, shape: str, seed: int, clearance: float
) -> None:
    try:
        scene = generate(n, density, shape=shape, seed=seed, width=300, height=300,
                         clearance=clearance)
    except InputError:
        # One or two large shapes at density 0.4 may not fit the workspace: the generator
        # refuses such requests (tested in test_generate), so there is nothing to plan.
        assume(False)
    result = exact.plan(scene, MaxRuntime(1.0), np.random.default_rng(seed),
                        exact.Params(grid=6, samples=16))
    bound = lower_bounds(scene).action_bound
    assert result.info["action_bound"] == bound
    if result.plan is None:
        assert result.status is Status.NO_PLAN
        return
    v = validate(result.plan)
    assert v.valid, v.reason
    assert result.info["lower_bound_actions"] <= v.metrics.actions
    assert bound <= result.info["lower_bound_actions"]
    if result.status is Status.OPTIMAL:
        assert result.info["lower_bound_path"] == pytest.approx(v.metrics.path_length)
    else:
        assert result.status is Status.FEASIBLE


def test_infeasible_over_candidates_is_proven() -> None:
    # Two squares filling a 40 x 20 strip must swap: no buffer pose fits anywhere.
    scene = Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": 40, "ymax": 20},
                             "objects": [rect(1, 20, 20, (10, 10), (30, 10)),
                                         rect(2, 20, 20, (30, 10), (10, 10))]})
    result = run(scene, exact.Params())
    assert result.status is Status.NO_PLAN and result.plan is None
    assert result.info["infeasible_over_candidates"] is True
    cands = exact.candidate_set(scene, exact.Params(), np.random.default_rng(0))
    assert brute_force(scene, cands, 6) == (None, math.inf)


def test_done_and_empty_scenes(done: Scene) -> None:
    result = run(done)
    assert result.status is Status.OPTIMAL and result.plan is not None
    assert len(result.plan.actions) == 0 and result.cost == 0.0
    empty = scene_of([])
    result = run(empty)
    assert result.status is Status.OPTIMAL and result.plan is not None
    assert len(result.plan.actions) == 0


def test_same_seed_same_plan(cycle3: Scene) -> None:
    a = run(cycle3, seed=5)
    b = run(cycle3, seed=5)
    assert a.plan is not None and b.plan is not None
    assert a.plan.actions == b.plan.actions


def test_max_actions_caps_the_search(swap_pair: Scene) -> None:
    # The swap needs 3 actions: a cap of 2 stops the deepening before it starts; only the
    # constructive dive's plan (if any) comes back, unproven.
    result = run(swap_pair, exact.Params(grid=4, samples=3, max_actions=2))
    assert result.status in (Status.FEASIBLE, Status.NO_PLAN)
    assert result.info["expansions"] == 0
    assert result.info["lower_bound_actions"] == 3
    if result.plan is not None:
        assert validate(result.plan).valid and len(result.plan.actions) >= 3


def test_registered_and_callable_through_the_api(trivial: Scene) -> None:
    assert "exact" in PLANNERS
    result = plan(trivial, "exact", seed=1, time_limit=10.0, params={"grid": 6})
    assert result.status is Status.OPTIMAL and result.plan is not None
    assert result.plan.planner == "exact" and result.plan.parameters["grid"] == 6
    m = plan_metrics(result.plan)
    assert m.buffer_moves == 0 and m.actions == 2
    assert dependency_graph(trivial).number_of_edges() == 0


@pytest.mark.parametrize("bad", [{"grid": 0}, {"samples": -1}, {"max_actions": -2}])
def test_params_check_themselves(bad: dict[str, int]) -> None:
    with pytest.raises(ValueError):
        exact.Params(**bad)  # type: ignore[arg-type]


def test_seed_plan_poses_join_the_candidates_and_bound_the_result() -> None:
    # Crowded scenes where a buffer is needed: the dependency plan's buffer poses become
    # candidates, so exact never ends worse than that plan.
    seen = 0
    for seed in range(4):
        scene = generate(5, 0.45, "circle", seed)
        result = exact.plan(scene, MaxRuntime(4.0), np.random.default_rng(seed), exact.Params())
        info = result.info
        assert "seed" in info and info["seed"]["planner"] == "dependency"
        if result.plan is None:
            assert info["seed"]["actions"] == 0
            continue
        v = validate(result.plan)
        assert v.valid, v.reason
        if not info["seed"]["actions"]:
            continue  # the short dependency run found nothing; the search did
        assert (v.metrics.actions, v.metrics.path_length) <= (
            info["seed"]["actions"], info["seed"]["path"] + 1e-6)
        if v.metrics.buffer_moves:
            assert "dependency-planner plan" in info["candidates"]["how"]
        seen += 1
    assert seen >= 2


def test_seed_share_zero_keeps_the_plain_candidate_set(cycle3: Scene) -> None:
    plain = exact.plan(cycle3, make_stop(5.0), np.random.default_rng(0), TINY)
    assert "seed" not in plain.info
    cands = exact.candidate_set(cycle3, TINY, np.random.default_rng(0))
    assert plain.info["candidates"]["count"] == cands.count


ORACLE_SCENES = [
    scene_of([rect("a", 20, 20, (30, 50), (70, 50)), rect("b", 20, 20, (70, 50), (30, 50))]),
    scene_of([rect(1, 20, 20, (20, 50), (50, 50)), rect(2, 20, 20, (50, 50), (80, 50)),
              rect(3, 20, 20, (80, 50), (20, 50))]),
    *[generate(n, 0.35, shape="rectangle", seed=s, width=100, height=100)
      for n, s in [(3, 1), (4, 2), (4, 5)]],
]


@pytest.mark.parametrize("index", range(len(ORACLE_SCENES)))
def test_exact_is_the_oracle_on_tiny_scenes(index: int) -> None:
    """No heuristic needs fewer actions than exact; ``dependency`` needs exactly as many. On
    the path, a heuristic can only beat exact by placing a buffer between its candidates (the
    optimum is over the candidate set): with the exact placement rule for discs, greedy's sampled
    buffer beats exact's grid by 3.2 % on scene 3, so up to 5 % is allowed."""
    scene = ORACLE_SCENES[index]
    oracle = plan(scene, "exact", seed=0, time_limit=None)
    assert oracle.status is Status.OPTIMAL and oracle.plan is not None
    best = plan_metrics(oracle.plan)
    for name, opts in (("greedy", {}), ("clear-then-place", {}), ("dependency", {}),
                       ("ga", {"iterations": 40})):
        res = plan(scene, name, seed=0, time_limit=None, **opts)  # type: ignore[arg-type]
        if res.plan is None:
            assert name != "dependency", res.message
            continue
        assert validate(res.plan).valid
        m = plan_metrics(res.plan)
        assert m.actions >= best.actions, name
        if name == "dependency":
            assert m.actions == best.actions
        if m.actions == best.actions:
            assert m.path_length >= best.path_length * (1 - 0.05), name


def test_seed_plan_is_the_same_for_the_same_seed() -> None:
    # Without a time limit the seed run ends by its iteration cap or patience, never the
    # clock: the same candidate set and plan on any machine (the search is capped by nodes).
    scene = generate(6, 0.4, "circle", 1)
    a = exact.plan(scene, MaxIterations(3000), np.random.default_rng(3), exact.Params())
    b = exact.plan(scene, MaxIterations(3000), np.random.default_rng(3), exact.Params())
    assert a.info["seed"]["by_clock"] is False
    assert a.info["seed"]["iterations"] <= exact.Params().seed_iterations
    assert a.info["candidates"]["count"] == b.info["candidates"]["count"]
    assert a.plan is not None and b.plan is not None and a.plan.actions == b.plan.actions
