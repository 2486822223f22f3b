"""The dependency planner's last resort for crowded scenes: a fixed set of candidate poses per
misplaced object (start, goal, a grid, sampled poses near start and goal and anywhere, ranked by
how few other footprints they touch), its conflicts decided once by the conservative
:func:`.instance.pair_conflicts`, and the shared complete search
:func:`rearrange.planners.candidates.best_first` ordered by ``(objects not at goal) + FVS`` of the
current dependency graph (docs/dependency.md, section 5)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.bounds.fvs import fvs_size
from rearrange.planners.candidates import PoseTable, State, best_first
from rearrange.planners.dependency.instance import (
    Instance,
    Move,
    conflict_matrix,
    pair_conflicts,
    placeable,
)
from rearrange.planners.dependency.operators import sample_around


@dataclass(frozen=True, eq=False)
class Candidates:
    """The candidate poses of the misplaced objects: a
    :class:`~rearrange.planners.candidates.PoseTable` over them (``table.objects[u]`` is the
    scene index; local candidate 0 is the start, 1 the goal) and ``cover[a]``, the bit set of
    the objects whose goal conflicts with global candidate ``a``.
    """

    table: PoseTable
    cover: tuple[int, ...]

    @property
    def m(self) -> int:
        """Number of objects searched."""
        return self.table.m

    def per_object(self) -> int:
        """Fewest candidates any object has (start and goal included)."""
        return int(self.table.counts().min()) if self.m else 0


def _spots(inst: Instance, k: int, rng: np.random.Generator, count: int,
           grid: int) -> NDArray[np.float64]:
    """Buffer poses for object ``k`` (module docstring): the grid and ``count`` sampled ones."""
    sc = inst.scene
    r = sc.rules
    bounds = r.buffer_box()
    radius = float(inst.radius[k])
    th = inst.buffer_thetas(k)
    xs = r.xmin + (np.arange(grid) + 0.5) * (r.xmax - r.xmin) / grid
    ys = r.ymin + (np.arange(grid) + 0.5) * (r.ymax - r.ymin) / grid
    gx, gy, gt = np.meshgrid(xs, ys, np.asarray(th), indexing="ij")
    lattice = np.column_stack([gx.ravel(), gy.ravel(), gt.ravel()])
    near = sample_around(rng, np.vstack([inst.starts[k, :2], inst.goals[k, :2]]),
                         radius, th, 6 * count, bounds)
    far = sample_around(rng, np.zeros((0, 2)), radius, th, 0, bounds, uniform=24 * count)
    out = []
    statics = inst.static
    for part, keep in ((lattice, len(lattice)), (np.vstack([near, far]), count)):
        cand = part[inst.usable_buffer(k, part)]
        cand = cand[placeable(inst, k, cand, statics, inst.starts[statics],
                              sc.start_footprints[statics])]
        if not len(cand) or keep >= len(cand):
            out.append(cand)
            continue
        others = inst.misplaced[inst.misplaced != k]
        geoms = np.concatenate([sc.start_footprints[others], sc.goal_footprints[others]])
        poses = np.vstack([inst.starts[others], inst.goals[others]])
        obj = np.concatenate([others, others])
        touch = conflict_matrix(inst, k, cand, obj, poses, geoms).sum(axis=1)
        d_home = np.minimum(np.hypot(*(cand[:, :2] - inst.starts[k, :2]).T),
                            np.hypot(*(cand[:, :2] - inst.goals[k, :2]).T))
        # The least-touching poses, spread out: none closer than a tenth of a radius to one
        # kept already.
        kept: list[int] = []
        for i in np.lexsort((d_home, touch)).tolist():
            if len(kept) >= keep:
                break
            if kept and np.min(np.hypot(cand[kept, 0] - cand[i, 0],
                                        cand[kept, 1] - cand[i, 1])) < 0.1 * radius:
                continue
            kept.append(i)
        out.append(cand[kept])
    return np.vstack(out)


def candidates(inst: Instance, rng: np.random.Generator, per_object: int,
               grid: int) -> Candidates:
    """Start, goal, grid and ``per_object`` sampled poses for every misplaced object."""
    sc = inst.scene
    objects = inst.misplaced.copy()
    parts = []
    for k in objects.tolist():
        spots = _spots(inst, k, rng, per_object, grid)
        parts.append(np.vstack([inst.starts[k], inst.goals[k], spots.reshape(-1, 3)]))
    poses = np.vstack(parts) if parts else np.zeros((0, 3))
    first = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.intp)
    owner = np.repeat(np.arange(len(parts), dtype=np.intp), np.diff(first))
    scene_obj = objects[owner]
    geoms = np.empty(len(poses), dtype=object)
    geoms[:] = [inst.footprint(int(k), p.tolist()) for k, p in zip(scene_obj, poses, strict=True)]
    a = b = np.zeros(0, dtype=np.intp)
    if len(poses):
        tree = shapely.STRtree(geoms)
        c = sc.clearance
        if c > 0:
            a, b = tree.query(geoms, predicate="dwithin", distance=c)
        else:
            a, b = tree.query(geoms, predicate="intersects")
        keep = (a < b) & (owner[a] != owner[b])
        a, b = a[keep], b[keep]
        bad = pair_conflicts(inst, scene_obj[a], poses[a], geoms[a], scene_obj[b], poses[b],
                             geoms[b])
        a, b = a[bad], b[bad]
    table = PoseTable.from_pairs(objects, parts, a, b)
    return Candidates(table, tuple(table.goal_hits(1)))


# ---- the search ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class SearchResult:
    """Outcome: ``moves`` (None without a plan), whether the space was exhausted, node count."""

    moves: list[Move] | None
    exhausted: bool
    expanded: int


def search(inst: Instance, cands: Candidates, deadline: float,
           max_states: int = 2_000_000) -> SearchResult:
    """Greedy best-first search over arrangements (module docstring); stops at ``deadline``
    or once ``max_states`` arrangements are stored (memory)."""
    m = cands.m
    if m == 0:
        return SearchResult([], True, 0)
    first = cands.table.first
    cover = cands.cover
    cache: dict[tuple[int, ...], int] = {}

    def heuristic(open_: int, out: tuple[int, ...]) -> int:
        key = (open_, *out)
        h = cache.get(key)
        if h is None:
            h = open_.bit_count() + fvs_size(out, open_)
            if len(cache) > 500_000:
                cache.clear()
            cache[key] = h
        return h

    def masks(state: State) -> tuple[int, tuple[int, ...]]:
        open_ = sum(1 << u for u, s in enumerate(state) if s != 1)
        return open_, tuple(cover[int(first[u]) + s] & open_ & ~(1 << u)
                            for u, s in enumerate(state))

    def rate(state: State) -> Callable[[int, int, State], float]:
        open_, out = masks(state)

        def score(u: int, s: int, child: State) -> float:
            if (s == 1) == (state[u] == 1):
                # The open set is unchanged: only the moved object's edges change.
                return heuristic(open_, (*out[:u], cover[int(first[u]) + s] & open_ & ~(1 << u),
                                         *out[u + 1:]))
            return heuristic(*masks(child))
        return score

    def halt(expanded: int, stored: int) -> bool:
        return stored >= max_states or (
            expanded > 0 and expanded % 32 == 0 and time.perf_counter() > deadline)

    found = best_first(cands.table, (0,) * m, (1,) * m, rate, halt)
    moves = None
    if found.moves is not None:
        moves = []
        for u, loc in found.moves:
            p = cands.table.object_poses(u)[loc]
            moves.append((int(cands.table.objects[u]), (float(p[0]), float(p[1]), float(p[2]))))
    return SearchResult(moves, found.exhausted, found.expanded)


def infeasible_message(cands: Candidates, expanded: int) -> str:
    """The message of an exhausted search."""
    return (f"no plan exists over the candidate poses (at least {cands.per_object()} per "
            f"object: start, goal, grid and sampled buffer poses; every one of the {expanded} "
            "reachable arrangements was expanded); other poses might still allow one")

