"""bounds.fvs: the array greedy and the deadline-aware short-cycle enumeration give what the
straightforward networkx versions give; minimum_fvs on a large component."""

from __future__ import annotations

import time

import networkx as nx
import numpy as np
import pytest

from fvs_support import brute_force_fvs
from rearrange.bounds.fvs import (
    _cycles_upto3,
    disjoint_cycles,
    greedy_fvs,
    is_acyclic_without,
    minimum_fvs,
)


def reference_greedy(graph: nx.DiGraph) -> frozenset[int]:
    """The greedy as first written: networkx scans, O(nodes) per choice."""
    g = nx.DiGraph(graph)
    chosen: list[int] = []
    while True:
        changed = True
        while changed:
            changed = False
            for v in list(g):
                if g.in_degree(v) == 0 or g.out_degree(v) == 0:
                    g.remove_node(v)
                    changed = True
        if g.number_of_nodes() == 0:
            break
        loops = [v for v in g if g.has_edge(v, v)]
        v = loops[0] if loops else max(g, key=lambda u: (g.in_degree(u) * g.out_degree(u), -u))
        chosen.append(v)
        g.remove_node(v)
    result = set(chosen)
    for v in sorted(chosen, key=lambda u: graph.in_degree(u) * graph.out_degree(u)):
        if is_acyclic_without(graph, result - {v}):
            result.discard(v)
    return frozenset(result)


def random_digraph(rng: np.random.Generator, n: int, p: float, loops: bool) -> nx.DiGraph:
    g = nx.DiGraph()
    # Nodes in a shuffled order with gaps, as scene indices of a subgraph would be.
    labels = rng.permutation(3 * n)[:n].tolist()
    g.add_nodes_from(labels)
    for u in labels:
        for v in labels:
            if (u != v or loops) and rng.random() < p:
                g.add_edge(u, v)
    return g


@pytest.mark.parametrize("seed", range(60))
def test_greedy_matches_the_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    g = random_digraph(rng, n, float(rng.uniform(0.02, 0.3)), loops=seed % 3 == 0)
    got = greedy_fvs(g)
    assert got == reference_greedy(g)
    assert is_acyclic_without(g, got)


