"""Metrics, the dependency graph and the minimum feedback vertex set (against brute force)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fvs_support import brute_force_fvs
from rearrange import Scene, action_bound, direct_path, lower_bounds
from rearrange.bounds import dependency_graph, greedy_fvs, is_acyclic_without, minimum_fvs
from rearrange.metrics import tool_path


@st.composite
def digraphs(draw: st.DrawFn) -> nx.DiGraph:
    n = draw(st.integers(1, 8))
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=24))
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from(edges)
    return g


@settings(max_examples=120, deadline=None)
@given(digraphs())
def test_exact_fvs_matches_brute_force(g: nx.DiGraph) -> None:
    fvs = minimum_fvs(g, time_limit=5.0)
    assert fvs.optimal
    assert is_acyclic_without(g, fvs.nodes)
    assert fvs.size == brute_force_fvs(g) == fvs.lower_bound


@settings(max_examples=60, deadline=None)
@given(digraphs())
def test_greedy_fvs_is_a_feedback_set(g: nx.DiGraph) -> None:
    s = greedy_fvs(g)
    assert is_acyclic_without(g, s)
    assert len(s) >= brute_force_fvs(g)


def test_fvs_on_large_random_graph_is_valid_and_bounded() -> None:
    rng = np.random.default_rng(3)
    g = nx.gnp_random_graph(60, 0.06, seed=int(rng.integers(1 << 30)), directed=True)
    fvs = minimum_fvs(g, time_limit=5.0)
    assert is_acyclic_without(g, fvs.nodes)
    assert fvs.lower_bound <= fvs.size <= len(greedy_fvs(g))


def test_timeout_gives_unproven_but_valid_answer() -> None:
    g = nx.gnp_random_graph(80, 0.15, seed=1, directed=True)
    fvs = minimum_fvs(g, time_limit=1e-9)
    assert is_acyclic_without(g, fvs.nodes)
    assert fvs.lower_bound <= fvs.size
    assert not fvs.optimal


def test_dependency_graph_of_example(example: Scene) -> None:
    g = dependency_graph(example)
    ids = example.ids
    edges = {(ids[a], ids[b]) for a, b in g.edges}
    # object 1's goal (168, 164) is covered by object 6's start (184, 144): 6 must move first
    assert (6, 1) in edges
    assert all(a != b for a, b in edges)
    b = lower_bounds(example)
    assert b.fvs.optimal and b.fvs.size == 1
    assert action_bound(example) == 8


def test_cycle_fixtures(swap_pair: Scene, cycle3: Scene, trivial: Scene) -> None:
    assert action_bound(swap_pair) == 3
    assert action_bound(cycle3) == 4
    assert action_bound(trivial) == 2
    assert direct_path(swap_pair) == pytest.approx(80)


def test_tool_path_with_and_without_home() -> None:
    picks = np.array([[0.0, 0.0], [10.0, 0.0]])
    places = np.array([[0.0, 10.0], [10.0, 10.0]])
    assert tool_path(picks, places) == (20.0, pytest.approx(np.hypot(10, 10)))
    loaded, empty = tool_path(picks, places, home=(0.0, 0.0))
    assert loaded == 20.0 and empty == pytest.approx(np.hypot(10, 10) + np.hypot(10, 10))
    assert tool_path(np.zeros((0, 2)), np.zeros((0, 2)), home=(1.0, 1.0)) == (0.0, 0.0)
