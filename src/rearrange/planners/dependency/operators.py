"""Improvement operators on schedules (docs/dependency.md).

Each takes a schedule and returns a better or equal one, checked cheaply through the order
constraints of :mod:`~rearrange.planners.dependency.schedule` (poses never change, so a reorder
that respects them stays valid): :func:`reorder`, :func:`perturb` (orders), :func:`relocate`
(buffer poses), :func:`collapse` (drop buffer visits), :func:`merge_visits`. The planner
confirms every kept result with :func:`rearrange.simulate.simulate`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rearrange.planners import tour
from rearrange.planners.dependency.instance import (
    Instance,
    Move,
    pair_conflicts,
    placeable,
    pose_tuple,
)
from rearrange.planners.dependency.schedule import (
    Stays,
    Timeline,
    conflict_pairs,
    constraints,
    path_length,
    stays,
    timeline,
)

#: Largest schedule ordered exactly by Held-Karp in :func:`reorder` (``tour.held_karp``; about
#: 5 ms at 12 moves, 0.2 s at 15).
EXACT_MOVES = 12
#: Longer plans keep their order: the tour's dense cost matrices take 8 m^2 bytes each
#: (10,000 moves: 0.8 GB apiece, seconds to build).
MAX_REORDER_MOVES = 5000
#: Normal-sampling scales around each attractor of a buffer pose, in units of the object's radius.
RING_SCALES = (0.3, 1.0, 2.5)


def reorder(inst: Instance, moves: Sequence[Move], time_limit: float) -> list[Move]:
    """The best order of ``moves`` found under their order constraints (positions unchanged).

    Empty travel between moves is an asymmetric open path with precedences (:mod:`tour`):
    Held-Karp up to :data:`EXACT_MOVES` moves, else Or-opt and 2-opt from the given order.
    Never worse than ``moves``.
    """
    if len(moves) < 2 or time_limit <= 0 or len(moves) > MAX_REORDER_MOVES:
        return list(moves)
    key = tuple(moves)
    known = inst._orders.get(key)
    if known is not None:
        return list(known)
    cons = constraints(inst, moves)
    if cons is None:
        return list(moves)
    tl = timeline(inst, moves)
    prob = tour.Problem.from_points(tl.pick, tl.place, inst.home, inst.home, cons)
    t0 = time.perf_counter()
    if len(moves) <= EXACT_MOVES:
        order = tour.held_karp(prob).order
    else:
        order = tour.local_search(prob, tuple(range(len(moves))), time_limit).order
    out = [moves[t] for t in order]
    # The anytime loop reorders the same schedule now and then; an order found before its
    # time limit ran out is what a new search would find too, so it is kept.
    if time.perf_counter() - t0 < time_limit:
        if len(inst._orders) > 2_000:
            inst._orders.clear()
        inst._orders[key] = tuple(out)
    return out


def perturb(
    inst: Instance, moves: Sequence[Move], rng: np.random.Generator, strength: int
) -> list[Move]:
    """``strength`` random relocations of single moves to other positions their constraints
    allow (the kick of an iterated local search)."""
    cons = constraints(inst, moves)
    if cons is None or len(moves) < 3:
        return list(moves)
    m = len(moves)
    order = list(range(m))
    before: list[list[int]] = [[] for _ in range(m)]
    after: list[list[int]] = [[] for _ in range(m)]
    for s, t in cons:
        before[t].append(s)
        after[s].append(t)
    for _ in range(strength):
        pos = {v: i for i, v in enumerate(order)}
        v = int(rng.integers(m))
        lo = max((pos[u] for u in before[v]), default=-1) + 1
        hi = min((pos[u] for u in after[v]), default=m)
        i = pos[v]
        order.pop(i)
        # Positions lo..hi-1 of the old order stay legal once v is out.
        hi -= 1
        j = int(rng.integers(lo, hi + 1))
        order.insert(j, v)
    return [moves[t] for t in order]


def _weiszfeld(points: NDArray[np.float64], iterations: int = 30) -> NDArray[np.float64]:
    """Geometric median of ``points`` (the pose minimising the sum of distances to them)."""
    x = points.mean(axis=0)
    for _ in range(iterations):
        d = np.hypot(*(points - x).T)
        if np.any(d < 1e-9):
            return points[int(np.argmin(d))].copy()
        w = 1.0 / d
        x = (points * w[:, None]).sum(axis=0) / w.sum()
    return np.asarray(x)


def detour_points(tl: Timeline, t: int) -> NDArray[np.float64]:
    """The positions whose distance to move ``t``'s place pose is part of the tool path.

    Move ``t`` places its object at ``x``, picked again by move ``e = next[t]``: the path has
    ``pick_t -> x``, ``x -> pick_{t+1}`` (unless ``t + 1 = e``), ``place_{e-1} -> x`` and
    ``x -> place_e``.
    """
    e = int(tl.next[t])
    pts = [tl.pick[t, :2]]
    if t + 1 != e and t + 1 < len(tl):
        pts.append(tl.pick[t + 1, :2])
    if e < len(tl):
        if e - 1 != t:
            pts.append(tl.place[e - 1, :2])
        pts.append(tl.place[e, :2])
    return np.array(pts, dtype=float)


def sample_around(
    rng: np.random.Generator,
    attractors: NDArray[np.float64],
    scale: float,
    thetas: Sequence[float],
    per: int,
    bounds: tuple[float, float, float, float],
    uniform: int = 0,
) -> NDArray[np.float64]:
    """Candidate poses: normal around each attractor at :data:`RING_SCALES` times ``scale``
    (``per`` each), plus ``uniform`` over ``bounds``; headings drawn from ``thetas``."""
    att = np.asarray(attractors, dtype=float).reshape(-1, 2)
    # One draw for every attractor and ring: the generator fills the array in C order, so this
    # gives exactly the numbers of one call per attractor and ring, in that order. Drawn as
    # ``loc + scale * z`` and ``low + (high - low) * u``, which is how ``Generator.normal`` and
    # ``Generator.uniform`` compute their values (the same numbers, without their broadcasting
    # machinery; a test checks it).
    rings = np.asarray(RING_SCALES, dtype=float) * scale
    m = len(att) * len(rings) * per
    out = np.empty((m + uniform, 3))
    z = rng.standard_normal(size=(len(att), len(rings), per, 2))
    z *= rings[None, :, None, None]
    z += att[:, None, None, :]
    out[:m, :2] = z.reshape(-1, 2)
    if uniform:
        lo = np.asarray(bounds[:2], dtype=float)
        u = rng.random((uniform, 2))
        u *= np.asarray(bounds[2:], dtype=float) - lo
        u += lo
        out[m:, :2] = u
    heading = np.asarray(thetas, dtype=float)
    # A draw from a single heading takes nothing from the generator: skip it.
    out[:, 2] = (heading[0] if len(heading) == 1
                 else heading[rng.integers(0, len(heading), size=len(out))])
    return out


def _alive(st: Stays, lo: int, hi: int, k: int) -> NDArray[np.intp]:
    """Stays of objects other than ``k`` on the plane at some moment in ``[lo, hi)``."""
    return np.flatnonzero((st.obj != k) & (st.begin < hi) & (st.end > lo))


def relocate(
    inst: Instance, moves: Sequence[Move], rng: np.random.Generator, samples: int = 96
) -> list[Move]:
    """Move every buffer pose to the free spot that shortens the tool path most (if any).

    For a buffer move ``t`` (object ``k``, picked again at ``e``), candidates are sampled around
    the geometric median of :func:`detour_points` and around each of them; a candidate is
    admissible when it is inside the workspace and conflicts with no obstacle, fixed object and
    no stay of another object that is on the plane during ``[t, e)``, so the schedule stays valid
    without reordering. Rotating at the buffer is allowed (start or goal heading).
    """
    out = list(moves)
    tl = timeline(inst, out)
    r = inst.scene.rules
    bounds = r.buffer_box()
    for t in range(len(out)):
        k, place = out[t]
        if inst.is_goal(k, place):
            continue
        st = stays(inst, out, tl)
        e = int(tl.next[t])
        pts = detour_points(tl, t)
        cur = np.asarray(place[:2])
        base = float(np.hypot(*(pts - cur).T).sum())
        attract = np.vstack([_weiszfeld(pts), pts, cur[None, :]])
        cand = sample_around(rng, attract, float(inst.radius[k]), inst.buffer_thetas(k),
                             max(1, samples // (len(attract) * len(RING_SCALES))), bounds)
        cand = cand[inst.usable_buffer(k, cand)]
        if not len(cand):
            continue
        cost = np.hypot(cand[:, None, 0] - pts[None, :, 0], cand[:, None, 1] - pts[None, :, 1])
        total = cost.sum(axis=1)
        better = total < base - 1e-9
        if not better.any():
            continue
        cand, total = cand[better], total[better]
        alive = _alive(st, t, e, k)
        obj = np.concatenate([st.obj[alive], inst.static])
        poses = np.vstack([st.pose[alive].reshape(-1, 3), inst.starts[inst.static].reshape(-1, 3)])
        geoms = np.concatenate([st.geom[alive], inst.scene.start_footprints[inst.static]])
        ok = placeable(inst, k, cand, obj, poses, geoms)
        if ok.any():
            best = cand[ok][int(np.argmin(total[ok]))]
            out[t] = (k, pose_tuple(best))
            tl = timeline(inst, out)
    return out


def _stay_conflicts(inst: Instance, st: Stays, i: int) -> NDArray[np.intp]:
    """Stays of other objects whose footprint conflicts with stay ``i``'s."""
    k = int(st.obj[i])
    others = np.flatnonzero(st.obj != k)
    if not len(others):
        return others
    hit = pair_conflicts(inst, np.full(len(others), k, dtype=np.intp),
                         np.repeat(st.pose[i:i + 1], len(others), axis=0),
                         np.repeat(st.geom[i:i + 1], len(others)),
                         st.obj[others], st.pose[others], st.geom[others])
    return others[hit]


