"""The dependency planner (planner.py): valid plans everywhere, action bound reached where it is
reachable, determinism, clear failures. Its parts have their own test_<module>.py beside this one.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from dependency_support import valid
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import rect
from rearrange import Scene, Status, plan, validate
from rearrange.bounds import lower_bounds, minimum_fvs
from rearrange.generate import generate
from rearrange.metrics import plan_metrics
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.planner import Params, backwards, reversed_scene
from rearrange.planners.dependency.schedule import path_length
from rearrange.planners.dependency.walk import BuildParams, construct
from rearrange.stop import MaxIterations

SLACK = 1.5  # seconds a planner may overrun its time limit on this shared machine


def run(scene: Scene, time_limit: float | None = 2.0, seed: int = 0,
        iterations: int | None = None, **params: object):
    """The planner through the public API; a short patience keeps the tests fast."""
    return plan(scene, planner="dependency", seed=seed, time_limit=time_limit,
                iterations=iterations, params={"patience": 10, **params})


def moves_of(scene: Scene, result) -> list[tuple[int, tuple[float, float, float]]]:
    return [(scene.index[a.object], a.place.as_tuple()) for a in result.plan.actions]


# ---- whole planner ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["example", "swap_pair", "trivial", "cycle3", "done"])
def test_fixtures_reach_the_action_bound(request: pytest.FixtureRequest, name: str) -> None:
    scene = request.getfixturevalue(name)
    result = run(scene)
    assert result.solved
    check = validate(result.plan)
    assert check.valid, check.reason
    assert check.metrics.actions == lower_bounds(scene).action_bound


def test_done_scene_gives_the_empty_plan(done: Scene) -> None:
    result = run(done)
    assert result.status is Status.OPTIMAL
    assert len(result.plan) == 0


def test_example_beats_the_baselines(example: Scene) -> None:
    ours = plan_metrics(run(example).plan)
    for other in ("greedy", "clear-then-place"):
        theirs = plan(example, planner=other, seed=0, time_limit=2.0)
        assert theirs.plan is not None
        m = plan_metrics(theirs.plan)
        assert (ours.actions, ours.path_length) < (m.actions, m.path_length)


@pytest.mark.parametrize("shape", ["rectangle", "circle", "ellipse", "polygon", "mixed"])
def test_random_scenes_of_every_shape(shape: str) -> None:
    for seed in (0,):
        scene = generate(8, 0.3, shape, seed)
        t0 = time.perf_counter()
        result = run(scene, time_limit=1.5)
        assert time.perf_counter() - t0 < 1.5 + SLACK
        assert result.solved, result.message
        check = validate(result.plan)
        assert check.valid, check.reason
        bounds = lower_bounds(scene)
        assert check.metrics.actions >= bounds.action_bound
        assert check.metrics.loaded_path >= bounds.direct_path - 1e-6


def test_dense_discs_are_solved_or_explained() -> None:
    # TRLB-like discs at density 0.5 (r = 151 in 1000 x 1000): buffer space is a few gaps.
    solved = 0
    for seed in range(3):
        scene = generate(7, 0.5, "circle", seed)
        t0 = time.perf_counter()
        result = run(scene, time_limit=2.0)
        # A budget shorter than the first plan's grace may be overrun by it (a first plan, or
        # a proof, is worth a short wait: docs/dependency.md, section 4).
        assert time.perf_counter() - t0 < 2.0 + Params().first_grace + SLACK
        if result.solved:
            solved += 1
            assert validate(result.plan).valid
        else:
            assert result.status in (Status.NO_PLAN, Status.INFEASIBLE)
            assert result.message
    assert solved >= 2


def test_same_seed_same_plan() -> None:
    scene = generate(10, 0.4, "circle", 3)
    a = run(scene, time_limit=None, iterations=5)
    b = run(scene, time_limit=None, iterations=5)
    assert a.iterations == b.iterations == 5
    assert a.plan is not None and b.plan is not None
    assert a.plan.actions == b.plan.actions


def test_a_run_the_clock_ended_is_reproduced_by_its_iteration_count() -> None:
    # Large enough that the loop cannot converge in four seconds (patience 400; about 36
    # iterations here), small enough that the first plan comes well inside them on a slow machine.
    # On a loaded machine the budget doubles until the run has what the test needs.
    scene = generate(30, 0.4, "circle", 2)
    for limit in (4.0, 8.0, 16.0):
        timed = run(scene, time_limit=limit, patience=400)
        if timed.iterations >= 1 and timed.info["fvs_optimal"]:
            break
    assert timed.solved and 1 <= timed.iterations < 400  # ended by the clock, not patience
    assert not timed.info.get("cut_short") and timed.info["fvs_optimal"]
    again = run(scene, time_limit=None, iterations=timed.iterations, patience=400)
    assert again.iterations == timed.iterations
    assert again.plan is not None and timed.plan is not None
    assert again.plan.actions == timed.plan.actions


def test_converged_runs_agree_under_a_time_limit(example: Scene) -> None:
    a, b = run(example, seed=4), run(example, seed=4)
    assert a.plan.actions == b.plan.actions


def test_stop_is_honoured() -> None:
    scene = generate(40, 0.4, "circle", 0)
    t0 = time.perf_counter()
    result = run(scene, time_limit=1.0)
    # The first construction may overrun by first_grace; on a loaded machine it can need it.
    assert time.perf_counter() - t0 < 1.0 + Params().first_grace + SLACK
    assert result.solved and validate(result.plan).valid
    res = plan(scene, planner="dependency", seed=0, time_limit=None, stop=MaxIterations(3))
    assert res.iterations <= 3


def test_no_first_move_is_reported_quickly() -> None:
    # Two squares fill the workspace and must swap: nothing can move at all.
    scene = Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 50},
                             "objects": [rect("a", 50, 50, (25, 25), (75, 25)),
                                         rect("b", 50, 50, (75, 25), (25, 25))]})
    t0 = time.perf_counter()
    result = run(scene, time_limit=5.0)
    assert time.perf_counter() - t0 < 2.0
    assert result.plan is None
    # Neither square can be placed anywhere but at its start: proven, with the method named.
    assert result.status is Status.INFEASIBLE
    assert "proven by reachable regions" in result.message
    assert result.info["proof"] == "reachable regions"


def test_never_more_actions_than_clear_then_place(swap_pair: Scene, cycle3: Scene,
                                                  trivial: Scene) -> None:
    scenes = [swap_pair, cycle3, trivial] + [generate(6, 0.25, s, seed)
                                             for s in ("rectangle", "mixed") for seed in (0, 1)]
    for scene in scenes:
        theirs = plan(scene, planner="clear-then-place", seed=0, time_limit=2.0)
        if theirs.plan is None:
            continue
        ours = run(scene)
        assert ours.solved
        assert len(ours.plan) <= len(theirs.plan)


def test_obstacles_clearance_home_and_every_shape() -> None:
    shapes = [{"type": "rectangle", "width": 30, "height": 20}, {"type": "circle", "radius": 12},
              {"type": "ellipse", "width": 30, "height": 16},
              {"type": "polygon", "points": [[0, 0], [30, 0], [0, 20]]}]
    poses = [((30, 30, 0), (160, 30, 0)), ((160, 30, 0), (30, 30, 0)),
             ((160, 90, 30), (30, 90, 0)), ((20, 80, 0), (150, 80, 0))]
    scene = Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 200, "ymax": 120},
        "home": {"x": 0, "y": 0}, "clearance": 2.0,
        "obstacles": [{"shape": {"type": "rectangle", "width": 20, "height": 60},
                       "pose": {"x": 100, "y": 60}}],
        "objects": [{"id": name, "shape": shape,
                     "start": {"x": s[0], "y": s[1], "theta": s[2]},
                     "goal": {"x": g[0], "y": g[1], "theta": g[2]}}
                    for name, shape, (s, g) in zip("abcd", shapes, poses, strict=True)]})
    result = run(scene)
    assert result.solved
    check = validate(result.plan)
    assert check.valid, check.reason
    assert check.metrics.actions == lower_bounds(scene).action_bound


def test_home_legs_are_counted(example: Scene) -> None:
    scene = example.replace(home={"x": 0.0, "y": 0.0})
    result = run(scene)
    assert result.solved and validate(result.plan).valid
    inst = Instance(scene)
    assert path_length(inst, moves_of(scene, result)) == pytest.approx(
        plan_metrics(result.plan).path_length)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 6), d=st.sampled_from([0.1, 0.25]),
       shape=st.sampled_from(["rectangle", "circle", "ellipse", "polygon", "mixed"]),
       seed=st.integers(0, 10_000))
def test_any_generated_scene_gives_a_valid_plan(n: int, d: float, shape: str, seed: int) -> None:
    scene = generate(n, d, shape, seed, width=300, height=300)
    result = run(scene, time_limit=2.0)
    if result.plan is not None:
        assert validate(result.plan).valid


def test_reversed_plans_run_backwards_are_valid() -> None:
    scene = generate(10, 0.4, "ellipse", 2)
    rscene = reversed_scene(scene)
    rinst = Instance(rscene)
    moves, why = construct(rinst, minimum_fvs(rinst.graph).nodes, np.random.default_rng(0),
                           BuildParams())
    assert moves is not None, why
    assert valid(rscene, moves)
    assert valid(scene, backwards(rinst, moves))


def test_first_plan_comes_from_the_reversed_scene_when_the_forward_walk_stalls(
        monkeypatch) -> None:
    """The reversed scene's instance is built only when the first plan needs it: here the
    forward first walk stalls, so the first plan heard is the reversed walk's, run backwards
    (the one-shot, which plans this scene with its exact shifts, is switched off: this is
    about the walks)."""
    import dataclasses

    from rearrange.planners.dependency import planner as dependency_planner
    from rearrange.planners.dependency.planner import _small_fvs_per_component

    monkeypatch.setattr(dependency_planner, "one_shot", lambda *args, **kwargs: None)

    scene = generate(6, 0.5, "circle", 13)
    inst = Instance(scene)
    rng = np.random.default_rng(0)
    own = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])
    bp = dataclasses.replace(Params().build, noise=0.0)
    forward, _ = construct(inst, _small_fvs_per_component(inst.graph), own, bp)
    assert forward is None  # the premise: the forward walk stalls
    rinst = Instance(reversed_scene(scene))
    reverse, _ = construct(rinst, _small_fvs_per_component(rinst.graph), own, bp)
    assert reverse is not None
    heard = []
    res = plan(scene, planner="dependency", seed=0, time_limit=None, iterations=1,
               on_plan=heard.append)
    assert res.info["first_plan_s"] is not None
    first = heard[0]
    assert validate(first).valid
    assert [(scene.index[a.object], a.place.as_tuple()) for a in first.actions] == \
        backwards(rinst, reverse)


def test_a_starved_fvs_search_is_reported_and_does_not_change_the_plan_with_where_it_stopped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # On a loaded machine the exact FVS search ran out of its time (its import ate it) and
    # returned the greedy set: the same size, "optimal" too, but other objects, so the same seed
    # and iteration count gave another plan, unreported. Here the clock is moved on by each
    # search's whole budget (no timing): once after a search starved of time, once after one
    # that finished exactly; the planner must not tell them apart, and must say so.
    from rearrange.planners.dependency import planner as dep

    scene = generate(6, 0.4, "circle", 5)
    graph = Instance(scene).graph
    starved_set, exact_set = minimum_fvs(graph, 0.0), minimum_fvs(graph, 5.0)
    assert starved_set.nodes != exact_set.nodes and starved_set.optimal  # what went unseen
    real_fvs, real_clock = dep.minimum_fvs, time.perf_counter
    shift = [0.0]
    monkeypatch.setattr(time, "perf_counter", lambda: real_clock() + shift[0])

    def late(seconds_given: float):
        def fvs(g, seconds: float):
            out = real_fvs(g, seconds_given)
            shift[0] += seconds  # the clock shows the search's whole time spent
            return out
        return fvs

    plans = []
    for given_ in (0.0, 5.0):
        monkeypatch.setattr(dep, "minimum_fvs", late(given_))
        res = run(scene, time_limit=None, iterations=3)
        assert res.iterations == 3 and res.info["fvs_cut"]
        assert validate(res.plan).valid
        plans.append(res.plan.actions)
    assert plans[0] == plans[1]
    monkeypatch.setattr(dep, "minimum_fvs", real_fvs)
    fair = run(scene, time_limit=None, iterations=3)
    assert "fvs_cut" not in fair.info and fair.info["fvs"] == sorted(exact_set.nodes)
    assert validate(fair.plan).valid


def test_a_cut_search_reports_the_smaller_clock_free_set(monkeypatch: pytest.MonkeyPatch) -> None:
    """A search that used its whole time and returned a poor set: ``info["fvs"]`` is the
    smaller clock-free set the loop plans with, ``fvs_optimal`` true only when it meets the
    proven bound."""
    from rearrange.bounds import FVS, is_acyclic_without
    from rearrange.planners.dependency import planner as dep

    scene = generate(6, 0.4, "circle", 5)
    graph = Instance(scene).graph
    exact = minimum_fvs(graph, 5.0)
    real_clock = time.perf_counter
    shift = [0.0]
    monkeypatch.setattr(time, "perf_counter", lambda: real_clock() + shift[0])

    def cut(g, seconds: float) -> FVS:
        shift[0] += seconds  # the clock shows the search's whole time spent
        return FVS(frozenset(g.nodes), exact.lower_bound, False)  # every node: an FVS, poor

    monkeypatch.setattr(dep, "minimum_fvs", cut)
    res = run(scene, time_limit=None, iterations=2)
    assert res.info["fvs_cut"] and validate(res.plan).valid
    got = set(res.info["fvs"])
    assert is_acyclic_without(graph, got) and len(got) < graph.number_of_nodes()
    assert res.info["fvs_optimal"] == (len(got) == exact.lower_bound)
    assert res.info["fvs_optimal"]  # this scene's clock-free set is a minimum one


def test_first_buffer_set_takes_the_reduced_greedy_set_on_large_components_only() -> None:
    """Components above FIRST_REDUCED_FROM nodes get the reduced greedy set when it is smaller
    (an FVS either way, never larger than small_fvs); smaller components keep small_fvs."""
    import networkx as nx

    from rearrange.bounds.fvs import reduced_greedy_fvs
    from rearrange.planners.dependency.planner import FIRST_REDUCED_FROM, _small_fvs_per_component
    from rearrange.planners.dependency.walk import small_fvs

    taken = 0
    for seed in range(4):
        big = FIRST_REDUCED_FROM + 60
        g = nx.gnp_random_graph(big, 2.5 / big, seed=seed, directed=True)
        # a small strongly connected component beside it: a 4-node ring with a chord
        g.add_edges_from([(500, 501), (501, 502), (502, 503), (503, 500), (502, 500)])
        g.remove_edges_from(nx.selfloop_edges(g))
        cache: list[frozenset[int]] = []
        got = _small_fvs_per_component(g, cache)
        assert nx.is_directed_acyclic_graph(g.subgraph(set(g) - got))
        for comp in nx.strongly_connected_components(g):
            if len(comp) < 2:
                continue
            mine, plain = got & comp, small_fvs(g.subgraph(comp))
            if len(comp) > FIRST_REDUCED_FROM:
                assert cache == [reduced_greedy_fvs(g)]
                assert len(mine) <= len(plain)
                taken += mine != plain
            else:
                assert mine == plain
    assert taken > 0
