"""A search for tight scenes: moves generated from the current arrangement (docs/reach.md).

Where the walks (:mod:`.walk`) and the fixed-candidate search (:mod:`.search`) fail, each
expanded arrangement works on the exact free region of every disc it may move (closed-form
special points, :func:`free_points`): goal moves, in-pocket shifts, blockers uncovering a goal,
parking spots and pocket tips. Greedy best-first, bounded by a node count and the deadline; only
for all-disc scenes without obstacles. The moves and why they keep the placement rule:
docs/reach.md, section 4.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rearrange.planners.dependency.instance import Instance, Move, placeable
from rearrange.result import Result

#: Relative growth of the circles the special points are computed on, so that rounding keeps
#: them outside the true discs.
GROW = 1.0 + 1e-9


@dataclass(frozen=True)
class TightResult:
    """Outcome: ``moves`` (None without a plan) and the number of arrangements expanded."""

    moves: list[Move] | None
    expanded: int


def applicable(inst: Instance) -> bool:
    """Does the search handle ``inst`` (every object a disc, no obstacles)?"""
    return (bool(len(inst.misplaced)) and bool(inst.round_shape.all())
            and not len(inst.scene.obstacles))


def free_points(box: tuple[float, float, float, float], centres: NDArray[np.float64],
                radii: NDArray[np.float64], targets: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Special points of the region ``box`` minus the open discs (``centres``, ``radii``):
    its vertices, and for each of ``targets`` its nearest point (NaN when the region is empty).
    """
    x0, y0, x1, y1 = box
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    rad = np.asarray(radii, dtype=float) * GROW
    pts = [np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])]
    if len(c):
        # Circle - box edge crossings.
        for x in (x0, x1):
            h = rad * rad - (x - c[:, 0]) ** 2
            ok = h >= 0
            s = np.sqrt(h[ok])
            pts.append(np.column_stack([np.full(2 * int(ok.sum()), x),
                                        np.concatenate([c[ok, 1] + s, c[ok, 1] - s])]))
        for y in (y0, y1):
            h = rad * rad - (y - c[:, 1]) ** 2
            ok = h >= 0
            s = np.sqrt(h[ok])
            pts.append(np.column_stack([np.concatenate([c[ok, 0] + s, c[ok, 0] - s]),
                                        np.full(2 * int(ok.sum()), y)]))
        # Circle - circle crossings.
        i, j = np.triu_indices(len(c), 1)
        d = np.hypot(c[j, 0] - c[i, 0], c[j, 1] - c[i, 1])
        ok = (d > 0) & (d < rad[i] + rad[j]) & (d > np.abs(rad[i] - rad[j]))
        i, j, d = i[ok], j[ok], d[ok]
        a = (rad[i] ** 2 - rad[j] ** 2 + d * d) / (2 * d)
        h = np.sqrt(np.maximum(rad[i] ** 2 - a * a, 0.0))
        ux, uy = (c[j, 0] - c[i, 0]) / d, (c[j, 1] - c[i, 1]) / d
        mx, my = c[i, 0] + a * ux, c[i, 1] + a * uy
        pts.append(np.column_stack([mx - h * uy, my + h * ux]))
        pts.append(np.column_stack([mx + h * uy, my - h * ux]))
    verts = _keep_free(np.vstack(pts), box, c, radii)
    near = np.full((len(targets), 2), np.nan)
    for t_i, t in enumerate(np.asarray(targets, dtype=float).reshape(-1, 2)):
        cand = [t[None, :], np.clip(t, (x0, y0), (x1, y1))[None, :],
                np.array([[x0, t[1]], [x1, t[1]], [t[0], y0], [t[0], y1]])]
        if len(c):
            v = t - c
            n = np.hypot(v[:, 0], v[:, 1])
            ok = n > 0
            cand.append(c[ok] + v[ok] / n[ok, None] * rad[ok, None])
        cand_a = _keep_free(np.vstack(cand), box, c, radii)
        allc = np.vstack([cand_a, verts])
        if len(allc):
            near[t_i] = allc[int(np.argmin(np.hypot(*(allc - t).T)))]
    return verts, near


