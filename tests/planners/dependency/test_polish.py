"""Post-optimisation of a schedule's order: valid, never longer, same moves, deterministic."""

from __future__ import annotations

import time

import networkx as nx
import numpy as np
import pytest

from rearrange import plan, validate
from rearrange.generate import generate
from rearrange.metrics import plan_metrics
from rearrange.planners.common import build_plan
from rearrange.planners.dependency.instance import Instance, Move
from rearrange.planners.dependency.polish import MIN_MOVES, polish
from rearrange.planners.dependency.schedule import constraints, path_length
from rearrange.scene import Scene


def _scrambled(scene: Scene, seed: int) -> list[Move]:
    """A valid schedule in a random order that respects its order constraints."""
    res = plan(scene, planner="dependency", seed=seed, iterations=2)
    assert res.solved and res.plan is not None
    moves = [(scene.index[a.object], a.place.as_tuple()) for a in res.plan.actions]
    cons = constraints(Instance(scene), moves)
    assert cons is not None
    g = nx.DiGraph(cons)
    g.add_nodes_from(range(len(moves)))
    rng = np.random.default_rng(seed)
    order: list[int] = []
    indeg = dict(g.in_degree())
    ready = [v for v, d in indeg.items() if d == 0]
    while ready:
        v = ready.pop(int(rng.integers(len(ready))))
        order.append(v)
        for w in g.successors(v):
            indeg[w] -= 1
            if indeg[w] == 0:
                ready.append(w)
    return [moves[t] for t in order]


@pytest.mark.parametrize("use_ortools", [True, False])
def test_polish_shortens_a_scrambled_schedule_and_keeps_it_valid(use_ortools: bool) -> None:
    scene = generate(16, 0.3, "rectangle", 3)
    moves = _scrambled(scene, 3)
    assert len(moves) >= MIN_MOVES
    p0 = build_plan(scene, moves, "dependency")
    assert validate(p0).valid
    out = polish(Instance(scene), moves, time.perf_counter() + 60, solutions=10,
                 use_ortools=use_ortools)
    assert sorted(out) == sorted(moves)
    p1 = build_plan(scene, out, "dependency")
    assert validate(p1).valid
    assert plan_metrics(p1).path_length < plan_metrics(p0).path_length
    # Same input, same output (a fresh instance: nothing cached).
    again = polish(Instance(scene), moves, time.perf_counter() + 60, solutions=10,
                   use_ortools=use_ortools)
    assert again == out


def test_polish_never_longer_and_leaves_small_or_late_schedules_alone() -> None:
    scene = generate(14, 0.3, "circle", 1)
    inst = Instance(scene)
    moves = _scrambled(scene, 1)
    out = polish(inst, moves, time.perf_counter() + 60, solutions=5)
    assert path_length(inst, out) <= path_length(inst, moves)
    assert polish(inst, moves, time.perf_counter() - 1.0) == moves  # deadline passed
    assert polish(inst, moves[:MIN_MOVES - 1], time.perf_counter() + 60) == moves[:MIN_MOVES - 1]


@pytest.mark.slow
def test_dependency_plans_stay_valid_and_reproducible_with_the_polish() -> None:
    scene = generate(14, 0.25, "circle", 2)
    runs = [plan(scene, planner="dependency", seed=5, iterations=1, params={"polish": p})
            for p in (0, 3, 3)]
    for r in runs:
        assert r.solved and r.plan is not None and validate(r.plan).valid
    off, a = (plan_metrics(r.plan) for r in runs[:2] if r.plan is not None)
    assert a.actions == off.actions and a.path_length <= off.path_length + 1e-9
    assert runs[1].plan is not None and runs[2].plan is not None
    assert runs[1].plan.actions == runs[2].plan.actions
