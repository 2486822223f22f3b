"""Order optimisation for pick-and-place moves: an asymmetric open-path TSP with precedence.

An item is one move (pick point, place point); going from ``a`` to ``b`` costs the empty travel
``distance(end_a, start_b)``, with an optional origin and destination. :func:`held_karp` is exact
up to :data:`EXACT_LIMIT` items, :func:`nearest_neighbour` and :func:`local_search` (Or-opt, 2-opt)
go beyond, :func:`solve` picks; all work on a :class:`Problem` (:meth:`Problem.from_matrix` for
callers' own costs). Details and timing: docs/planners.md, "Move order".
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Largest number of items :func:`solve` hands to the exact :func:`held_karp` by default.
EXACT_LIMIT = 12
#: Largest number of items :func:`held_karp` accepts (memory: ``2^n * n`` floats and bytes).
HELD_KARP_MAX = 16
#: Longest run of consecutive items an Or-opt move relocates.
OR_OPT_MAX = 3
#: Run starts :func:`_or_opt_pass` evaluates at once after a move (doubling while none is found;
#: 4-16 measured within 5 % of each other on the dependency planner's instances).
_BLOCK = 8


def _xy(points: NDArray[np.float64] | Sequence[Sequence[float]]) -> NDArray[np.float64]:
    """The x, y columns of ``(n, 2+)`` points as an ``(n, 2)`` array (``(0, 2)`` when empty)."""
    a = np.asarray(points, dtype=float)
    return a.reshape(0, 2) if a.size == 0 else a.reshape(len(a), -1)[:, :2]


@dataclass(frozen=True, eq=False)
class Problem:
    """An ordering problem on ``n`` items.

    ``cost`` is ``(n + 2, n + 2)``: ``cost[a, b]`` for items ``a, b < n`` is the cost of doing
    ``b`` right after ``a``; row ``n`` is the origin (``cost[n, b]``: cost of starting with
    ``b``) and column ``n + 1`` the destination (``cost[a, n + 1]``: cost of ending with ``a``).
    ``prec[a, b]`` is True when ``a`` must come before ``b``.
    """

    cost: NDArray[np.float64]
    prec: NDArray[np.bool_]

    def __post_init__(self) -> None:
        n = self.n
        if self.cost.shape != (n + 2, n + 2):
            raise ValueError(f"cost must be ({n + 2}, {n + 2}) for {n} items")
        if self.prec.shape != (n, n):
            raise ValueError(f"prec must be ({n}, {n})")
        if not np.all(np.isfinite(self.cost[: n + 1, :][:, np.r_[0:n, n + 1]])):
            raise ValueError("costs must be finite")
        if n and self.prec[np.arange(n), np.arange(n)].any():
            raise ValueError("an item cannot have to come before itself")

    @functools.cached_property
    def _node_prec(self) -> NDArray[np.bool_]:
        """``prec`` padded to ``(n + 2, n + 2)`` with the origin and destination (never bound)."""
        n = self.n
        out = np.zeros((n + 2, n + 2), dtype=bool)
        out[:n, :n] = self.prec
        return out

    @functools.cached_property
    def _cost_t(self) -> NDArray[np.float64]:
        """``cost.T`` as a contiguous copy: rows of the transposed view are strided columns,
        gathered a hundred times slower (Or-opt takes them per block of moves)."""
        return np.ascontiguousarray(self.cost.T)

    @functools.cached_property
    def _prec_t(self) -> NDArray[np.bool_]:
        """``_node_prec.T`` as a contiguous copy (as :attr:`_cost_t`)."""
        return np.ascontiguousarray(self._node_prec.T)

    @property
    def n(self) -> int:
        """Number of items."""
        return len(self.prec)

    @classmethod
    def from_matrix(
        cls,
        between: NDArray[np.float64],
        head: NDArray[np.float64] | None = None,
        tail: NDArray[np.float64] | None = None,
        before: Iterable[tuple[int, int]] = (),
    ) -> Problem:
        """A problem from item-to-item costs ``between[a, b]`` (the diagonal is ignored).

        ``head[b]`` is the cost of starting with ``b`` and ``tail[a]`` of ending with ``a``
        (zero when omitted: an open end). ``before`` lists ``(a, b)``: ``a`` before ``b``.
        """
        between = np.asarray(between, dtype=float)
        n = len(between)
        if between.shape != (n, n):
            raise ValueError("between must be a square matrix")
        cost = np.zeros((n + 2, n + 2))
        cost[:n, :n] = between
        cost[np.arange(n), np.arange(n)] = 0.0
        if head is not None:
            cost[n, :n] = np.asarray(head, dtype=float)
        if tail is not None:
            cost[:n, n + 1] = np.asarray(tail, dtype=float)
        prec = np.zeros((n, n), dtype=bool)
        for a, b in before:
            if not (0 <= a < n and 0 <= b < n):
                raise ValueError(f"precedence ({a}, {b}) names an item outside 0..{n - 1}")
            prec[a, b] = True
        return cls(cost, prec)

    @classmethod
    def from_points(
        cls,
        starts: NDArray[np.float64] | Sequence[Sequence[float]],
        ends: NDArray[np.float64] | Sequence[Sequence[float]],
        origin: NDArray[np.float64] | Sequence[float] | None = None,
        destination: NDArray[np.float64] | Sequence[float] | None = None,
        before: Iterable[tuple[int, int]] = (),
    ) -> Problem:
        """A problem from pick points ``starts`` and place points ``ends`` (``(n, 2+)``, x and y
        used): Euclidean empty travel from each end to each start, plus origin/destination legs."""
        s, e = _xy(starts), _xy(ends)
        if len(s) != len(e):
            raise ValueError("starts and ends must have the same length")
        between = np.hypot(e[:, None, 0] - s[None, :, 0], e[:, None, 1] - s[None, :, 1])
        head = None if origin is None else np.hypot(*(s - np.asarray(origin, dtype=float)[:2]).T)
        tail = (None if destination is None
                else np.hypot(*(e - np.asarray(destination, dtype=float)[:2]).T))
        return cls.from_matrix(between, head, tail, before)

    def cost_of(self, order: Sequence[int]) -> float:
        """Cost of visiting the items in ``order`` (which must name each item once)."""
        seq = np.concatenate([[self.n], np.asarray(order, dtype=np.intp), [self.n + 1]])
        return float(self.cost[seq[:-1], seq[1:]].sum())

    def feasible(self, order: Sequence[int]) -> bool:
        """Does ``order`` name every item once and respect every precedence?"""
        o = np.asarray(order, dtype=np.intp)
        if len(o) != self.n or not np.array_equal(np.sort(o), np.arange(self.n)):
            return False
        rank = np.empty(self.n, dtype=np.intp)
        rank[o] = np.arange(self.n)
        a, b = np.nonzero(self.prec)
        return bool(np.all(rank[a] < rank[b]))


@dataclass(frozen=True)
class Tour:
    """An order of the items, its cost and whether it is proven optimal."""

    order: tuple[int, ...]
    cost: float
    optimal: bool = False


def _popcounts(m: int) -> NDArray[np.intp]:
    """Number of set bits of every integer in ``range(2**m)``."""
    pc = np.zeros(1 << m, dtype=np.intp)
    for bit in range(m):
        pc[1 << bit: 2 << bit] = pc[: 1 << bit] + 1
    return pc


def held_karp(problem: Problem) -> Tour:
    """The optimal order by Held-Karp dynamic programming, precedence included.

    ``best[S, j]`` is the cheapest way to do exactly the items of bit set ``S`` ending with
    ``j``. Sets are processed by size; for all sets of one size and all ``(last, next)`` pairs at
    once, the extension cost is a ``(sets, n, n)`` array reduced by ``min``. An item may be added
    only when all the items that must precede it are in the set. Raises ``ValueError`` when the
    precedences are cyclic or when there are more than :data:`HELD_KARP_MAX` items.
    """
    n = problem.n
    if n > HELD_KARP_MAX:
        raise ValueError(f"held_karp takes at most {HELD_KARP_MAX} items, got {n}")
    if n == 0:
        return Tour((), problem.cost_of(()), True)
    c = problem.cost
    between = c[:n, :n]
    need = (problem.prec.astype(np.int64) << np.arange(n)[:, None]).sum(axis=0)
    full = (1 << n) - 1
    best = np.full((1 << n, n), np.inf)
    parent = np.full((1 << n, n), -1, dtype=np.int8)
    bits = np.int64(1) << np.arange(n, dtype=np.int64)
    first = need == 0
    best[bits[first], np.flatnonzero(first)] = c[n, :n][first]
    pc = _popcounts(n)
    by_size = np.argsort(pc, kind="stable")
    starts = np.searchsorted(pc[by_size], np.arange(n + 2))
    for size in range(1, n):
        sets = by_size[starts[size]: starts[size + 1]].astype(np.int64)
        # ext[s, i, j]: do set s ending with i, then j.
        ext = best[sets][:, :, None] + between[None, :, :]
        arg = np.argmin(ext, axis=1)
        val = np.take_along_axis(ext, arg[:, None, :], axis=1)[:, 0, :]
        allowed = ((sets[:, None] & bits[None, :]) == 0) & ((sets[:, None] & need[None, :]) == need)
        allowed &= np.isfinite(val)
        si, jj = np.nonzero(allowed)
        target = sets[si] | bits[jj]
        best[target, jj] = val[si, jj]
        parent[target, jj] = arg[si, jj]
    total = best[full] + c[:n, n + 1]
    last = int(np.argmin(total))
    if not np.isfinite(total[last]):
        raise ValueError("the precedence constraints are cyclic: no order satisfies them")
    order = [last]
    s = full
    while True:
        prev = int(parent[s, order[-1]])
        s &= ~(1 << order[-1])
        if prev < 0:
            break
        order.append(prev)
    order.reverse()
    return Tour(tuple(order), problem.cost_of(order), True)


def nearest_neighbour(problem: Problem, first: int | None = None) -> Tour:
    """Greedy construction: from the origin (or ``first``), always do the cheapest available item
    next (one whose predecessors are all done). Ties go to the lowest index.

    Raises ``ValueError`` when the precedences are cyclic.
    """
    n = problem.n
    c = problem.cost
    waiting = problem.prec.sum(axis=0).astype(np.intp)
    todo = np.ones(n, dtype=bool)
    order: list[int] = []
    here = n
    for _ in range(n):
        ready = todo & (waiting == 0)
        if not ready.any():
            raise ValueError("the precedence constraints are cyclic: no order satisfies them")
        if first is not None and not order:
            if not ready[first]:
                raise ValueError(f"item {first} cannot come first: it has predecessors")
            nxt = first
        else:
            row = np.where(ready, c[here, :n], np.inf)
            nxt = int(np.argmin(row))
        order.append(nxt)
        todo[nxt] = False
        waiting -= problem.prec[nxt].astype(np.intp)
        here = nxt
    return Tour(tuple(order), problem.cost_of(order))


@functools.lru_cache(maxsize=4096)
def _runs(lo: int, hi: int, m: int) -> tuple[NDArray[np.intp], ...]:
    """Index arrays of the runs :func:`_first_or_opt` evaluates: one row per run starting at
    ``lo..hi-1`` of length ``1..OR_OPT_MAX`` that ends by ``m``, by start, then length.

    Returns the run's first and last positions ``i, j``, its items' positions minus ``lo``
    (``(rows, 3)``, repeated for short runs), its length, ``min(i + 1, m)``,
    ``min(i + 2, m + 1)`` and the gap indices ``0..m``.
    """
    i = np.repeat(np.arange(lo, hi), OR_OPT_MAX)
    length = np.tile(np.arange(1, OR_OPT_MAX + 1), hi - lo)
    keep = i + length - 1 <= m
    i, length = i[keep], length[keep]
    j = i + length - 1
    # A run's items sit at i, min(i + 1, j) and j (repeats change no max or min).
    local = np.stack([i, np.minimum(i + 1, j), j], axis=1) - lo
    out = (i, j, local, length, np.minimum(i + 1, m), np.minimum(i + 2, m + 1),
           np.arange(m + 1))
    for a in out:
        a.setflags(write=False)
    return out


def _first_or_opt(
    problem: Problem, seq: NDArray[np.intp], lo: int, hi: int
) -> tuple[int, int, bool, int] | None:
    """The Or-opt move :func:`_or_opt_pass` applies first among runs starting at ``lo..hi-1``.

    Every run (start ``i``, length), direction and gap is evaluated at once, one row per run in
    the sweep's order (by start, then length). Per row and direction the feasible gap of least
    delta is taken (ties to the lowest gap, as the sweep's stable sort); the first improving
    one in (row, forward before reversed) order is the move. Feasibility is a range test: a run
    may move left past the positions after its latest predecessor outside it, and right up to
    just before its earliest successor. The deltas use the sweep's floating-point operations, so
    the choice is identical. Returns ``(i, length, reverse, gap)`` or None.
    """
    m = len(seq) - 2
    i, j, local, length, nxt, i2, gap = _runs(lo, hi, m)
    # Only the rows and columns of the positions this block's runs touch are gathered, so a
    # narrow block costs O(m): rows[x - lo + 1, y] = cost[seq[x], seq[y]] for x in lo-1..hi+2,
    # into[x - lo, p] = cost[seq[p], seq[x]] and, for x in lo..hi+1, pre[x - lo, k] (post):
    # the item at k must come before (after) the one at x.
    cost, node_prec = problem.cost, problem._node_prec
    here = seq[lo: hi + 2]
    rows = cost.take(seq[lo - 1: hi + 3], 0).take(seq, 1)
    into = problem._cost_t.take(here, 0).take(seq[: m + 1], 1)
    post = node_prec.take(here, 0).take(seq, 1)
    pre = problem._prec_t.take(here, 0).take(seq, 1)
    # Precedence ranges: latest[x - lo, k] is the latest position <= k that must precede x
    # (-1 if none), earliest[x - lo, k] the earliest position >= k that must follow x (m + 2
    # if none).
    size = m + 2
    latest = np.maximum.accumulate(np.where(pre, np.arange(size), -1), axis=1)
    earliest = np.minimum.accumulate(
        np.where(post[:, ::-1], np.arange(size - 1, -1, -1), size), axis=1)[:, ::-1]
    kmax = latest[local, (i - 1)[:, None]].max(axis=1)
    kmin = earliest[local, (j + 1)[:, None]].min(axis=1)
    g = gap[None, :]
    bad = ((g < kmax[:, None]) | (g > (i - 2)[:, None])) & (
        (g <= j[:, None]) | (g >= kmin[:, None]))
    # opened[p] = cost of seq[p] -> seq[p + 1], back[p] = cost of seq[p + 1] -> seq[p].
    opened, back = cost[seq[:-1], seq[1:]], cost[seq[1:], seq[:-1]]
    removed = (opened[i - 1] + opened[j] - rows[i - lo, j + 1])[:, None]
    both = np.empty((len(i), 2, m + 1))
    fwd, rev = both[:, 0], both[:, 1]
    np.add(into[i - lo], rows[j - lo + 1, 1:], out=fwd)
    fwd -= opened
    fwd -= removed
    np.copyto(fwd, np.inf, where=bad)
    # inner: cost along the run (0, one edge or two edges), added as the sweep's sum does.
    third = length == 3
    inner = opened[i] + np.where(third, opened[nxt], 0.0)
    inner_rev = back[i] + np.where(third, back[nxt], 0.0)
    np.add(into[j - lo], rows[i - lo + 1, 1:], out=rev)
    rev -= opened
    rev -= removed
    rev += inner_rev[:, None]
    rev -= inner[:, None]
    # A reversed run must hold no precedence between its own items (one item: no reversal).
    r = i - lo
    tied = (length == 1) | post[r, i + 1] | (third & (post[r, i2] | post[r + 1, i2]))
    np.copyto(rev, np.inf, where=bad | tied[:, None])
    hit = np.flatnonzero(both.min(axis=2).ravel() < -1e-9)
    if len(hit) == 0:
        return None
    row, reverse = divmod(int(hit[0]), 2)
    return int(i[row]), int(length[row]), bool(reverse), int(np.argmin(both[row, reverse]))


def _or_opt_pass(problem: Problem, seq: NDArray[np.intp], deadline: float) -> bool:
    """One sweep of Or-opt moves over ``seq`` (origin and destination included), in place.

    Run starts ``i`` are visited in order; for each, runs ``seq[i..j]`` of up to
    :data:`OR_OPT_MAX` items are moved to their best gap that keeps the precedences (the
    shortest run first, forward before reversed), and the same ``i`` is tried again after a move.
    :func:`_first_or_opt` finds the next such move for a block of starts at once. The block
    starts small after a move (the next one is often near) and doubles while none is found.
    Returns True when something improved.
    """
    m = len(seq) - 2
    improved = False
    i, width = 1, _BLOCK
    while i <= m:
        if time.perf_counter() > deadline:
            return improved
        hi = min(m + 1, i + width)
        move = _first_or_opt(problem, seq, i, hi)
        if move is None:
            i, width = hi, 2 * width
            continue
        i, length, reverse, p = move
        j = i + length - 1
        run = seq[i: j + 1]
        piece = run[::-1] if reverse else run
        rest = np.concatenate([seq[:i], seq[j + 1:]])
        at = p + 1 if p < i else p + 1 - length
        seq[:] = np.concatenate([rest[:at], piece, rest[at:]])
        improved = True
        width = _BLOCK
    return improved


def _first_two_opt(problem: Problem, seq: NDArray[np.intp], lo: int) -> tuple[int, int] | None:
    """The first reversal ``(i, j)``, ``i >= lo``, that :func:`_two_opt_pass` applies.

    For every ``i`` at once: the deltas of all reversals ``seq[i..j]`` (prefix sums of forward
    and backward edge costs, the sweep's floating-point operations) and the feasible ``j``: those
    before the earliest position that must follow some item from ``i`` on. The first ``i`` whose
    best feasible delta improves wins, with its best ``j`` (ties to the lowest).
    """
    m = len(seq) - 2
    cs = problem.cost.take(seq, 0).take(seq, 1)
    pp = problem._node_prec.take(seq, 0).take(seq, 1)
    edge = np.arange(m + 1)
    fw = np.concatenate([[0.0], np.cumsum(cs[edge, edge + 1])])
    bw = np.concatenate([[0.0], np.cumsum(cs[edge + 1, edge])])
    i = np.arange(lo, m)[:, None]
    j = np.arange(1, m + 1)[None, :]
    old = cs[i - 1, i] + (fw[j] - fw[i]) + cs[j, j + 1]
    new = cs[i - 1, j] + (bw[j] - bw[i]) + cs[i, j + 1]
    # A reversal may not hold both ends of a precedence.
    size = m + 2
    follower = np.where(pp, np.arange(size), size).min(axis=1)
    stop = np.minimum.accumulate(follower[::-1])[::-1]
    ok = (j > i) & (j < stop[i])
    masked = np.where(ok, new - old, np.inf)
    arg = np.argmin(masked, axis=1)
    hit = np.flatnonzero(masked[np.arange(len(arg)), arg] < -1e-9)
    if len(hit) == 0:
        return None
    row = int(hit[0])
    return lo + row, int(arg[row]) + 1


def _two_opt_pass(problem: Problem, seq: NDArray[np.intp], deadline: float) -> bool:
    """One sweep of asymmetric 2-opt (reverse ``seq[i..j]``), in place; True when improved.

    For ``i = 1, 2, ...`` the best improving reversal starting at ``i`` that holds no precedence
    between its own items is applied; :func:`_first_two_opt` finds the next ``i`` that has one.
    """
    m = len(seq) - 2
    improved = False
    i = 1
    while i < m:
        if time.perf_counter() > deadline:
            return improved
        move = _first_two_opt(problem, seq, i)
        if move is None:
            break
        i, j = move
        seq[i: j + 1] = seq[i: j + 1][::-1].copy()
        improved = True
        i += 1
    return improved


def local_search(
    problem: Problem, order: Sequence[int], time_limit: float = math.inf, max_passes: int = 100
) -> Tour:
    """Improve a feasible ``order`` by Or-opt and 2-opt until neither finds a gain.

    Never returns a worse order than it was given, and keeps every precedence. Stops after
    ``max_passes`` sweeps or ``time_limit`` seconds, whichever comes first. The sweeps are
    vectorised over blocks of moves but choose exactly the moves of the plain move-by-move
    sweeps (tests/planners/test_tour.py checks this against a reference); the clock is read once per
    evaluated block, so a timed-out search may differ from a plain one by the last block.
    """
    if not problem.feasible(order):
        raise ValueError("local_search needs a feasible starting order")
    deadline = time.perf_counter() + time_limit
    seq = np.concatenate([[problem.n], np.asarray(order, dtype=np.intp), [problem.n + 1]])
    for _ in range(max_passes):
        changed = _or_opt_pass(problem, seq, deadline)
        changed |= _two_opt_pass(problem, seq, deadline)
        if not changed or time.perf_counter() > deadline:
            break
    out = tuple(int(v) for v in seq[1:-1])
    return Tour(out, problem.cost_of(out))


def solve(
    problem: Problem, exact_limit: int = EXACT_LIMIT, time_limit: float = math.inf
) -> Tour:
    """The best order this module can find: Held-Karp (optimal) up to ``exact_limit`` items,
    else nearest neighbour improved by :func:`local_search` within ``time_limit`` seconds.

    Without an origin every item could come first at no cost, so the nearest neighbour starts
    from each possible first item (up to 32 of them, the cheapest to leave) and the best
    construction is improved.
    """
    if problem.n <= exact_limit:
        return held_karp(problem)
    tour = nearest_neighbour(problem)
    n = problem.n
    if not np.any(problem.cost[n, :n]):
        ready = np.flatnonzero(~problem.prec.any(axis=0))
        # A cheap proxy for a good first item: the cheapest way out of it.
        out_cost = np.where(np.eye(n, dtype=bool), np.inf, problem.cost[:n, :n]).min(axis=1)
        for f in ready[np.argsort(out_cost[ready], kind="stable")][:32]:
            cand = nearest_neighbour(problem, int(f))
            if cand.cost < tour.cost - 1e-12:
                tour = cand
    return local_search(problem, tour.order, time_limit)
