"""The dependency planner's construction walk (walk.py): resuming from a prefix, the beam, and
the small-graph minimum FVS."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from dependency_support import valid, walked_scene

from rearrange import Scene
from rearrange.bounds import minimum_fvs
from rearrange.generate import generate
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.walk import BuildParams, beam, construct, small_fvs


@pytest.fixture
def walked() -> tuple[Scene, Instance, list]:
    return walked_scene()


def test_walk_resumes_from_the_middle_of_a_plan(walked) -> None:
    scene, inst, moves = walked
    rng = np.random.default_rng(4)
    for cut in (0, len(moves) // 2, len(moves) - 1):
        again, why = construct(inst, (), rng, BuildParams(noise=0.4), prefix=moves[:cut])
        assert again is not None, why
        assert again[:cut] == moves[:cut]
        assert valid(scene, again)


def test_beam_finds_valid_plans(walked) -> None:
    scene, inst, _ = walked
    found, why = beam(inst, minimum_fvs(inst.graph).nodes, np.random.default_rng(0),
                      BuildParams(), width=3, branch=2)
    assert found is not None, why
    assert valid(scene, found)


def test_small_fvs_is_minimum_on_small_graphs() -> None:
    rng = np.random.default_rng(5)
    for _ in range(30):
        g = nx.gnp_random_graph(9, 0.25, seed=int(rng.integers(1 << 30)), directed=True)
        g.remove_edges_from(nx.selfloop_edges(g))
        ours = small_fvs(g)
        assert nx.is_directed_acyclic_graph(g.subgraph(set(g) - ours))
        assert len(ours) == minimum_fvs(g).size


def bit_small_fvs(g: nx.DiGraph, without: set[int], edges_of: dict[int, tuple[int, ...]]
                  ) -> frozenset[int]:
    """The reference: ``small_fvs`` as bit sets through ``fvs_bits`` (the path before the
    successor-list shortcut for large graphs)."""
    from rearrange.bounds.fvs import fvs_bits
    from rearrange.planners.dependency.walk import WALK_FVS_CHECKS

    nodes = sorted(v for v in g if v not in without)
    pos = {v: i for i, v in enumerate(nodes)}
    out = [sum(1 << pos[w] for w in (edges_of.get(v, g.succ[v])) if w in pos) for v in nodes]
    bits = fvs_bits(out, (1 << len(nodes)) - 1, budget=WALK_FVS_CHECKS)
    return frozenset(nodes[i] for i in range(len(nodes)) if bits >> i & 1)


@pytest.mark.parametrize("seed", range(6))
def test_small_fvs_on_large_graphs_equals_the_bit_set_search(seed: int) -> None:
    """Graphs of 250-700 nodes (cores on both sides of the shortcut's threshold), with nodes
    left out, replaced edges and self-loops: the same set as ``fvs_bits``."""
    rng = np.random.default_rng(90 + seed)
    n = int(rng.integers(250, 700))
    g = nx.gnp_random_graph(n, float(rng.uniform(1.2, 3.0)) / n, seed=seed, directed=True)
    if seed % 2:
        g.remove_edges_from(nx.selfloop_edges(g))
    else:
        g.add_edges_from((v, v) for v in rng.choice(n, 3, replace=False).tolist())
    a, b = rng.choice(n, 2, replace=False).tolist()
    cases = [(set(), {}), ({a}, {}),
             (set(), {b: tuple(sorted(rng.choice(n, 4, replace=False).tolist()))})]
    for without, edges_of in cases:
        ours = small_fvs(g, without=without, edges_of=edges_of)
        assert ours == bit_small_fvs(g, without, edges_of)
        h = g.subgraph(set(g) - without).copy()
        for v, ws in edges_of.items():
            h.remove_edges_from(list(h.out_edges(v)))
            h.add_edges_from((v, w) for w in ws if w in h)
        assert nx.is_directed_acyclic_graph(h.subgraph(set(h) - ours))


@pytest.mark.parametrize("seed", range(3))
def test_ready_set_and_upstream_follow_the_graph_along_a_walk(seed: int) -> None:
    """The walk's incremental bookkeeping equals what a scan and the built graph give."""
    from rearrange.planners.dependency.walk import GOAL, Walk, upstream

    scene = generate(12, 0.4, ("circle", "rectangle", "mixed")[seed], seed)
    inst = Instance(scene)
    walk = Walk(inst, minimum_fvs(inst.graph).nodes, BuildParams(noise=0.3 * (seed % 2)),
                np.random.default_rng(seed))
    for _ in range(60):
        scan = {int(i) for i in inst.misplaced if walk.loc[i] != GOAL and not walk.blockers[i]}
        assert walk.ready == scan
        g = walk.graph()
        for k in sorted(g)[:: max(1, len(g) // 6)]:
            parked = set(walk.plan) - {k}
            assert walk._upstream(k, parked) == upstream(g, k, parked)
        if walk.done() or walk.step() is not None:
            break
    assert len(walk.moves) > 0


def test_goal_hits_with_the_grid_equal_the_dense_matrix(monkeypatch) -> None:
    """Many goals: the goal pairs found with the grid are those of the dense distance matrix,
    in the same order (candidates spread over the plane and at the goals)."""
    from rearrange.planners.dependency import walk as mod

    scene = generate(300, 0.3, "mixed", 4, width=180.0, height=180.0)
    inst = Instance(scene)
    assert scene.n >= mod.GRID_FROM
    goals = mod._Goals(inst)
    rng = np.random.default_rng(2)
    found = 0
    for k in rng.choice(scene.n, 10, replace=False).tolist():
        poses = np.vstack([scene.goals[rng.integers(0, scene.n, 60)] + rng.normal(0, 3, (60, 3)),
                           np.column_stack([rng.uniform(0, 180, (60, 2)),
                                            rng.uniform(0, 360, 60)])])
        grid = goals.hits(k, poses)
        monkeypatch.setattr(mod, "GRID_FROM", 10**9)
        dense = goals.hits(k, poses)
        monkeypatch.setattr(mod, "GRID_FROM", 256)
        assert np.array_equal(grid[0], dense[0]) and np.array_equal(grid[1], dense[1])
        found += len(dense[0])
    assert found > 0


def test_sample_scale_leaves_small_scenes_alone_and_is_bounded() -> None:
    """Up to LARGE_SCENE objects the walk samples BuildParams.samples (the recorded plans rest
    on it); beyond, more, never above MAX_SAMPLE_SCALE times."""
    from rearrange.planners.dependency.walk import (
        LARGE_SCENE,
        MAX_SAMPLE_SCALE,
        Walk,
        sample_scale,
    )

    assert all(sample_scale(n) == 1 for n in range(0, LARGE_SCENE + 1))
    scales = [sample_scale(n) for n in range(LARGE_SCENE + 1, 20_000, 97)]
    assert scales == sorted(scales) and scales[0] > 1 and scales[-1] == MAX_SAMPLE_SCALE
    inst = Instance(generate(12, 0.3, "rectangle", 0))
    assert Walk(inst, (), BuildParams(samples=50), np.random.default_rng(0)).samples == 50