@pytest.mark.parametrize("seed", range(20))
def test_short_cycles_are_networkx_short_cycles(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    g = random_digraph(rng, int(rng.integers(2, 30)), float(rng.uniform(0.05, 0.4)),
                       loops=seed % 2 == 0)
    mine = [frozenset(c) for c in _cycles_upto3(g, float("inf"))]
    ref = {frozenset(c) for c in nx.simple_cycles(g, length_bound=3)}
    assert set(mine) == ref
    # Each cycle once, as a cycle of g.
    cycles = list(_cycles_upto3(g, float("inf")))
    assert len({tuple(c) for c in cycles}) == len(cycles)
    for c in cycles:
        assert all(g.has_edge(c[i], c[(i + 1) % len(c)]) for i in range(len(c)))


def test_a_passed_deadline_stops_the_enumeration() -> None:
    g = random_digraph(np.random.default_rng(0), 200, 0.05, loops=False)
    assert list(_cycles_upto3(g, time.perf_counter() - 1.0)) == []


def test_minimum_fvs_on_a_large_component_is_an_fvs_with_a_valid_bound() -> None:
    """A strongly connected graph above LARGE_SCC: the deadline-aware path, still an FVS."""
    rng = np.random.default_rng(4)
    n = 600
    g = nx.DiGraph()
    g.add_edges_from((i, (i + 1) % n) for i in range(n))  # one big cycle: strongly connected
    for _ in range(3 * n):
        u, v = rng.integers(0, n, size=2).tolist()
        if u != v:
            g.add_edge(u, v)
    fvs = minimum_fvs(g, time_limit=0.5)
    assert is_acyclic_without(g, fvs.nodes)
    assert 1 <= fvs.lower_bound <= fvs.size


def reference_bit_greedy(out: list[int], core: int) -> int:
    """The bit-set greedy of ``fvs_bits`` as first written (O(nodes^2) per choice)."""
    from rearrange.bounds.fvs import _bits, _core

    chosen = 0
    core = _core(out, core)
    while core:
        live = _bits(core)
        indeg = dict.fromkeys(live, 0)
        for u in live:
            for v in _bits(out[u] & core):
                indeg[v] += 1
        best = max(live, key=lambda v: ((out[v] & core).bit_count() * indeg[v], -v))
        chosen |= 1 << best
        core = _core(out, core & ~(1 << best))
    return chosen


@pytest.mark.parametrize("seed", range(12))
def test_bit_greedy_on_large_cores_matches_the_reference(seed: int) -> None:
    from rearrange.bounds.fvs import LARGE_CORE, _core, fvs_bits

    rng = np.random.default_rng(200 + seed)
    n = int(rng.integers(LARGE_CORE + 1, 2 * LARGE_CORE))
    p = float(rng.uniform(2.5, 4.0)) / n
    out = [sum(1 << int(v) for v in np.flatnonzero(rng.random(n) < p) if v != u or seed % 4 == 0)
           for u in range(n)]
    nodes = (1 << n) - 1
    if _core(out, nodes).bit_count() <= LARGE_CORE:
        pytest.skip("the core is small: the array path is not taken")
    got = fvs_bits(out, nodes, budget=0)
    assert got == reference_bit_greedy(out, nodes)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from((u, v) for u in range(n) for v in range(n) if out[u] >> v & 1)
    assert is_acyclic_without(g, {v for v in range(n) if got >> v & 1})


@pytest.mark.parametrize("seed", range(80))
def test_the_reductions_keep_the_minimum_size(seed: int) -> None:
    """reduce_graph's kernel plus the nodes it takes is exactly as small as the graph's minimum
    FVS, and any FVS of the kernel plus those nodes is an FVS of the graph."""
    from rearrange.bounds.fvs import reduce_graph

    rng = np.random.default_rng(900 + seed)
    n = int(rng.integers(3, 11))
    g = random_digraph(rng, n, float(rng.uniform(0.1, 0.35)), loops=seed % 3 == 0)
    succ = {v: set(g.successors(v)) for v in g}
    pred = {v: set(g.predecessors(v)) for v in g}
    taken = reduce_graph(succ, pred)
    kernel = nx.DiGraph()
    kernel.add_nodes_from(succ)
    kernel.add_edges_from((v, w) for v, out in succ.items() for w in out)
    assert set(kernel) <= set(g) and not taken & set(kernel)
    assert all(w in succ and v in pred[w] for v, out in succ.items() for w in out)
    k_min = brute_force_fvs(kernel)
    assert len(taken) + k_min == brute_force_fvs(g)
    # Every minimum FVS of the kernel (and a greedy one) completes to an FVS of the graph.
    assert is_acyclic_without(g, taken | greedy_fvs(kernel))
    assert is_acyclic_without(g, taken | minimum_fvs(kernel).nodes)


@pytest.mark.parametrize("seed", range(40))
def test_the_relaxation_bound_never_exceeds_the_minimum(seed: int) -> None:
    from rearrange.bounds.fvs import _lp_bound

    rng = np.random.default_rng(1300 + seed)
    n = int(rng.integers(3, 11))
    g = random_digraph(rng, n, float(rng.uniform(0.15, 0.4)), loops=False)
    exact = brute_force_fvs(g)
    bound = _lp_bound(g, {}, time.perf_counter() + 10.0)
    assert 0 <= bound <= exact
    # With every cycle the relaxation is at least any packing of disjoint cycles.
    assert bound >= disjoint_cycles(g)


def test_minimum_fvs_reduces_large_components_and_proves_their_minimum() -> None:
    """A component above REDUCE_FROM whose minimum is known: k two-cycles strung on a long ring
    of chain nodes (the reductions merge the chains away; each two-cycle needs its own node)."""
    from rearrange.bounds.fvs import REDUCE_FROM

    k, chain = 12, 32
    g = nx.DiGraph()
    hubs = [(2 * i, 2 * i + 1) for i in range(k)]
    nxt = 2 * k
    for i, (a, b) in enumerate(hubs):
        g.add_edges_from([(a, b), (b, a)])
        prev = b
        for _ in range(chain):  # a chain from this pair to the next one closes a ring
            g.add_edge(prev, nxt)
            prev, nxt = nxt, nxt + 1
        g.add_edge(prev, hubs[(i + 1) % k][0])
    assert g.number_of_nodes() >= REDUCE_FROM and nx.is_strongly_connected(g)
    fvs = minimum_fvs(g, time_limit=30.0)
    assert is_acyclic_without(g, fvs.nodes)
    assert fvs.optimal and fvs.size == fvs.lower_bound == k


@pytest.mark.parametrize("seed", range(30))
def test_the_reduced_greedy_set_is_an_fvs_that_depends_on_the_graph_alone(seed: int) -> None:
    from rearrange.bounds.fvs import reduced_greedy_fvs

    rng = np.random.default_rng(1700 + seed)
    n = int(rng.integers(3, 11))
    g = random_digraph(rng, n, float(rng.uniform(0.1, 0.4)), loops=seed % 4 == 0)
    got = reduced_greedy_fvs(g)
    assert is_acyclic_without(g, got)
    assert len(got) >= brute_force_fvs(g)
    # The same graph built in another order gives the same set.
    h = nx.DiGraph()
    h.add_nodes_from(sorted(g, reverse=True))
    h.add_edges_from(sorted(g.edges, reverse=True))
    assert reduced_greedy_fvs(h) == got


@pytest.mark.parametrize("seed", range(40))
def test_swaps_keep_an_fvs_and_never_grow_it(seed: int) -> None:
    from rearrange.bounds.fvs import swap_improve

    rng = np.random.default_rng(2100 + seed)
    n = int(rng.integers(4, 12))
    g = random_digraph(rng, n, float(rng.uniform(0.15, 0.45)), loops=False)
    start = frozenset(g)  # every node: an FVS with room to shrink
    succ = {v: set(g.successors(v)) for v in g}
    got = swap_improve(succ, start)
    assert is_acyclic_without(g, got)
    assert brute_force_fvs(g) <= len(got) <= len(start)
    assert swap_improve(succ, start) == got  # no clock, no randomness
    greedy = greedy_fvs(g)
    better = swap_improve(succ, greedy)
    assert is_acyclic_without(g, better) and len(better) <= len(greedy)


@pytest.mark.parametrize("seed", range(40))
def test_annealing_gives_an_fvs_no_smaller_than_the_minimum(seed: int) -> None:
    from rearrange.bounds.fvs import anneal_fvs

    rng = np.random.default_rng(2500 + seed)
    n = int(rng.integers(3, 11))
    g = random_digraph(rng, n, float(rng.uniform(0.1, 0.5)), loops=seed % 3 == 0)
    succ = {v: set(g.successors(v)) for v in g}
    got = anneal_fvs(succ, np.random.default_rng(seed))
    assert is_acyclic_without(g, got)
    least = brute_force_fvs(g)
    assert len(got) >= least
    # Small graphs: the annealing finds a minimum (every self-loop node in it).
    assert len(got) == least
    assert {v for v in g if g.has_edge(v, v)} <= got
    assert anneal_fvs(succ, np.random.default_rng(seed)) == got  # the generator alone decides


def test_annealing_beats_the_greedy_on_a_large_sparse_graph() -> None:
    """A random graph of 300 nodes and out-degree about 2.5, like a crowded scene's kernel: the
    annealed set is an FVS, and smaller than the greedy's improved by swaps."""
    from rearrange.bounds.fvs import anneal_fvs, reduced_greedy_fvs, swap_improve

    rng = np.random.default_rng(7)
    g = nx.DiGraph()
    g.add_nodes_from(range(300))
    for u in range(300):
        for v in rng.choice(300, size=int(rng.integers(1, 5)), replace=False).tolist():
            if v != u:
                g.add_edge(u, int(v))
    succ = {v: set(g.successors(v)) for v in g}
    greedy = swap_improve(succ, greedy_fvs(g))
    annealed = anneal_fvs(succ, np.random.default_rng(0))
    assert is_acyclic_without(g, annealed)
    assert len(annealed) < len(greedy)
    reduced = reduced_greedy_fvs(g)
    assert is_acyclic_without(g, reduced) and len(reduced) < len(greedy)
    # reduced_greedy_fvs anneals what the reductions leave: no larger than annealing it all.
    assert len(reduced) <= len(annealed)


def test_the_order_keeps_labels_increasing_through_many_insertions_at_one_place() -> None:
    """Insertions again and again between the same two nodes halve the gap each time: the
    order renumbers before two labels meet, and every node's label stays its own."""
    from rearrange.bounds.fvs import _Order

    order = _Order(203)
    for v in range(3):
        order.insert(v, v)  # labels 0, 1, 2
    for v in range(3, 203):
        order.insert(2, v)  # always just after node 1 (label 1: floats run out after ~50)
        assert all(a < b for a, b in zip(order.labels, order.labels[1:], strict=False))
    assert order.seq == [0, 1, *range(202, 2, -1), 2]
    assert [order.pos[v] for v in order.seq] == order.labels
    order.remove(150)
    assert order.pos[150] is None and 150 not in order.seq
    assert [order.pos[v] for v in order.seq] == order.labels


@pytest.mark.parametrize("seed", range(5))
def test_annealing_does_not_depend_on_when_labels_are_renumbered(
        seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Only the order of the labels decides a move: renumbering at nearly every insertion gives
    the same set as renumbering rarely."""
    from rearrange.bounds import fvs
    from rearrange.bounds.fvs import anneal_fvs

    rng = np.random.default_rng(2900 + seed)
    g = random_digraph(rng, 40, 0.06, loops=seed % 2 == 0)
    succ = {v: set(g.successors(v)) for v in g}
    rare = anneal_fvs(succ, np.random.default_rng(seed), runs=1)
    monkeypatch.setattr(fvs, "ANNEAL_GAP", 0.75)
    assert anneal_fvs(succ, np.random.default_rng(seed), runs=1) == rare
    assert is_acyclic_without(g, rare)
