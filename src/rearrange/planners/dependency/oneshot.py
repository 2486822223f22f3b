"""A one-shot construction for crowded scenes, tried before the first walk (docs/dependency.md,
"A first plan at once"): goal moves while any goal is free, else park the nearest blocker
(planned ones first) at the best pose of a small batch of samples (strict or not), with no
re-planning search. It gives up after a bounded number of failed allocations or moves.

With ``shifts`` (small all-disc scenes, :func:`shifts_apply`) a stuck step first asks the exact
free regions of :mod:`.tight` for an in-pocket shift: a blocker moved to the nearest point of
its free region that uncovers a goal it covers (where free space is only near the objects'
own starts, the samples rarely find one)."""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from rearrange.planners.dependency.instance import Instance, Move
from rearrange.planners.dependency.tight import _Generator, applicable
from rearrange.planners.dependency.walk import (
    GOAL,
    SAMPLE_FACTORS,
    BuildParams,
    Spot,
    Walk,
    small_fvs,
)

#: Scenes at least this dense (total footprint area / workspace area) try the one-shot first:
#: below, the first walk is already fast (docs/dependency.md).
DENSE = 0.45
#: Failed allocations (one batch each) after which the one-shot gives up.
MAX_FAILED = 24
#: Sample batches per allocation (of :data:`SAMPLE_FACTORS`).
FACTORS: tuple[int, ...] = SAMPLE_FACTORS[:2]
#: Blockers outside the plan tried per stuck step (nearest first).
OTHERS = 8
#: When no blocker has a pose in those batches: the largest batch for this many of them.
LAST: tuple[int, ...] = SAMPLE_FACTORS[2:]
LAST_TRIES = 2
#: Scenes of at most this many objects may use the exact shifts: one arrangement's free regions
#: cost about the cube of the object count (2 ms at n = 9, 7 at n = 20, 75 at n = 40).
SHIFT_UP_TO = 12
#: Spread-out vertices of each free region among the shift candidates (:class:`.tight._Generator`).
SHIFT_CORNERS = 4


def shifts_apply(inst: Instance) -> bool:
    """Can :func:`one_shot` use exact shifts on ``inst`` (all discs, no obstacles, at most
    :data:`SHIFT_UP_TO` objects)?"""
    return inst.n <= SHIFT_UP_TO and applicable(inst)


def shift(walk: Walk, gen: _Generator) -> tuple[int, Spot] | None:
    """The best exact move of a blocker off its goal that uncovers some goal it covers (of the
    moves :meth:`.tight._Generator.children` generates for the walk's arrangement): strict
    first, then one that frees a goal, then fewest goals covered, then the shortest detour;
    None when there is none."""
    off = walk.loc[gen.mv] != GOAL
    blockers = off & np.array([bool(walk.covers[int(k)]) for k in gen.mv])
    moves: dict[int, list[NDArray[np.float64]]] = {}
    for k, q in gen.children(walk.poses, off, walk.rng, blockers):
        moves.setdefault(k, []).append(q)
    best: tuple[tuple[bool, bool, int, float], int, Spot] | None = None
    for k, qs in moves.items():
        poses = np.array(qs)
        at, g = walk.goals.hits(k, poses)
        up = walk._upstream(k, walk.plan - {k})
        for b, q in enumerate(qs):
            cov = {int(i) for i in g[at == b] if walk.loc[i] != GOAL}
            if not walk.covers[k] - cov:
                continue  # breaks no cycle
            strict = not cov & up
            freed = any(walk.blockers[i] == {k} and i not in cov for i in walk.covers[k])
            detour = walk._dist(k) + math.hypot(q[0] - walk.poses[k, 0], q[1] - walk.poses[k, 1])
            key = (not strict, not freed, len(cov), detour)
            if best is None or key < best[0]:
                best = (key, k, Spot(q, tuple(sorted(cov)), detour, strict))
    return None if best is None else (best[1], best[2])


def one_shot(inst: Instance, plan: frozenset[int] | set[int], rng: np.random.Generator,
             params: BuildParams, max_failed: int = MAX_FAILED,
             shifts: bool = False) -> list[Move] | None:
    """The moves of a one-shot plan (module docstring), or None when it gets stuck: no goal
    free and no sampled pose (nor, with ``shifts``, exact shift) for any blocker, more than
    ``max_failed`` failed allocations, or more than ``2 * misplaced + |plan| + 4`` moves. A
    stuck step takes a strict shift when there is one, else the samples' pose, else any shift.
    Draws only from ``rng``."""
    walk = Walk(inst, plan, params, rng)
    gen = _Generator(inst, SHIFT_CORNERS) if shifts else None
    cap = 2 * len(inst.misplaced) + len(walk.plan) + 4
    failed = 0
    while not walk.done():
        if len(walk.moves) >= cap:
            return None
        best = walk._best_goal()
        if best is not None:
            walk.goal_move(best[1])
            continue
        if not any(walk.covers[j] for j in walk.plan):
            walk.plan = set(small_fvs(walk.graph()))
        planned = sorted((j for j in walk.plan if walk.covers[j]),
                         key=lambda j: (walk._dist(j), j))
        others = sorted((int(k) for k in np.flatnonzero(walk.loc != GOAL)
                         if walk.covers[int(k)] and int(k) not in walk.plan),
                        key=lambda j: (walk._dist(j), j))
        # Small batches per blocker, nearest first: the first strict pose wins, else the pose
        # covering fewest goals (then the nearest blocker); when none has a pose, the largest
        # batch for the nearest few.
        chosen: tuple[tuple[int, int, int], int, Spot] | None = None
        exact = shift(walk, gen) if gen is not None else None
        tries = [(j, FACTORS) for j in planned + others[:OTHERS]]
        tries += [(j, LAST) for j in (planned + others)[:LAST_TRIES]]
        if exact is not None and exact[1].strict:
            chosen, tries = ((-1, 0, 0), *exact), []
        for rank, (j, factors) in enumerate(tries):
            if chosen is not None and factors is LAST:
                break
            spots = walk.allocate(j, functools.partial(walk._upstream, j, walk.plan - {j}), 1,
                                  factors)
            if not spots:
                failed += 1
                if failed > max_failed:
                    return None
                continue
            key = (0, 0, rank) if spots[0].strict else (1, len(spots[0].covered), rank)
            if chosen is None or key < chosen[0]:
                chosen = (key, j, spots[0])
            if spots[0].strict:
                break
        if chosen is None and exact is not None:
            chosen = ((2, 0, 0), *exact)
        if chosen is None:
            return None
        _, j, spot = chosen
        walk.buffer_move(j, spot)
        walk.plan.discard(j)
        if not spot.strict or j in others:
            walk.plan = set(small_fvs(walk.graph()))
    return walk.moves