def _conflict_lists(inst: Instance, st: Stays) -> list[list[int]]:
    """Per stay, the stays of other objects whose footprints conflict with it: what
    :func:`_stay_conflicts` gives for each, from one tree query (:func:`conflict_pairs`)."""
    a, b = conflict_pairs(inst, st)
    out: list[list[int]] = [[] for _ in range(len(st.obj))]
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        out[x].append(y)
        out[y].append(x)
    return out


def _slot_lengths(inst: Instance, tl: Timeline, t: int, e: int, lo: int,
                  hi: int) -> NDArray[np.float64]:
    """Tool paths (up to rounding) of the schedules :func:`collapse` compares for slots
    ``lo..hi``: moves ``t`` (into a buffer) and ``e`` (out of it) replaced by one move from
    ``t``'s pick to ``e``'s place, inserted before the first other move at or after the slot."""
    m = len(tl)
    keep = np.ones(m, dtype=bool)
    keep[[t, e]] = False
    pick, place = tl.pick[keep, :2], tl.place[keep, :2]
    a, b = tl.pick[t, :2], tl.place[e, :2]
    base = float(np.hypot(*(place - pick).T).sum()) + float(np.hypot(*(b - a)))
    gaps = np.hypot(*(pick[1:] - place[:-1]).T)
    base += float(gaps.sum())
    # Insertion position among the kept moves for each slot, and the legs it opens and closes.
    tau = np.arange(lo, hi + 1)
    pos = tau - (t < tau) - (e < tau)
    r = len(pick)
    home = None if inst.home is None else np.asarray(inst.home, dtype=float)
    prev_pt = np.zeros((len(pos), 2))
    next_pt = np.zeros((len(pos), 2))
    has_prev, has_next = pos > 0, pos < r
    prev_pt[has_prev] = place[pos[has_prev] - 1]
    next_pt[has_next] = pick[pos[has_next]]
    old = np.zeros(len(pos))
    both = has_prev & has_next
    old[both] = gaps[pos[both] - 1]
    if home is not None:
        base += float(np.hypot(*(pick[0] - home)) + np.hypot(*(place[-1] - home))) if r else 0.0
        if r:
            old[~has_prev] = np.hypot(*(pick[0] - home))
            old[~has_next] = np.hypot(*(place[-1] - home))
        prev_pt[~has_prev] = home
        next_pt[~has_next] = home
        has_prev[:] = True
        has_next[:] = True
    add = np.where(has_prev, np.hypot(*(a - prev_pt).T), 0.0)
    add += np.where(has_next, np.hypot(*(next_pt - b).T), 0.0)
    return base - old + add


