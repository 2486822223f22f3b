"""The paper's constructive heuristic (section 2.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rearrange import Plan, Scene, validate
from rearrange.bounds import action_bound
from rearrange.generate import generate
from rearrange.metrics import plan_metrics
from rearrange.planners import constructive
from rearrange.planners.constructive import Params, propose
from rearrange.raster import Raster
from rearrange.result import Result, Status
from rearrange.stop import make_stop


def run(scene: Scene, seed: int = 0, **params: object) -> Result:
    return constructive.plan(scene, make_stop(), np.random.default_rng(seed), Params(**params))


@pytest.fixture(scope="module")
def example_run() -> Result:
    from rearrange.api import example_scene

    return run(example_scene(), seed=0)


def test_example_population_is_valid_and_spread_like_the_paper(example_run) -> None:
    r = example_run
    assert r.status is Status.FEASIBLE
    pop: list[Plan] = r.info["population"]
    assert r.info["finished"] == len(pop) == 30
    for p in pop:
        assert validate(p).valid
    lengths = [len(p) for p in pop]
    scene = pop[0].scene
    # No plan beats the action bound; the paper reports 11-18 steps for this scene.
    assert min(lengths) >= action_bound(scene)
    assert min(lengths) >= 9 and max(lengths) <= 24 and len(set(lengths)) >= 3
    costs = r.info["population_costs"]
    assert costs == pytest.approx([plan_metrics(p).path_length for p in pop])
    assert r.cost == pytest.approx(min(costs))
    assert validate(r.plan).valid


def test_stats_trace_fig4(example_run) -> None:
    stats = example_run.stats
    assert len(stats) == example_run.iterations + 1
    keys = {f"phi_{i}" for i in range(30)}
    assert keys | {"best", "mean"} == set(stats[0])
    start = Raster(example_run.plan.scene).phi12
    # Fig. 4: every solution starts from the same value...
    assert all(stats[0][k] == pytest.approx(start) for k in keys)
    # ...and ends at the goal.
    assert all(stats[-1][k] == 0.0 for k in keys)
    best = [row["best"] for row in stats]
    for row in stats:
        phis = [row[k] for k in keys]
        assert row["best"] == min(phis) and row["mean"] == pytest.approx(np.mean(phis))
    assert best[0] > best[len(best) // 2] >= best[-1] == 0.0


def test_accepted_moves_never_increase_phi12(example_run) -> None:
    for p in example_run.info["population"][:10]:
        sc = p.scene
        r = Raster(sc)
        for a in p.actions:
            before = r.phi12
            r.move(sc.index[a.object], a.place.as_tuple())
            assert r.phi12 <= before + 1e-9
        assert r.phi12 == 0.0


def test_buffer_moves_take_the_goal_heading(example_run) -> None:
    for p in example_run.info["population"]:
        sc = p.scene
        for a in p.actions:
            assert a.place.theta == sc.objects[sc.index[a.object]].goal.theta


def test_proposals_snap_to_the_goal_most_often() -> None:
    rng = np.random.default_rng(0)
    goal = np.array([10.0, 20.0, 33.0])
    draws = np.array([propose(goal, 2.0, 1.0, rng) for _ in range(4000)])
    exact = np.all(draws == goal, axis=1)
    # P(goal) = 1 - exp(-snap^2 / 2) = 0.393 for snap = 1.
    assert exact.mean() == pytest.approx(1 - math.exp(-0.5), abs=0.03)
    rest = draws[~exact]
    assert np.all(rest[:, 2] == 33.0)
    assert np.all(np.hypot(rest[:, 0] - 10, rest[:, 1] - 20) > 2.0)
    # The buffer positions are centred on the goal (the normal's mean).
    assert np.abs(rest[:, :2].mean(axis=0) - goal[:2]).max() < 0.2


def test_same_seed_same_plan(swap_pair) -> None:
    a, b, c = run(swap_pair, 5), run(swap_pair, 5), run(swap_pair, 6)
    assert a.plan.actions == b.plan.actions
    assert [p.actions for p in a.info["population"]] == [p.actions for p in b.info["population"]]
    assert a.stats == b.stats
    assert a.stats != c.stats


@pytest.mark.parametrize("name", ["trivial", "swap_pair", "cycle3"])
def test_fixtures_plan_validly(name: str, request: pytest.FixtureRequest) -> None:
    scene = request.getfixturevalue(name)
    r = run(scene, 1)
    assert r.solved and validate(r.plan).valid
    assert len(r.plan) >= action_bound(scene)
    assert all(validate(p).valid for p in r.info["population"])


def test_done_scene_gives_empty_plans(done) -> None:
    r = run(done)
    assert r.status is Status.OPTIMAL and len(r.plan) == 0 and r.cost == 0.0
    assert r.iterations == 0 and len(r.info["population"]) == 30


@pytest.mark.parametrize("seed", range(3))
def test_random_scenes_plan_validly(seed: int) -> None:
    scene = generate(6, 0.25, shape="mixed", seed=seed)
    r = run(scene, seed, population=10)
    assert r.solved, r.message
    assert validate(r.plan).valid
    assert all(validate(p).valid for p in r.info["population"])


def test_stop_and_iteration_cap_are_honoured(example_run) -> None:
    scene = example_run.plan.scene
    r = constructive.plan(scene, make_stop(iterations=2), np.random.default_rng(0), Params())
    assert r.iterations == 2 and not r.solved and r.status is Status.NO_PLAN
    r = run(scene, max_iterations=3)
    assert r.iterations == 3 and r.status is Status.NO_PLAN
    assert len(r.stats) == 4


def test_unfinished_solutions_are_dropped(example_run) -> None:
    # Enough iterations for some solutions but not all: only finished plans are returned.
    scene = example_run.plan.scene
    r = run(scene, max_iterations=40)
    pop = r.info["population"]
    assert r.solved and 0 < len(pop) == r.info["finished"] < 30
    assert all(validate(p).valid for p in pop)


@pytest.mark.parametrize("bad", [{"population": 0}, {"clone_every": 0}, {"quarter": 0.7},
                                 {"snap": -1}, {"max_iterations": -1}, {"cells": 0}])
def test_params_check_themselves(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        Params(**bad)  # type: ignore[arg-type]
