"""Shared by the FVS tests: the exact reference."""

from __future__ import annotations

import itertools

import networkx as nx

from rearrange.bounds import is_acyclic_without


def brute_force_fvs(g: nx.DiGraph) -> int:
    """Size of a minimum FVS by trying every set in size order (small graphs only)."""
    nodes = sorted(g)
    for size in range(len(nodes) + 1):
        for subset in itertools.combinations(nodes, size):
            if is_acyclic_without(g, set(subset)):
                return size
    raise AssertionError("unreachable")