def collapse(inst: Instance, moves: Sequence[Move], deadline: float = math.inf) -> list[Move]:
    """Drop buffer visits that are not needed, repeatedly (fewer actions, shorter path).

    A buffer stay ``B`` of object ``k`` sits between its previous stay ``P`` (begun at move
    ``b0``, -1 for the start) and its next stay ``N`` (ended at move ``e1``; the length of the
    schedule for the goal). Dropping ``B`` means one move ``P -> N`` at some slot ``tau``
    instead of the two moves into and out of ``B``: ``P`` then lasts until ``tau`` and ``N``
    from ``tau`` on. Every other stay conflicting with ``P`` must begin at or after ``tau`` (or
    have ended before ``b0``), every one conflicting with ``N`` must end before ``tau`` (or
    begin after ``e1``): an interval of slots, of which the one with the shortest tool path is
    taken. This turns "to a buffer, later to the goal" into "straight to the goal" whenever the
    goal is free at some moment while the start is still needed by nobody. Stops looking at
    ``deadline`` (the moves so far are kept).
    """
    out = list(moves)
    changed = True
    while changed:
        changed = False
        tl = timeline(inst, out)
        st = stays(inst, out, tl)
        m = len(out)
        n_start = int((tl.prev < 0).sum())
        near = _conflict_lists(inst, st)
        for t in range(m):
            k, place = out[t]
            if inst.is_goal(k, place):
                continue
            if time.perf_counter() > deadline:
                return out
            e = int(tl.next[t])
            p = int(tl.prev[t])
            before = n_start + p if p >= 0 else int(
                np.flatnonzero((st.obj == k) & (st.begin < 0))[0])
            after = n_start + e
            b0, e1 = int(st.begin[before]), int(st.end[after])
            lo, hi = b0 + 1, e1
            for s_ in near[before]:
                if st.end[s_] > b0:
                    hi = min(hi, int(st.begin[s_]))
            for s_ in near[after]:
                if st.begin[s_] < e1:
                    lo = max(lo, int(st.end[s_]) + 1)
            if lo > hi:
                continue
            rest = [i for i in range(m) if i not in (t, e)]
            best: list[Move] | None = None
            best_len = math.inf
            # Every slot's path by insertion deltas; only the slots within rounding of the
            # least are measured exactly (path_length), in slot order: the first shortest
            # of all slots is among them, so the choice is that of measuring every slot.
            approx = _slot_lengths(inst, tl, t, e, lo, hi)
            tol = 1e-9 * (abs(float(approx.min())) + 1.0)
            for tau in (lo + np.flatnonzero(approx <= approx.min() + tol)).tolist():
                cand = ([out[i] for i in rest if i < tau] + [out[e]]
                        + [out[i] for i in rest if i >= tau])
                length = path_length(inst, cand)
                if length < best_len:
                    best, best_len = cand, length
            if best is not None:
                out = best
                changed = True
                break
    return out


