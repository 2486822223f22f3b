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


class _Generator:
    """The moves of :func:`tight_search` (docs/reach.md, section 4), batched: per arrangement
    one array pass per disc radius computes the special points shared by every disc of that
    radius (box corners, circle-edge and circle-circle crossings of the circles about every
    object's centre and every misplaced goal), then each disc's projections of its position and
    goal; which point lies in which disc's region is a mask over the circles."""

    def __init__(self, inst: Instance, corners: int) -> None:
        sc = inst.scene
        r = sc.rules
        self.inst = inst
        self.corners = corners
        self.n = n = sc.n
        self.mv = mv = np.asarray(inst.misplaced, dtype=np.intp)
        self.m = m = len(mv)
        rad = inst.radius
        self.rk = rk = rad[mv]
        self.box = np.column_stack([r.xmin + rk, r.ymin + rk, r.xmax - rk, r.ymax - rk])
        self.box_ok = (self.box[:, 0] <= self.box[:, 2]) & (self.box[:, 1] <= self.box[:, 3])
        # Circles 0..n-1 about the objects' centres, n..n+m-1 about the misplaced goals.
        owner = np.concatenate([np.arange(n), mv])
        self.cn = cn = n + m
        self.need = rk[:, None] + rad[owner][None, :] + sc.clearance
        self.grown = self.need * GROW
        self.pi, self.pj = np.triu_indices(cn, 1)
        # Discs with the same radius share their vertices.
        self.groups = [np.flatnonzero(rk == v) for v in np.unique(rk)]
        # Sources of each vertex (the circles it lies on; cn: none): corners, edge crossings
        # (4 edges x 2 per circle), circle crossings (2 per pair).
        per_c = np.repeat(np.arange(cn), 2)
        self.vs1 = np.concatenate([np.full(4, cn), per_c, per_c, per_c, per_c, self.pi, self.pi])
        self.vs2 = np.concatenate([np.full(4 + 8 * cn, cn), self.pj, self.pj])
        # Per target (position, goal): itself, its clamp, 4 edge projections, one per circle.
        self.ts1 = np.concatenate([np.full(6, cn), np.arange(cn)])
        base = np.zeros((m, cn + 1), dtype=bool)
        base[:, :n] = True
        base[np.arange(m), mv] = False
        base[:, cn] = True
        self.base = base
        self.scale = float(np.min(rk)) if m else 1.0

    def _vertices(self, cc: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """The vertex candidates of disc ``i``'s radius group, ``(Nv, 2)`` (NaN where none)."""
        cx, cy = cc[:, 0], cc[:, 1]
        R = self.grown[i]
        x0, y0, x1, y1 = self.box[i].tolist()
        out = [np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])]
        with np.errstate(invalid="ignore", divide="ignore"):
            for x in (x0, x1):
                s = np.sqrt(R * R - (x - cx) ** 2)  # NaN where the edge misses the circle
                out.append(np.column_stack([np.full(2 * len(cx), x),
                                            np.column_stack([cy + s, cy - s]).ravel()]))
            for y in (y0, y1):
                s = np.sqrt(R * R - (y - cy) ** 2)
                out.append(np.column_stack([np.column_stack([cx + s, cx - s]).ravel(),
                                            np.full(2 * len(cx), y)]))
            a_, b_ = self.pi, self.pj
            dx, dy = cx[b_] - cx[a_], cy[b_] - cy[a_]
            d = np.hypot(dx, dy)
            ri, rj = R[a_], R[b_]
            ok = (d > 0) & (d < ri + rj) & (d > np.abs(ri - rj))
            a = (ri * ri - rj * rj + d * d) / (2 * d)
            h = np.where(ok, np.sqrt(np.maximum(ri * ri - a * a, 0.0)), np.nan)
            ux, uy = dx / d, dy / d
            mx, my = cx[a_] + a * ux, cy[a_] + a * uy
            out.append(np.column_stack([mx - h * uy, my + h * ux]))
            out.append(np.column_stack([mx + h * uy, my - h * ux]))
        return np.vstack(out)

    def _targets(self, cc: NDArray[np.float64], i: int, t: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
        """Candidates for the nearest point of a region of disc ``i`` to ``t``."""
        x0, y0, x1, y1 = self.box[i].tolist()
        tx, ty = float(t[0]), float(t[1])
        fixed = np.array([[tx, ty], [min(max(tx, x0), x1), min(max(ty, y0), y1)],
                          [x0, ty], [x1, ty], [tx, y0], [tx, y1]])
        v = t - cc
        with np.errstate(invalid="ignore", divide="ignore"):
            proj = cc + v / np.hypot(v[:, 0], v[:, 1])[:, None] * self.grown[i][:, None]
        return np.vstack([fixed, proj])

    def _filter(self, pts: NDArray[np.float64], cc: NDArray[np.float64], i: int
                ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
        """Points clipped to disc ``i``'s box, which are usable (finite, in the box) and which
        circles each lies strictly inside."""
        b = self.box[i]
        tol = 1e-9 * self.scale
        with np.errstate(invalid="ignore"):
            ok = ((pts[:, 0] >= b[0] - tol) & (pts[:, 0] <= b[2] + tol)
                  & (pts[:, 1] >= b[1] - tol) & (pts[:, 1] <= b[3] + tol))
        pts = np.clip(np.where(ok[:, None], pts, b[:2]), b[:2], b[2:])
        inside = np.hypot(pts[:, None, 0] - cc[None, :, 0],
                          pts[:, None, 1] - cc[None, :, 1]) < self.need[i][None, :]
        return pts, ok, inside

    def children(self, pos: NDArray[np.float64], off: NDArray[np.bool_],
                 rng: np.random.Generator) -> list[tuple[int, NDArray[np.float64]]]:
        """The moves of arrangement ``pos``; ``off[i]``: movable disc ``i`` is off its goal."""
        inst, m, n, cn = self.inst, self.m, self.n, self.cn
        mv, goals = self.mv, inst.goals
        out: list[tuple[int, NDArray[np.float64]]] = []
        done = np.zeros(m, dtype=bool)
        # Goal moves: sure-free by the sums of radii, sure-blocked when deep, else the rule.
        slack = np.hypot(goals[mv, None, 0] - pos[None, :, 0],
                         goals[mv, None, 1] - pos[None, :, 1]) - self.need[:, :n]
        slack[np.arange(m), mv] = np.inf
        low = slack.min(axis=1)
        for i in np.flatnonzero(off).tolist():
            k = int(mv[i])
            if low[i] >= 1e-9 * self.scale:
                good = True
            elif low[i] < -1e-3 * self.scale:
                good = False
            else:
                others = inst.others(k)
                geoms = np.array([inst.footprint(int(j), pos[j]) for j in others],
                                 dtype=object)
                good = bool(placeable(inst, k, goals[k:k + 1], others, pos[others], geoms)[0])
            if good:
                out.append((k, goals[k].copy()))
                done[i] = True
        cc = np.vstack([pos[:, :2], goals[mv, :2]])
        # Region masks over the circles (last column: "no circle", always in): A the free
        # region, P it minus the goals of the other discs off them, B_g it minus goal g.
        mask_a = self.base
        mask_p = mask_a.copy()
        mask_p[:, n + np.flatnonzero(off)] = True
        mask_p[np.arange(m), n + np.arange(m)] = False
        cov = np.hypot(goals[mv, None, 0] - pos[mv, 0][:, None],
                       goals[mv, None, 1] - pos[mv, 1][:, None]) < self.need[:, n:]
        cov &= off[None, :]
        cov[np.arange(m), np.arange(m)] = False
        others_off = off.sum() - off > 0
        for grp in self.groups:
            g0 = int(grp[0])
            if not self.box_ok[g0]:
                continue
            vpts, vok, vin = self._filter(self._vertices(cc, g0), cc, g0)
            vin_f = vin.astype(np.float32)
            free_a = vok[:, None] & (vin_f @ mask_a[grp, :cn].T.astype(np.float32) == 0)
            free_p = free_a & (vin_f @ mask_p[grp, :cn].T.astype(np.float32) == 0)
            for col, i in enumerate(grp.tolist()):
                k = int(mv[i])
                here = pos[k, :2]
                ma, mp = mask_a[i], mask_p[i]
                va = free_a[:, col] & ma[self.vs1] & ma[self.vs2]
                cand: list[NDArray[np.float64]] = []
                tp, tok, tin = self._filter(self._targets(cc, i, here), cc, i)
                d_v = np.hypot(vpts[:, 0] - here[0], vpts[:, 1] - here[1])
                d_t = np.hypot(tp[:, 0] - here[0], tp[:, 1] - here[1])
                if off[i] and not done[i]:
                    gp, gok, gin = self._filter(self._targets(cc, i, goals[k, :2]), cc, i)
                    g_a = gok & ~(gin & ma[None, :cn]).any(axis=1) & ma[self.ts1]
                    cand.append(_nearest(vpts, va, goals[k, :2], gp, g_a))
                for g in np.flatnonzero(cov[i]).tolist():
                    c = n + g
                    mb = ma.copy()
                    mb[c] = True
                    vb = free_a[:, col] & ~vin[:, c] & mb[self.vs1] & mb[self.vs2]
                    t_b = tok & ~(tin & mb[None, :cn]).any(axis=1) & mb[self.ts1]
                    cand.append(_nearest_d(vpts, vb, d_v, tp, t_b, d_t))
                if others_off[i]:
                    vp = free_p[:, col] & mp[self.vs1] & mp[self.vs2]
                    t_p = tok & ~(tin & mp[None, :cn]).any(axis=1) & mp[self.ts1]
                    cand.append(_nearest_d(vpts, vp, d_v, tp, t_p, d_t))
                    pv = vpts[vp]
                    if len(pv):
                        cand.append(pv[rng.integers(len(pv))][None, :])
                cand.append(_spread(vpts[va], self.corners, rng))
                seen: set[tuple[float, float]] = set()
                for xy in np.vstack(cand).round(9).tolist():
                    p = (xy[0], xy[1])
                    if p in seen or np.hypot(p[0] - here[0], p[1] - here[1]) <= 1e-6 * self.rk[i]:
                        continue
                    seen.add(p)
                    pose = (p[0], p[1], float(pos[k, 2]))
                    if not inst.is_goal(k, pose):
                        out.append((k, np.array(pose)))
        return out


def _nearest(vpts: NDArray[np.float64], vsel: NDArray[np.bool_], t: NDArray[np.float64],
             tpts: NDArray[np.float64], tsel: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The point nearest ``t`` among the selected vertices and target points (0 or 1 rows)."""
    d_v = np.hypot(vpts[:, 0] - t[0], vpts[:, 1] - t[1])
    d_t = np.hypot(tpts[:, 0] - t[0], tpts[:, 1] - t[1])
    return _nearest_d(vpts, vsel, d_v, tpts, tsel, d_t)


def _nearest_d(vpts: NDArray[np.float64], vsel: NDArray[np.bool_], d_v: NDArray[np.float64],
               tpts: NDArray[np.float64], tsel: NDArray[np.bool_], d_t: NDArray[np.float64]
               ) -> NDArray[np.float64]:
    """:func:`_nearest` with the distances given."""
    best = np.zeros((0, 2))
    best_d = np.inf
    for pts, sel, d in ((tpts, tsel, d_t), (vpts, vsel, d_v)):
        if sel.any():
            j = np.flatnonzero(sel)[int(np.argmin(d[sel]))]
            if d[j] < best_d:
                best, best_d = pts[j:j + 1], float(d[j])
    return best


def tight_search(inst: Instance, rng: np.random.Generator, deadline: float,
                 max_nodes: int = 20_000, corners: int = 4) -> TightResult:
    """Greedy best-first search over arrangements with moves from the free regions (module
    docstring). Stops at ``deadline`` or after ``max_nodes`` expansions."""
    if not applicable(inst):
        return TightResult(None, 0)
    gen = _Generator(inst, corners)
    mv = gen.mv
    goals = inst.goals
    scale = gen.scale
    cell = scale / 20.0
    start = inst.starts.copy()

    def offs(pos: NDArray[np.float64]) -> NDArray[np.bool_]:
        return ~(pos[mv] == goals[mv]).all(axis=1)

    def score(pos: NDArray[np.float64]) -> tuple[int, float]:
        dist = float(np.hypot(*(pos[mv, :2] - goals[mv, :2]).T).sum()) / scale
        return int(offs(pos).sum()), dist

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
        for k, pose in gen.children(pos, offs(pos), rng):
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
