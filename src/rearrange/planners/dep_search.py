"""Best-first search over a fixed set of candidate poses: the dependency planner's answer to
crowded scenes, where buffer space is scarce and the walk of :mod:`dep_build` gets stuck.

Every misplaced object gets a finite list of poses: its start, its goal and sampled buffer
poses (in-place shifts around the start, poses near the goal and spots all over the free
workspace, ranked by how few start and goal footprints of other objects they touch). All
pairwise conflicts between candidate footprints of different objects are computed once (the
placement rule, clearance included), so a search state is just "which candidate each object is
at" and testing a move is a table look-up.

The search is A* on the number of actions with the heuristic ``h = (objects not at their goal)
+ (minimum FVS of the current dependency graph)``, exact for the small graphs met here: the
first object of a cycle to move cannot go to its goal, so every cycle costs one extra move and
``h`` never over-estimates (the bound the contract's ``action_bound`` is built on, applied to
the current state). Ties go to deeper states, then to a shorter tool path so far.

Two modes:

- *focused* (the default): free goals are filled at once (goal moves never block each other
  and never add an edge, so they commute), buffer moves are tried only when no goal is free,
  must remove at least one edge of the object, and keep at most ``per_group`` poses per set of
  goals they would cover (the nearest). Fast, but not complete.
- *exhaustive*: every free candidate of every object, also objects already at their goal. When
  this search runs out of states, no plan exists over the candidate poses, which is the only
  infeasibility the planner reports (:class:`~rearrange.result.Status` ``INFEASIBLE``, with the
  number of candidates in the message).
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.geometry import conflicts
from rearrange.planners.dep_model import (
    Instance,
    Move,
    conflict_matrix,
    placeable,
    sample_around,
)

#: Largest FVS the exact bit-set search tries before falling back to a greedy estimate.
EXACT_FVS = 5


@dataclass(frozen=True, eq=False)
class Candidates:
    """The candidate poses of the misplaced objects and their pairwise conflicts.

    Objects are numbered ``0..m-1`` here (``objects[c]`` is the scene index); candidate ``c`` of
    object ``c`` ... runs ``first[u] .. first[u+1]-1``; local index 0 is the start, 1 the goal.
    ``clash[a, b]``: candidates ``a`` and ``b`` (of different objects) conflict. ``cover[a]``:
    bit set of the objects whose goal candidate ``a`` conflicts with.
    """

    objects: NDArray[np.intp]
    owner: NDArray[np.intp]
    first: NDArray[np.intp]
    poses: NDArray[np.float64]
    clash: NDArray[np.bool_]
    cover: tuple[int, ...]

    @property
    def m(self) -> int:
        """Number of objects searched."""
        return len(self.objects)

    def per_object(self) -> int:
        """Fewest candidates any object has (start and goal included)."""
        return int(np.diff(self.first).min()) if self.m else 0


def _spots(inst: Instance, k: int, rng: np.random.Generator, count: int) -> NDArray[np.float64]:
    """Up to ``count`` buffer poses for object ``k`` that fit the workspace, the obstacles and
    the fixed objects, preferring poses that touch few start and goal footprints of others."""
    sc = inst.scene
    r = sc.rules
    bounds = (r.xmin, r.ymin, r.xmax, r.ymax)
    radius = float(inst.radius[k])
    th = inst.buffer_thetas(k)
    near = sample_around(rng, np.vstack([inst.starts[k, :2], inst.goals[k, :2]]),
                         radius, th, 6 * count, bounds)
    far = sample_around(rng, np.zeros((0, 2)), radius, th, 0, bounds, uniform=24 * count)
    cand = np.vstack([near, far])
    cand = cand[inst.usable_buffer(k, cand)]
    statics = inst.static
    cand = cand[placeable(inst, k, cand, statics, inst.starts[statics],
                          sc.start_footprints[statics])]
    if not len(cand):
        return cand
    others = inst.misplaced[inst.misplaced != k]
    geoms = np.concatenate([sc.start_footprints[others], sc.goal_footprints[others]])
    poses = np.vstack([inst.starts[others], inst.goals[others]])
    obj = np.concatenate([others, others])
    touch = conflict_matrix(inst, k, cand, obj, poses, geoms).sum(axis=1)
    d_home = np.minimum(np.hypot(*(cand[:, :2] - inst.starts[k, :2]).T),
                        np.hypot(*(cand[:, :2] - inst.goals[k, :2]).T))
    order = np.lexsort((d_home, touch))
    # Keep the least-touching poses, spread out: skip any closer than a tenth of a radius to
    # one kept already.
    kept: list[int] = []
    for i in order:
        if len(kept) >= count:
            break
        if kept:
            dx = cand[kept, 0] - cand[i, 0]
            dy = cand[kept, 1] - cand[i, 1]
            if np.min(np.hypot(dx, dy)) < 0.1 * radius:
                continue
        kept.append(int(i))
    return cand[kept]


def candidates(inst: Instance, rng: np.random.Generator, per_object: int) -> Candidates:
    """Start, goal and ``per_object`` sampled buffer poses for every misplaced object."""
    sc = inst.scene
    objects = inst.misplaced.copy()
    parts = []
    owner_parts = []
    for u, k in enumerate(objects.tolist()):
        spots = _spots(inst, k, rng, per_object)
        parts.append(np.vstack([inst.starts[k], inst.goals[k], spots.reshape(-1, 3)]))
        owner_parts.append(np.full(len(parts[-1]), u, dtype=np.intp))
    poses = np.vstack(parts) if parts else np.zeros((0, 3))
    owner = np.concatenate(owner_parts) if owner_parts else np.zeros(0, dtype=np.intp)
    first = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.intp)
    scene_obj = objects[owner]
    geoms = np.array([inst.footprint(int(k), p) for k, p in zip(scene_obj, poses, strict=True)],
                     dtype=object)
    n_c = len(poses)
    clash = np.zeros((n_c, n_c), dtype=bool)
    if n_c:
        tree = shapely.STRtree(geoms)
        c = sc.clearance
        if c > 0:
            a, b = tree.query(geoms, predicate="dwithin", distance=c)
        else:
            a, b = tree.query(geoms, predicate="intersects")
        keep = (a < b) & (owner[a] != owner[b])
        a, b = a[keep], b[keep]
        areas = sc.areas
        bad = conflicts(geoms[a], areas[scene_obj[a]], geoms[b], areas[scene_obj[b]], c)
        clash[a[bad], b[bad]] = True
        clash[b[bad], a[bad]] = True
    goal_of = first[:-1] + 1
    cover = tuple(int(sum(1 << int(u) for u in np.flatnonzero(clash[ci, goal_of])))
                  for ci in range(n_c))
    return Candidates(objects, owner, first, poses, clash, cover)


# ---- feedback vertex sets on bit sets -----------------------------------------------------------

def _core(out: tuple[int, ...], nodes: int) -> int:
    """The nodes of ``nodes`` left after repeatedly dropping those without an incoming or an
    outgoing edge inside the set (no cycle passes through them)."""
    while True:
        keep = 0
        rest = nodes
        incoming = 0
        while rest:
            low = rest & -rest
            v = low.bit_length() - 1
            incoming |= out[v] & nodes
            rest ^= low
        rest = nodes
        while rest:
            low = rest & -rest
            v = low.bit_length() - 1
            if out[v] & nodes and incoming & low:
                keep |= low
            rest ^= low
        if keep == nodes:
            return nodes
        nodes = keep


def _bits(x: int) -> list[int]:
    out = []
    while x:
        low = x & -x
        out.append(low.bit_length() - 1)
        x ^= low
    return out


def fvs_size(out: tuple[int, ...], nodes: int) -> int:
    """Size of a minimum feedback vertex set of the graph ``out`` (bit sets) on ``nodes``:
    exact up to :data:`EXACT_FVS`, else a greedy upper bound."""
    core = _core(out, nodes)
    if not core:
        return 0
    members = _bits(core)
    for size in range(1, min(EXACT_FVS, len(members)) + 1):
        for combo in itertools.combinations(members, size):
            mask = core
            for v in combo:
                mask &= ~(1 << v)
            if not _core(out, mask):
                return size
    # Greedy: remove the node with most in * out edges inside the core until acyclic.
    count = 0
    while core:
        best, best_score = -1, -1
        for v in _bits(core):
            o = (out[v] & core).bit_count()
            i = sum(1 for u in _bits(core) if out[u] >> v & 1)
            if o * i > best_score:
                best, best_score = v, o * i
        core = _core(out, core & ~(1 << best))
        count += 1
    return count


# ---- the search ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class SearchResult:
    """Outcome: ``moves`` (None without a plan), whether the space was exhausted, node count."""

    moves: list[Move] | None
    exhausted: bool
    expanded: int
    message: str


def search(
    inst: Instance,
    cands: Candidates,
    deadline: float,
    exhaustive: bool = False,
    per_group: int = 2,
    max_nodes: int = 2_000_000,
    weight: float = 1.0,
) -> SearchResult:
    """A* over candidate assignments (module docstring); stops at ``deadline`` or ``max_nodes``
    expansions."""
    m = cands.m
    if m == 0:
        return SearchResult([], True, 0, "")
    first = cands.first
    clash = cands.clash
    cover = cands.cover
    goal_state = tuple([1] * m)
    start_state = tuple([0] * m)
    home = inst.home

    def globals_of(state: tuple[int, ...]) -> NDArray[np.intp]:
        return first[:-1] + np.asarray(state, dtype=np.intp)

    def heuristic(state: tuple[int, ...]) -> int:
        open_ = 0
        for u, s in enumerate(state):
            if s != 1:
                open_ |= 1 << u
        cur = globals_of(state)
        out = tuple(cover[int(c)] & open_ & ~(1 << u) for u, c in enumerate(cur))
        return open_.bit_count() + fvs_size(out, open_)

    def xy(u: int, s: int) -> NDArray[np.float64]:
        return cands.poses[first[u] + s, :2]

    tie = itertools.count()
    h0 = heuristic(start_state)
    # Entries: (f, -g, path so far, tie, state, tool position or None).
    heap: list[tuple[float, int, float, int, tuple[int, ...]]] = [
        (weight * h0, 0, 0.0, next(tie), start_state)]
    parent: dict[tuple[int, ...], tuple[tuple[int, ...] | None, list[tuple[int, int]]]] = {
        start_state: (None, [])}
    best_g: dict[tuple[int, ...], int] = {start_state: 0}
    tool_at: dict[tuple[int, ...], tuple[float, float] | None] = {start_state: home}
    expanded = 0
    while heap:
        _, neg_g, path, _, state = heapq.heappop(heap)
        g = -neg_g
        if best_g.get(state, math.inf) < g:
            continue
        if state == goal_state:
            return SearchResult(_moves(inst, cands, parent, state), False, expanded, "")
        expanded += 1
        if expanded >= max_nodes or (expanded % 64 == 0 and time.perf_counter() > deadline):
            return SearchResult(None, False, expanded, "search budget used up")
        cur = globals_of(state)
        occupied = clash[:, cur]  # (candidates, m): candidate conflicts with object u's pose
        tool = tool_at[state]
        children: list[tuple[tuple[int, ...], list[tuple[int, int]], float]] = []
        # Goal moves: free goals are filled together in the focused mode.
        free_goal = [u for u in range(m) if state[u] != 1
                     and not _hits(occupied[first[u] + 1], u)]
        if free_goal and not exhaustive:
            st = list(state)
            steps = []
            t = tool
            length = 0.0
            for u in _nearest_order(cands, state, free_goal, t):
                length += _leg(t, xy(u, st[u])) + float(np.hypot(*(xy(u, 1) - xy(u, st[u]))))
                t = (float(xy(u, 1)[0]), float(xy(u, 1)[1]))
                st[u] = 1
                steps.append((u, 1))
            children.append((tuple(st), steps, length))
        else:
            for u in range(m):
                lo, hi = int(first[u]), int(first[u + 1])
                if not exhaustive and state[u] == 1:
                    continue
                free = ~_rows_hit(occupied[lo:hi], u)
                free[state[u]] = False
                locs = np.flatnonzero(free)
                if not len(locs):
                    continue
                if not exhaustive:
                    now = cover[int(cur[u])] & ~(1 << u)
                    if not now:
                        continue
                    groups: dict[int, list[int]] = {}
                    here = xy(u, state[u])
                    dist = np.hypot(*(cands.poses[lo + locs, :2] - here).T)
                    for s in locs[np.argsort(dist, kind="stable")].tolist():
                        if s == 1:
                            continue
                        cv = cover[lo + s] & ~(1 << u)
                        if cv & now == now:
                            continue
                        grp = groups.setdefault(cv, [])
                        if len(grp) < per_group:
                            grp.append(s)
                    locs = np.array(sorted(s for grp in groups.values() for s in grp),
                                    dtype=np.intp)
                for s in locs.tolist():
                    st = list(state)
                    st[u] = s
                    length = (_leg(tool, xy(u, state[u]))
                              + float(np.hypot(*(xy(u, s) - xy(u, state[u])))))
                    children.append((tuple(st), [(u, s)], length))
        for child, steps, length in children:
            g2 = g + len(steps)
            if best_g.get(child, math.inf) <= g2:
                continue
            best_g[child] = g2
            parent[child] = (state, steps)
            last_u, last_s = steps[-1]
            p = xy(last_u, last_s)
            tool_at[child] = (float(p[0]), float(p[1]))
            h = heuristic(child)
            heapq.heappush(heap, (g2 + weight * h, -g2, path + length, next(tie), child))
    return SearchResult(None, True, expanded, "no plan over the candidate poses")


def _hits(row: NDArray[np.bool_], u: int) -> bool:
    """Does a candidate of object ``u`` conflict with any other object's pose?"""
    hit = row.copy()
    hit[u] = False
    return bool(hit.any())