def merge_visits(
    inst: Instance, moves: Sequence[Move], rng: np.random.Generator, samples: int = 96
) -> list[Move]:
    """Turn two buffer visits in a row of one object into one, where a single pose fits.

    Object ``k`` placed at buffer ``B1`` by move ``t1``, moved on to buffer ``B2`` by ``t2`` and
    picked from there by ``e``: a pose ``x`` that conflicts with no stay of another object on
    the plane during ``[t1, e)`` (sampled like :func:`relocate`, around the points of the
    detour) replaces both, and move ``t2`` is dropped: one action fewer.
    """
    out = list(moves)
    r = inst.scene.rules
    bounds = r.buffer_box()
    t1 = 0
    tl = None
    while t1 < len(out):
        k, place = out[t1]
        if inst.is_goal(k, place):
            t1 += 1
            continue
        # The timeline changes only when a merge changes the plan (O(moves) to build).
        tl = timeline(inst, out) if tl is None else tl
        t2 = int(tl.next[t1])
        if t2 >= len(out) or inst.is_goal(*out[t2]):
            t1 += 1
            continue
        e = int(tl.next[t2])
        st = stays(inst, out, tl)
        pts = np.array([tl.pick[t1, :2], tl.place[e, :2]])
        cand = sample_around(rng, np.vstack([_weiszfeld(pts), pts, tl.place[[t1, t2], :2]]),
                             float(inst.radius[k]), inst.buffer_thetas(k),
                             max(1, samples // (5 * len(RING_SCALES))), bounds,
                             uniform=samples // 2)
        cand = cand[inst.usable_buffer(k, cand)]
        alive = _alive(st, t1, e, k)
        obj = np.concatenate([st.obj[alive], inst.static])
        poses = np.vstack([st.pose[alive].reshape(-1, 3), inst.starts[inst.static].reshape(-1, 3)])
        geoms = np.concatenate([st.geom[alive], inst.scene.start_footprints[inst.static]])
        ok = placeable(inst, k, cand, obj, poses, geoms)
        if ok.any():
            free = cand[ok]
            cost = np.hypot(*(free[:, None, :2] - pts[None, :, :]).transpose(2, 0, 1)).sum(1)
            out[t1] = (k, pose_tuple(free[int(np.argmin(cost))]))
            out.pop(t2)
            tl = None
            continue
        t1 += 1
    return out