def _keep_free(pts: NDArray[np.float64], box: tuple[float, float, float, float],
               c: NDArray[np.float64], radii: NDArray[np.float64]) -> NDArray[np.float64]:
    """The points inside ``box`` and at least ``radii`` from every centre."""
    x0, y0, x1, y1 = box
    pts = pts[np.isfinite(pts).all(axis=1)]
    pts = np.clip(pts, (x0, y0), (x1, y1))
    if len(c) and len(pts):
        d = np.hypot(pts[:, None, 0] - c[None, :, 0], pts[:, None, 1] - c[None, :, 1])
        pts = pts[(d >= np.asarray(radii)[None, :]).all(axis=1)]
    return pts


def _spread(pts: NDArray[np.float64], count: int, rng: np.random.Generator
            ) -> NDArray[np.float64]:
    """Up to ``count`` of ``pts``, far apart (farthest-point order from a random one)."""
    if len(pts) <= count:
        return pts
    keep = [int(rng.integers(len(pts)))]
    d = np.hypot(*(pts - pts[keep[0]]).T)
    while len(keep) < count:
        i = int(np.argmax(d))
        keep.append(i)
        d = np.minimum(d, np.hypot(*(pts - pts[i]).T))
    return pts[keep]


def tight_search(inst: Instance, rng: np.random.Generator, deadline: float,
                 max_nodes: int = 20_000, corners: int = 4) -> TightResult:
    """Greedy best-first search over arrangements with moves from the free regions (module
    docstring). Stops at ``deadline`` or after ``max_nodes`` expansions."""
    if not applicable(inst):
        return TightResult(None, 0)
    sc = inst.scene
    movable = inst.misplaced.tolist()
    goals = inst.goals
    radius = inst.radius
    scale = float(np.min(radius[movable]))
    cell = scale / 20.0
    start = inst.starts.copy()
    mv = np.asarray(movable, dtype=np.intp)

    def score(pos: NDArray[np.float64]) -> tuple[int, float]:
        off = sum(1 for k in movable if not inst.is_goal(k, pos[k]))
        dist = float(np.hypot(*(pos[mv, :2] - goals[mv, :2]).T).sum()) / scale
        return off, dist

    def key(pos: NDArray[np.float64]) -> tuple[int, ...]:
        return tuple(np.round(pos[mv, :2].ravel() / cell).astype(int).tolist())

    tie = itertools.count()
    parent: dict[tuple[int, ...], tuple[tuple[int, ...], int, tuple[float, float, float]] | None]
    parent = {key(start): None}
    states = {key(start): start}
    off, dist = score(start)
    heap = [(off, dist, next(tie), key(start))]
    expanded = 0
    while heap and expanded < max_nodes:
        if expanded % 8 == 0 and time.perf_counter() > deadline:
            break
        off, _, _, sk = heapq.heappop(heap)
        pos = states[sk]
        if off == 0:
            return TightResult(_moves(parent, sk), expanded)
        expanded += 1
        for k, pose in _children(inst, sc.clearance, pos, rng, corners):
            child = pos.copy()
            child[k] = pose
            ck = key(child)
            if ck in parent:
                continue
            parent[ck] = (sk, k, (float(pose[0]), float(pose[1]), float(pose[2])))
            states[ck] = child
            c_off, c_dist = score(child)
            heapq.heappush(heap, (c_off, c_dist, next(tie), ck))
    return TightResult(None, expanded)


