"""Order optimisation (rearrange.planners.tour) against brute force on small random instances."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rearrange.planners.tour import (
    EXACT_LIMIT,
    OR_OPT_MAX,
    Problem,
    Tour,
    _or_opt_pass,
    _two_opt_pass,
    held_karp,
    local_search,
    nearest_neighbour,
    solve,
)


def brute_force(problem: Problem) -> Tour:
    """The optimal order by enumerating every permutation (the oracle), vectorised."""
    n = problem.n
    perms = np.array(list(itertools.permutations(range(n))), dtype=np.intp).reshape(-1, n)
    rank = np.empty_like(perms)
    rank[np.arange(len(perms))[:, None], perms] = np.arange(n)
    a, b = np.nonzero(problem.prec)
    ok = np.all(rank[:, a] < rank[:, b], axis=1)
    assert ok.any(), "instance has no feasible order"
    perms = perms[ok]
    seq = np.hstack([np.full((len(perms), 1), n), perms, np.full((len(perms), 1), n + 1)])
    costs = problem.cost[seq[:, :-1], seq[:, 1:]].sum(axis=1)
    k = int(np.argmin(costs))
    return Tour(tuple(int(v) for v in perms[k]), float(costs[k]), True)


def random_precedence(rng: np.random.Generator, n: int, count: int) -> list[tuple[int, int]]:
    """``count`` acyclic precedences: pairs ordered along a hidden random permutation."""
    hidden = rng.permutation(n)
    pairs = []
    for _ in range(count):
        a, b = sorted(rng.choice(n, 2, replace=False))
        pairs.append((int(hidden[a]), int(hidden[b])))
    return pairs


def random_problem(rng: np.random.Generator, n: int, precedence: bool) -> Problem:
    """Random picks and places in a 100 x 100 square, random origin/destination presence."""
    starts, ends = rng.uniform(0, 100, (n, 2)), rng.uniform(0, 100, (n, 2))
    origin = rng.uniform(0, 100, 2) if rng.random() < 0.5 else None
    dest = rng.uniform(0, 100, 2) if rng.random() < 0.5 else None
    before = random_precedence(rng, n, int(rng.integers(1, n + 1))) if precedence and n > 1 else []
    return Problem.from_points(starts, ends, origin, dest, before)


@pytest.mark.parametrize("precedence", [False, True])
def test_held_karp_is_exact_up_to_8_items(precedence: bool) -> None:
    rng = np.random.default_rng(11 + precedence)
    for n in [1, 2, 3, 4, 5, 6, 7, 8, 8]:
        p = random_problem(rng, n, precedence)
        hk = held_karp(p)
        oracle = brute_force(p)
        assert p.feasible(hk.order)
        assert hk.optimal
        assert hk.cost == pytest.approx(oracle.cost, abs=1e-9)
        assert hk.cost == pytest.approx(p.cost_of(hk.order))


def test_costs_are_asymmetric_end_to_start() -> None:
    # Item 0 picks at (0,0) and places at (10,0); item 1 picks at (10,0) and places at (0,0).
    p = Problem.from_points([[0, 0], [10, 0]], [[10, 0], [0, 0]])
    assert p.cost_of([0, 1]) == pytest.approx(0.0)
    assert p.cost_of([1, 0]) == pytest.approx(0.0)
    p = Problem.from_points([[0, 0], [20, 0]], [[10, 0], [30, 0]], origin=[0, 0],
                            destination=[0, 0])
    # origin->pick0 (0) + place0->pick1 (10) + place1->home (30)
    assert p.cost_of([0, 1]) == pytest.approx(40.0)
    # origin->pick1 (20) + place1->pick0 (30) + place0->home (10)
    assert p.cost_of([1, 0]) == pytest.approx(60.0)
    assert held_karp(p).order == (0, 1)


def test_precedence_forces_a_costlier_order() -> None:
    p = Problem.from_points([[0, 0], [20, 0]], [[10, 0], [30, 0]], origin=[0, 0],
                            destination=[0, 0], before=[(1, 0)])
    for tour in (held_karp(p), solve(p, exact_limit=0), nearest_neighbour(p)):
        assert tour.order == (1, 0)
        assert tour.cost == pytest.approx(60.0)


def test_cyclic_precedence_is_an_error() -> None:
    p = Problem.from_points(np.zeros((3, 2)), np.ones((3, 2)), before=[(0, 1), (1, 2), (2, 0)])
    with pytest.raises(ValueError, match="cyclic"):
        held_karp(p)
    with pytest.raises(ValueError, match="cyclic"):
        nearest_neighbour(p)


def test_bad_problems_are_rejected() -> None:
    with pytest.raises(ValueError, match="outside"):
        Problem.from_points(np.zeros((2, 2)), np.zeros((2, 2)), before=[(0, 2)])
    with pytest.raises(ValueError, match="itself"):
        Problem.from_points(np.zeros((2, 2)), np.zeros((2, 2)), before=[(1, 1)])
    with pytest.raises(ValueError, match="same length"):
        Problem.from_points(np.zeros((2, 2)), np.zeros((3, 2)))
    p = Problem.from_points(np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="feasible"):
        local_search(p, [0, 0])


def test_empty_and_single() -> None:
    empty = Problem.from_points(np.zeros((0, 2)), np.zeros((0, 2)), origin=[0, 0])
    assert held_karp(empty).order == () and solve(empty, exact_limit=0).order == ()
    one = Problem.from_points([[3, 4]], [[6, 8]], origin=[0, 0], destination=[0, 0])
    assert solve(one).order == (0,)
    assert solve(one).cost == pytest.approx(5.0 + 10.0)


@pytest.mark.parametrize("precedence", [False, True])
def test_heuristic_never_worse_than_nearest_neighbour(precedence: bool) -> None:
    rng = np.random.default_rng(5 + precedence)
    gaps = []
    for n in [5, 8, 8, 30, 60]:
        p = random_problem(rng, n, precedence)
        nn = nearest_neighbour(p)
        heur = solve(p, exact_limit=0)
        assert p.feasible(heur.order)
        assert heur.cost <= nn.cost + 1e-9
        assert heur.cost == pytest.approx(p.cost_of(heur.order))
        if n <= 8:
            gaps.append(heur.cost / brute_force(p).cost)
    # Or-opt + 2-opt is close to optimal on small instances (a loose, meaningful bound).
    assert max(gaps) < 1.25


def test_local_search_improves_a_bad_order() -> None:
    rng = np.random.default_rng(3)
    p = random_problem(rng, 40, precedence=True)
    # A feasible but poor order: a topological order by a random key (Kahn's algorithm).
    indeg = p.prec.sum(axis=0)
    order: list[int] = []
    done = np.zeros(p.n, dtype=bool)
    while len(order) < p.n:
        ready = np.flatnonzero(~done & (indeg == 0))
        v = int(rng.choice(ready))
        order.append(v)
        done[v] = True
        indeg = indeg - p.prec[v]
    start = p.cost_of(order)
    better = local_search(p, order)
    assert p.feasible(better.order)
    assert better.cost < 0.8 * start


def test_solve_is_exact_at_the_limit_and_fast() -> None:
    rng = np.random.default_rng(8)
    p = random_problem(rng, EXACT_LIMIT, precedence=True)
    tour = solve(p)
    assert tour.optimal and p.feasible(tour.order)
    assert tour.cost <= solve(p, exact_limit=0).cost + 1e-9


def test_from_matrix_and_time_limit() -> None:
    rng = np.random.default_rng(2)
    m = rng.uniform(1, 10, (9, 9))
    p = Problem.from_matrix(m, head=rng.uniform(0, 5, 9))
    assert held_karp(p).cost == pytest.approx(brute_force(p).cost)
    big = random_problem(rng, 80, precedence=False)
    quick = solve(big, time_limit=0.0)
    assert big.feasible(quick.order) and math.isfinite(quick.cost)
    assert quick.cost <= nearest_neighbour(big).cost + 1e-9


def _path_cost(p: Problem, seq: list[int]) -> float:
    return sum(float(p.cost[a, b]) for a, b in itertools.pairwise(seq))


def _best_candidate(p: Problem, base: float, cands: list[list[int]]) -> list[int] | None:
    """The feasible candidate of least cost below ``base`` (ties to the earliest), or None."""
    best: tuple[float, list[int]] | None = None
    for cand in cands:
        delta = _path_cost(p, cand) - base
        if delta < -1e-9 and p.feasible(cand[1:-1]) and (best is None or delta < best[0]):
            best = (delta, cand)
    return None if best is None else best[1]


def reference_or_opt_pass(p: Problem, seq: list[int]) -> bool:
    """The Or-opt sweep spelled out: whole candidate orders, costed and checked one by one."""
    m = len(seq) - 2
    improved, i = False, 1
    while i <= m:
        base = _path_cost(p, seq)
        for length in range(1, min(OR_OPT_MAX, m - i + 1) + 1):
            run, rest = seq[i: i + length], seq[:i] + seq[i + length:]
            found = None
            for piece in [run, run[::-1]] if length > 1 else [run]:
                # Insert before rest[at], every place but the run's own, left to right.
                cands = [rest[:at] + piece + rest[at:] for at in range(1, len(rest)) if at != i]
                found = _best_candidate(p, base, cands)
                if found is not None:
                    break
            if found is not None:
                seq[:] = found
                improved = True
                break
        else:
            i += 1
    return improved


def reference_two_opt_pass(p: Problem, seq: list[int]) -> bool:
    """The 2-opt sweep spelled out: for each start, the best reversal of seq[i..j]."""
    m = len(seq) - 2
    improved = False
    for i in range(1, m):
        cands = [seq[:i] + seq[i: j + 1][::-1] + seq[j + 1:] for j in range(i + 1, m + 1)]
        found = _best_candidate(p, _path_cost(p, seq), cands)
        if found is not None:
            seq[:] = found
            improved = True
    return improved


def random_topological_order(rng: np.random.Generator, p: Problem) -> list[int]:
    """A feasible order by a random key (Kahn's algorithm)."""
    indeg = p.prec.sum(axis=0)
    order: list[int] = []
    done = np.zeros(p.n, dtype=bool)
    while len(order) < p.n:
        v = int(rng.choice(np.flatnonzero(~done & (indeg == 0))))
        order.append(v)
        done[v] = True
        indeg = indeg - p.prec[v]
    return order


def test_fast_passes_agree_with_the_plain_sweeps() -> None:
    # Small integer costs: every delta is exact in both implementations and ties are common,
    # so the order in which moves are tried (and ties broken) is what is compared.
    rng = np.random.default_rng(21)
    moves = 0
    for _ in range(40):
        n = int(rng.integers(4, 16))
        before = random_precedence(rng, n, int(rng.integers(0, 2 * n)))
        p = Problem.from_matrix(
            rng.integers(0, 6, (n, n)).astype(float),
            rng.integers(0, 6, n).astype(float) if rng.random() < 0.5 else None,
            rng.integers(0, 6, n).astype(float) if rng.random() < 0.5 else None, before)
        order = random_topological_order(rng, p)
        for fast, slow in [(_or_opt_pass, reference_or_opt_pass),
                           (_two_opt_pass, reference_two_opt_pass)]:
            seq = [n, *order, n + 1]
            arr = np.array(seq, dtype=np.intp)
            assert fast(p, arr, math.inf) == slow(p, seq)
            assert arr.tolist() == seq
            moves += seq != [n, *order, n + 1]
        ref = [n, *order, n + 1]
        for _ in range(100):
            if not reference_or_opt_pass(p, ref) | reference_two_opt_pass(p, ref):
                break
        tour = local_search(p, order)
        assert list(tour.order) == ref[1:-1]
        assert p.feasible(tour.order) and tour.cost == p.cost_of(tour.order)
    # The instances exercise the moves, not just the no-move case.
    assert moves > 40
