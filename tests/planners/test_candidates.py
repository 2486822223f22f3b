"""The shared candidate-pose table and best-first search (rearrange.planners.candidates)."""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rearrange.planners.candidates import PoseTable, best_first


def random_table(rng: np.random.Generator, m: int, max_count: int, density: float
                 ) -> tuple[PoseTable, set[tuple[int, int]]]:
    """A table of ``m`` objects with random conflicts; also the conflicting global pairs."""
    counts = rng.integers(2, max_count + 1, size=m)
    poses = [rng.uniform(0, 10, size=(int(c), 3)) for c in counts]
    first = np.concatenate([[0], np.cumsum(counts)])
    owner = np.repeat(np.arange(m), counts)
    pairs = {(a, b) for a, b in itertools.combinations(range(int(first[-1])), 2)
             if owner[a] != owner[b] and rng.random() < density}
    a = np.array([p[0] for p in pairs], dtype=np.intp)
    b = np.array([p[1] for p in pairs], dtype=np.intp)
    return PoseTable.from_pairs(np.arange(m) + 10, poses, a, b), pairs


def clash(pairs: set[tuple[int, int]], a: int, b: int) -> bool:
    return (min(a, b), max(a, b)) in pairs


def brute_free(table: PoseTable, pairs: set[tuple[int, int]], u: int, state: tuple[int, ...]
               ) -> list[bool]:
    first = table.first
    return [not any(clash(pairs, int(first[u]) + loc, int(first[v]) + state[v])
                    for v in range(table.m) if v != u)
            for loc in range(int(first[u + 1] - first[u]))]


def reachable(table: PoseTable, pairs: set[tuple[int, int]], start: tuple[int, ...]
              ) -> set[tuple[int, ...]]:
    """Every arrangement reachable from ``start`` by one-object moves (breadth first)."""
    seen = {start}
    todo = deque([start])
    while todo:
        s = todo.popleft()
        for u in range(table.m):
            for loc, ok in enumerate(brute_free(table, pairs, u, s)):
                child = (*s[:u], loc, *s[u + 1:])
                if ok and loc != s[u] and child not in seen:
                    seen.add(child)
                    todo.append(child)
    return seen


def test_table_layout_and_free_match_brute_force() -> None:
    rng = np.random.default_rng(3)
    table, pairs = random_table(rng, 4, 5, 0.3)
    assert table.m == 4 and list(table.objects) == [10, 11, 12, 13]
    assert table.poses.shape == (int(table.first[-1]), 3)
    for u in range(table.m):
        assert np.array_equal(table.object_poses(u), table.poses[table.first[u]:table.first[u + 1]])
        # Own rows never block.
        assert not table.blocked[u][table.first[u]:table.first[u + 1]].any()
    for state in itertools.islice(itertools.product(*[range(int(c)) for c in table.counts()]),
                                  0, None, 7):
        for u in range(table.m):
            assert list(table.free(u, state)) == brute_free(table, pairs, u, state)


def test_goal_hits_name_the_objects_whose_goal_a_candidate_hits() -> None:
    rng = np.random.default_rng(5)
    table, pairs = random_table(rng, 5, 4, 0.25)
    hits = table.goal_hits(1)
    for g in range(int(table.first[-1])):
        owner = int(np.searchsorted(table.first, g, side="right") - 1)
        want = sum(1 << u for u in range(table.m)
                   if u != owner and clash(pairs, g, int(table.first[u]) + 1))
        assert hits[g] == want


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 3), density=st.floats(0.05, 0.6))
def test_best_first_is_complete_and_its_moves_are_free(seed: int, m: int, density: float
                                                       ) -> None:
    rng = np.random.default_rng(seed)
    table, pairs = random_table(rng, m, 4, density)
    start, goal = (0,) * m, (1,) * m
    # Start and goal arrangements may themselves clash; the search only needs free moves.
    found = best_first(table, start, goal, lambda s: lambda u, loc, c: float(sum(c)),
                       lambda e, n: False)
    can = goal in reachable(table, pairs, start)
    assert (found.moves is not None) == can
    assert found.exhausted == (not can)
    if found.moves is not None:
        state = list(start)
        for u, loc in found.moves:
            assert loc != state[u]
            assert brute_free(table, pairs, u, tuple(state))[loc]
            state[u] = loc
        assert tuple(state) == goal


def test_halt_ends_the_search_without_a_plan() -> None:
    rng = np.random.default_rng(1)
    table, _ = random_table(rng, 3, 5, 0.1)
    calls: list[int] = []

    def halt(expanded: int, stored: int) -> bool:
        calls.append(expanded)
        return expanded >= 1

    found = best_first(table, (0, 0, 0), (1, 1, 1), lambda s: lambda u, loc, c: 0.0, halt)
    assert found.moves is None and not found.exhausted
    assert found.expanded == 1 and calls == [0, 1]


def test_start_at_goal_needs_no_move() -> None:
    table, _ = random_table(np.random.default_rng(0), 2, 3, 0.0)
    found = best_first(table, (1, 1), (1, 1), lambda s: lambda u, loc, c: 0.0,
                       lambda e, n: False)
    assert found.moves == [] and not found.exhausted