def _children(inst: Instance, clearance: float, pos: NDArray[np.float64],
              rng: np.random.Generator, corners: int
              ) -> list[tuple[int, NDArray[np.float64]]]:
    """The moves of an arrangement (docs/reach.md, section 4)."""
    sc = inst.scene
    r = sc.rules
    n = sc.n
    goals = inst.goals
    radius = inst.radius
    movable = inst.misplaced.tolist()
    off = [k for k in movable if not inst.is_goal(k, pos[k])]
    out: list[tuple[int, NDArray[np.float64]]] = []
    done: set[int] = set()
    everyone = np.arange(n)
    for k in off:
        others = everyone[everyone != k]
        geoms = np.array([inst.footprint(int(j), pos[j]) for j in others], dtype=object)
        if placeable(inst, k, goals[k:k + 1], others, pos[others], geoms)[0]:
            out.append((k, goals[k].copy()))
            done.add(k)
    for k in movable:
        others = everyone[everyone != k]
        rk = float(radius[k])
        box = (r.xmin + rk, r.ymin + rk, r.xmax - rk, r.ymax - rk)
        if box[0] > box[2] or box[1] > box[3]:
            continue
        c = pos[others, :2]
        need = radius[others] + rk + clearance
        targets = [pos[k, :2]]
        if k in off and k not in done:
            targets.append(goals[k, :2])
        verts, near = free_points(box, c, need, np.array(targets))
        cand = [near[1:]] if len(targets) > 1 else []
        # Uncover each goal this disc covers; park where no goal of a disc off its goal is hit.
        blocked = [i for i in off if i != k]
        if blocked:
            gi = np.asarray(blocked, dtype=np.intp)
            gneed = radius[gi] + rk + clearance
            covering = np.hypot(*(goals[gi, :2] - pos[k, :2]).T) < gneed
            for i, g_need in zip(gi[covering].tolist(), gneed[covering].tolist(), strict=True):
                _, nr = free_points(box, np.vstack([c, goals[i:i + 1, :2]]),
                                    np.concatenate([need, [g_need]]), pos[k:k + 1, :2])
                cand.append(nr)
            pv, pn = free_points(box, np.vstack([c, goals[gi, :2]]),
                                 np.concatenate([need, gneed]), pos[k:k + 1, :2])
            cand.append(pn)
            if len(pv):
                cand.append(pv[rng.integers(len(pv))][None, :])
        cand.append(_spread(verts, corners, rng))
        xy = np.vstack(cand) if cand else np.zeros((0, 2))
        xy = xy[np.isfinite(xy).all(axis=1)]
        if not len(xy):
            continue
        xy = np.unique(np.round(xy, 9), axis=0)
        moved = np.hypot(*(xy - pos[k, :2]).T) > 1e-6 * rk
        for p in xy[moved]:
            pose = (float(p[0]), float(p[1]), float(pos[k, 2]))
            if not inst.is_goal(k, pose):
                out.append((k, np.array(pose)))
    return out


def _moves(parent: dict[tuple[int, ...], tuple[tuple[int, ...], int,
                                                tuple[float, float, float]] | None],
           sk: tuple[int, ...]) -> list[Move]:
    steps: list[Move] = []
    link = parent[sk]
    while link is not None:
        prev, k, pose = link
        steps.append((k, pose))
        link = parent[prev]
    steps.reverse()
    return steps


def rescue(inst: Instance, rng: np.random.Generator, deadline: float,
           max_objects: int = 40) -> Result | list[Move] | None:
    """What the dependency planner does when its constructions fail: first the proof of
    infeasibility (:func:`rearrange.bounds.reach.prove_infeasible`, within a quarter of the time
    left; an ``INFEASIBLE`` result naming it), then this search with half the time left (its
    moves), else None."""
    from rearrange.bounds.reach import METHOD, prove_infeasible
    from rearrange.planners.common import failed
    from rearrange.result import Status

    # A quarter of the time left at most: later constructions may still find a plan.
    now = time.perf_counter()
    proof = prove_infeasible(inst.scene, deadline=now + 0.25 * max(0.0, deadline - now))
    if proof is not None:
        return failed(proof.message, Status.INFEASIBLE,
                      info={"proof": METHOD, "proof_rounds": proof.reach.rounds})
    if not applicable(inst) or len(inst.misplaced) > max_objects:
        return None
    now = time.perf_counter()
    return tight_search(inst, rng, now + 0.5 * max(0.0, deadline - now)).moves
