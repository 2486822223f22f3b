"""Finite candidate poses per object, their pairwise conflicts, and a complete best-first search
over the arrangements they allow: the one search space of the exact planner and of the dependency
planner's fallback search (docs/architecture.md, "Candidate poses").

Each planner chooses its own poses (its sampling policy) and decides its own conflicts (the exact
placement rule, or a conservative stand-in); the table, the free-pose test, the goal-blocking
masks and the search are shared.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: A state: the local candidate index of every table object.
State = tuple[int, ...]
#: Scores the children of one expanded state: ``rate(state)(u, loc, child)``, lower first.
Rate = Callable[[State], Callable[[int, int, State], float]]


@dataclass(frozen=True, eq=False)
class PoseTable:
    """Candidate poses of ``m`` objects and which pairs of them conflict.

    Object ``u`` of the table is scene object ``objects[u]``; its candidates are the global
    indices ``first[u] .. first[u+1]-1`` (rows of ``poses``), numbered locally from 0.
    ``blocked[u]`` is an ``(L, L_u)`` boolean matrix: row ``g`` says which of ``u``'s candidates
    conflict with the footprint at global candidate ``g`` (always False for ``u``'s own rows).
    """

    objects: NDArray[np.intp]
    first: NDArray[np.intp]
    poses: NDArray[np.float64]
    blocked: tuple[NDArray[np.bool_], ...]

    @classmethod
    def from_pairs(cls, objects: Sequence[int] | NDArray[np.intp],
                   poses: Sequence[NDArray[np.float64]], a: NDArray[np.intp],
                   b: NDArray[np.intp]) -> PoseTable:
        """The table of ``poses[u]`` (one ``(L_u, 3)`` array per object) in which the global
        candidates ``a[i]`` and ``b[i]`` (of different objects) conflict."""
        first = np.concatenate([[0], np.cumsum([len(p) for p in poses])]).astype(np.intp)
        total = int(first[-1])
        owner = np.repeat(np.arange(len(poses), dtype=np.intp), np.diff(first))
        blocked = [np.zeros((total, len(p)), dtype=bool) for p in poses]
        a, b = np.asarray(a, dtype=np.intp), np.asarray(b, dtype=np.intp)
        for ga, gb in ((a, b), (b, a)):
            for u in range(len(poses)):
                sel = owner[gb] == u
                blocked[u][ga[sel], gb[sel] - first[u]] = True
        flat = np.vstack(poses) if len(poses) else np.zeros((0, 3))
        return cls(np.asarray(objects, dtype=np.intp), first, flat.reshape(-1, 3),
                   tuple(blocked))

    @property
    def m(self) -> int:
        """Number of objects in the table."""
        return len(self.objects)

    def object_poses(self, u: int) -> NDArray[np.float64]:
        """The ``(L_u, 3)`` candidate poses of table object ``u``."""
        return self.poses[self.first[u]:self.first[u + 1]]

    def counts(self) -> NDArray[np.intp]:
        """Candidates per object."""
        return np.diff(self.first)

    def rows(self, state: Sequence[int]) -> NDArray[np.intp]:
        """The global candidate every object is at in ``state``."""
        return self.first[:-1] + np.asarray(state, dtype=np.intp)

    def free(self, u: int, state: Sequence[int], rows: NDArray[np.intp] | None = None
             ) -> NDArray[np.bool_]:
        """Which of ``u``'s candidates conflict with no other object at its ``state`` candidate
        (``rows``: :meth:`rows` of ``state``, when already at hand)."""
        at = self.rows(state) if rows is None else rows
        # u's own row of blocked[u] is all False: no need to leave it out.
        return np.logical_not(self.blocked[u][at].any(axis=0))

    def goal_hits(self, goal: int) -> list[int]:
        """Per global candidate, the bit set of the objects whose local candidate ``goal`` (their
        goal) conflicts with it."""
        rows = self.first[:-1] + goal
        hits = [0] * int(self.first[-1])
        for v in range(self.m):
            lo = int(self.first[v])
            for u in range(self.m):
                if u != v:
                    for loc in np.flatnonzero(self.blocked[v][rows[u]]).tolist():
                        hits[lo + loc] |= 1 << u
        return hits


@dataclass(frozen=True)
class Found:
    """Outcome of :func:`best_first`: the moves ``(u, loc)`` to a goal arrangement (None
    without one), whether every reachable arrangement was expanded, and the pops made."""

    moves: list[tuple[int, int]] | None
    exhausted: bool
    expanded: int


def best_first(table: PoseTable, start: State, goal: State, rate: Rate,
               halt: Callable[[int, int], bool]) -> Found:
    """Greedy best-first search over arrangements, each entered once.

    Arrangements are popped lowest score first (fewer actions so far on ties, then first
    pushed). Every move of every object to every free candidate is generated, an object just
    moved or already at ``goal`` included, so the search is complete over the table: when it
    runs out of arrangements (``exhausted``) none reachable over the candidates is ``goal``.
    ``halt(expanded, stored)`` is asked before every pop; True ends the search without a plan.
    """
    parent: dict[State, tuple[State, int, int] | None] = {start: None}
    tie = itertools.count()
    # The start is popped first whatever its score.
    heap: list[tuple[float, int, int, State]] = [(0.0, 0, next(tie), start)]
    expanded = 0
    while heap:
        if halt(expanded, len(parent)):
            return Found(None, False, expanded)
        _, depth, _, state = heapq.heappop(heap)
        expanded += 1
        if state == goal:
            return Found(_path(parent, state), False, expanded)
        score = rate(state)
        rows = table.rows(state)
        for u in range(table.m):
            free = table.free(u, state, rows)
            free[state[u]] = False
            for loc in np.flatnonzero(free).tolist():
                child = (*state[:u], loc, *state[u + 1:])
                if child in parent:
                    continue
                parent[child] = (state, u, loc)
                heapq.heappush(heap, (score(u, loc, child), depth + 1, next(tie), child))
    return Found(None, True, expanded)


def _path(parent: dict[State, tuple[State, int, int] | None], state: State
          ) -> list[tuple[int, int]]:
    """The moves leading from the start to ``state``."""
    steps: list[tuple[int, int]] = []
    link = parent[state]
    while link is not None:
        prev, u, loc = link
        steps.append((u, loc))
        link = parent[prev]
    steps.reverse()
    return steps