def _rows_hit(block: NDArray[np.bool_], u: int) -> NDArray[np.bool_]:
    """Per candidate of object ``u``: conflicts with some other object's pose."""
    b = block.copy()
    b[:, u] = False
    return np.asarray(b.any(axis=1))


def _leg(a: tuple[float, float] | None, b: NDArray[np.float64]) -> float:
    if a is None:
        return 0.0
    return float(math.hypot(a[0] - b[0], a[1] - b[1]))


def _nearest_order(
    cands: Candidates, state: tuple[int, ...], objs: list[int], tool: tuple[float, float] | None
) -> list[int]:
    """``objs`` in nearest-neighbour order from the tool (index order without a tool)."""
    left = list(objs)
    out = []
    t = tool
    while left:
        if t is None:
            u = left[0]
        else:
            u = min(left, key=lambda v: (_leg(t, cands.poses[cands.first[v] + state[v], :2]), v))
        out.append(u)
        left.remove(u)
        p = cands.poses[cands.first[u] + 1, :2]
        t = (float(p[0]), float(p[1]))
    return out


def _moves(
    inst: Instance,
    cands: Candidates,
    parent: dict[tuple[int, ...], tuple[tuple[int, ...] | None, list[tuple[int, int]]]],
    state: tuple[int, ...],
) -> list[Move]:
    """The move list leading to ``state``."""
    steps: list[tuple[int, int]] = []
    s: tuple[int, ...] | None = state
    while s is not None:
        prev, part = parent[s]
        steps[:0] = part
        s = prev
    out: list[Move] = []
    for u, loc in steps:
        k = int(cands.objects[u])
        p = cands.poses[cands.first[u] + loc]
        out.append((k, (float(p[0]), float(p[1]), float(p[2]))))
    return out
