"""A one-shot construction for crowded scenes, tried before the first walk (docs/dependency.md,
"A first plan at once"): goal moves while any goal is free, else park the nearest blocker
(planned ones first) at the best pose of a small batch of samples (strict or not), with no
re-planning search. It gives up after a bounded number of failed allocations or moves."""

from __future__ import annotations

import functools

import numpy as np

from rearrange.planners.dependency.instance import Instance, Move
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


def one_shot(inst: Instance, plan: frozenset[int] | set[int], rng: np.random.Generator,
             params: BuildParams, max_failed: int = MAX_FAILED) -> list[Move] | None:
    """The moves of a one-shot plan (module docstring), or None when it gets stuck: no goal
    free and no sampled pose for any blocker, more than ``max_failed`` failed allocations, or
    more than ``2 * misplaced + |plan| + 4`` moves. Draws only from ``rng``."""
    walk = Walk(inst, plan, params, rng)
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
        tries = [(j, FACTORS) for j in planned + others[:OTHERS]]
        tries += [(j, LAST) for j in (planned + others)[:LAST_TRIES]]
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
        if chosen is None:
            return None
        _, j, spot = chosen
        walk.buffer_move(j, spot)
        walk.plan.discard(j)
        if not spot.strict or j in others:
            walk.plan = set(small_fvs(walk.graph()))
    return walk.moves
