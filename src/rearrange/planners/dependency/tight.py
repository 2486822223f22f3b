"""A search for tight scenes: moves generated from the current arrangement (docs/reach.md).

Where the walks (:mod:`.walk`) and the fixed-candidate search (:mod:`.search`) fail, each
expanded arrangement works on the exact free region of every disc it may move (closed-form
special points, batched in :class:`_Generator`): goal moves, in-pocket shifts, blockers
uncovering a goal, parking spots and pocket tips. Bidirectional width-based best-first search
(:func:`tight_search`), bounded by a node count and the deadline; only for all-disc scenes
without obstacles. The moves and why they keep the placement rule:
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
from rearrange.planners.dependency.reverse import reversed_scene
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
        #: Buffer regions (zones, keep-outs): then every non-goal move is tested by the rule.
        self.regions = r.regions is not None

    def _vertices(self, cc: NDArray[np.float64], i: int
                  ) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
        """The vertex candidates of disc ``i``'s radius group, ``(Nv, 2)``, and the circles
        each lies on (``vs1``, ``vs2``; ``circles``: none)."""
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
        pts = np.vstack(out)
        keep = np.isfinite(pts).all(axis=1)
        return pts[keep], self.vs1[keep], self.vs2[keep]

    def _targets(self, cc: NDArray[np.float64], i: int, t: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
        """Candidates for the nearest point of a region of disc ``i``'s radius to each target
        ``t[..., :]``: shape ``t.shape[:-1] + (6 + circles, 2)``."""
        x0, y0, x1, y1 = self.box[i].tolist()
        tx, ty = t[..., 0:1], t[..., 1:2]
        fixed = np.stack([np.concatenate([tx, np.clip(tx, x0, x1), np.full_like(tx, x0),
                                          np.full_like(tx, x1), tx, tx], axis=-1),
                          np.concatenate([ty, np.clip(ty, y0, y1), ty, ty,
                                          np.full_like(ty, y0), np.full_like(ty, y1)],
                                         axis=-1)], axis=-1)
        v = t[..., None, :] - cc
        with np.errstate(invalid="ignore", divide="ignore"):
            proj = cc + v / np.hypot(v[..., 0], v[..., 1])[..., None] * self.grown[i][:, None]
        return np.concatenate([fixed, proj], axis=-2)

    def _filter(self, pts: NDArray[np.float64], cc: NDArray[np.float64], i: int
                ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
        """Points ``(..., 2)`` clipped to disc ``i``'s box, which are usable (finite, in the
        box) and which circles each lies strictly inside (``(..., circles)``)."""
        b = self.box[i]
        tol = 1e-9 * self.scale
        with np.errstate(invalid="ignore"):
            ok = ((pts[..., 0] >= b[0] - tol) & (pts[..., 0] <= b[2] + tol)
                  & (pts[..., 1] >= b[1] - tol) & (pts[..., 1] <= b[3] + tol))
        pts = np.clip(np.where(ok[..., None], pts, b[:2]), b[:2], b[2:])
        inside = np.hypot(pts[..., None, 0] - cc[:, 0],
                          pts[..., None, 1] - cc[:, 1]) < self.need[i]
        return pts, ok, inside

    def children(self, pos: NDArray[np.float64], off: NDArray[np.bool_],
                 rng: np.random.Generator, movers: NDArray[np.bool_] | None = None
                 ) -> list[tuple[int, NDArray[np.float64]]]:
        """The moves of arrangement ``pos``; ``off[i]``: movable disc ``i`` is off its goal;
        ``movers[i]``: the moves of disc ``i`` are wanted (default: of every disc)."""
        inst, m, n, cn = self.inst, self.m, self.n, self.cn
        mv, goals = self.mv, inst.goals
        out: list[tuple[int, NDArray[np.float64]]] = []
        done = np.zeros(m, dtype=bool)
        if movers is None:
            movers = np.ones(m, dtype=bool)
        # Goal moves: sure-free by the sums of radii, sure-blocked when deep, else the rule.
        slack = np.hypot(goals[mv, None, 0] - pos[None, :, 0],
                         goals[mv, None, 1] - pos[None, :, 1]) - self.need[:, :n]
        slack[np.arange(m), mv] = np.inf
        low = slack.min(axis=1)
        for i in np.flatnonzero(off & movers).tolist():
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
            if not self.box_ok[g0] or not movers[grp].any():
                continue
            ks = mv[grp]
            here_g = pos[ks, :2]
            vraw, vs1, vs2 = self._vertices(cc, g0)
            vpts, vok, vin = self._filter(vraw, cc, g0)
            ma_g, mp_g = mask_a[grp], mask_p[grp]
            vin_f = vin.astype(np.float32)
            free_a = vok[:, None] & (vin_f @ ma_g[:, :cn].T.astype(np.float32) == 0)
            free_p = free_a & (vin_f @ mp_g[:, :cn].T.astype(np.float32) == 0)
            va_all = free_a & ma_g[:, vs1].T & ma_g[:, vs2].T
            vp_all = free_p & mp_g[:, vs1].T & mp_g[:, vs2].T
            d_v_all = np.hypot(vpts[:, None, 0] - here_g[None, :, 0],
                               vpts[:, None, 1] - here_g[None, :, 1])
            d_vg_all = np.hypot(vpts[:, None, 0] - goals[ks, 0][None, :],
                                vpts[:, None, 1] - goals[ks, 1][None, :])
            # Targets (own position, goal) of every disc of the group at once.
            tgt = np.stack([here_g, goals[ks, :2]], axis=1)
            tp_all, tok_all, tin_all = self._filter(self._targets(cc, g0, tgt), cc, g0)
            ts_a = ma_g[:, self.ts1][:, None, :]
            t_a_all = tok_all & ~(tin_all & ma_g[:, None, None, :cn]).any(axis=-1) & ts_a
            t_p_all = (tok_all[:, 0] & ~(tin_all[:, 0] & mp_g[:, None, :cn]).any(axis=-1)
                       & mp_g[:, self.ts1])
            d_t_all = np.hypot(tp_all[..., 0] - tgt[:, :, None, 0],
                               tp_all[..., 1] - tgt[:, :, None, 1])
            for col, i in enumerate(grp.tolist()):
                if not movers[i]:
                    continue
                k = int(mv[i])
                here = pos[k, :2]
                ma = mask_a[i]
                va = va_all[:, col]
                d_v = d_v_all[:, col]
                tp, tok, tin, d_t = tp_all[col, 0], tok_all[col, 0], tin_all[col, 0], \
                    d_t_all[col, 0]
                cand: list[NDArray[np.float64]] = []
                if off[i] and not done[i]:
                    cand.append(_nearest_d(vpts, va, d_vg_all[:, col], tp_all[col, 1],
                                           t_a_all[col, 1], d_t_all[col, 1]))
                for g in np.flatnonzero(cov[i]).tolist():
                    c = n + g
                    vb = (free_a[:, col] & ~vin[:, c] & (ma[vs1] | (vs1 == c))
                          & (ma[vs2] | (vs2 == c)))
                    t_b = (tok & ~(tin[:, :cn] & ma[None, :cn]).any(axis=1) & ~tin[:, c]
                           & (ma[self.ts1] | (self.ts1 == c)))
                    cand.append(_nearest_d(vpts, vb, d_v, tp, t_b, d_t))
                if others_off[i]:
                    vp = vp_all[:, col]
                    cand.append(_nearest_d(vpts, vp, d_v, tp, t_p_all[col], d_t))
                    pv = vpts[vp]
                    if len(pv):
                        cand.append(pv[rng.integers(len(pv))][None, :])
                cand.append(_spread(vpts[va], self.corners, rng))
                seen: set[tuple[float, float]] = set()
                mine: list[NDArray[np.float64]] = []
                for xy in np.vstack(cand).round(9).tolist():
                    p = (xy[0], xy[1])
                    if p in seen or np.hypot(p[0] - here[0], p[1] - here[1]) <= 1e-6 * self.rk[i]:
                        continue
                    seen.add(p)
                    pose = (p[0], p[1], float(pos[k, 2]))
                    if not inst.is_goal(k, pose):
                        mine.append(np.array(pose))
                if self.regions and mine:
                    # Buffer zones and keep-outs restrict these placements: the rule decides.
                    others = inst.others(k)
                    geoms = np.array([inst.footprint(int(j), pos[j]) for j in others],
                                     dtype=object)
                    ok = placeable(inst, k, np.array(mine), others, pos[others], geoms)
                    mine = [q for q, good in zip(mine, ok.tolist(), strict=True) if good]
                out.extend((k, q) for q in mine)
        return out


def _nearest_d(vpts: NDArray[np.float64], vsel: NDArray[np.bool_], d_v: NDArray[np.float64],
               tpts: NDArray[np.float64], tsel: NDArray[np.bool_], d_t: NDArray[np.float64]
               ) -> NDArray[np.float64]:
    """The nearest of the selected vertices ``vpts`` and target points ``tpts`` (distances
    ``d_v``, ``d_t``; a target point on ties): 0 or 1 rows."""
    dt = np.where(tsel, d_t, np.inf)
    dv = np.where(vsel, d_v, np.inf)
    jt, jv = int(dt.argmin()), int(dv.argmin())
    if dv[jv] < dt[jt]:
        return vpts[jv:jv + 1]
    if dt[jt] < np.inf:
        return tpts[jt:jt + 1]
    return np.zeros((0, 2))


#: Parent link of a searched arrangement: previous key, the disc moved, its new pose.
_Link = tuple[tuple[int, ...], int, tuple[float, float, float]] | None


class _Tree:
    """One direction of :func:`tight_search`: best-first from ``inst``'s starts towards its
    goals (the backward tree runs on the reversed scene)."""

    def __init__(self, inst: Instance, corners: int, cell: float, novel: float) -> None:
        self.inst = inst
        self.gen = _Generator(inst, corners)
        self.mv = self.gen.mv
        self.cell = cell
        self.tie = itertools.count()
        self.novel = novel * self.gen.scale
        self.seen: set[tuple[int, int, int, int]] = set()
        start = inst.starts.copy()
        k0 = self.key(start)
        self.parent: dict[tuple[int, ...], _Link] = {k0: None}
        self.states: dict[tuple[int, ...], NDArray[np.float64]] = {k0: start}
        self.heap: list[tuple[int, int, float, int, tuple[int, ...]]] = []
        self.push(k0, start)
        # Every arrangement reached, as rows of the movable discs' centres (for connecting).
        self.rows = np.zeros((1024, 2 * self.gen.m))
        self.row_keys: list[tuple[int, ...]] = []
        self.add_row(k0, start)

    def key(self, pos: NDArray[np.float64]) -> tuple[int, ...]:
        return tuple(np.round(pos[self.mv, :2].ravel() / self.cell).astype(int).tolist())

    def offs(self, pos: NDArray[np.float64]) -> NDArray[np.bool_]:
        goals = self.inst.goals
        return ~(pos[self.mv] == goals[self.mv]).all(axis=1)

    def push(self, k: tuple[int, ...], pos: NDArray[np.float64]) -> None:
        """Queue arrangement ``pos`` by (novelty, discs off their goal, summed distance)."""
        goals = self.inst.goals
        off = int(self.offs(pos).sum())
        dist = float(np.hypot(*(pos[self.mv, :2] - goals[self.mv, :2]).T).sum()) / self.gen.scale
        heapq.heappush(self.heap, (self.novelty(pos, off), off, dist, next(self.tie), k))

    def novelty(self, pos: NDArray[np.float64], off: int) -> int:
        """0 when ``pos`` puts some disc in a cell (of ``novel`` radii) where no arrangement
        queued before with as many discs off their goal had it, else 1 (width-based search:
        docs/reach.md, section 4)."""
        cells = np.floor(pos[self.mv, :2] / self.novel).astype(int).tolist()
        w = 1
        for i, c in enumerate(cells):
            atom = (off, i, c[0], c[1])
            if atom not in self.seen:
                self.seen.add(atom)
                w = 0
        return w

    def add_row(self, k: tuple[int, ...], pos: NDArray[np.float64]) -> None:
        if len(self.row_keys) == len(self.rows):
            self.rows = np.vstack([self.rows, np.zeros_like(self.rows)])
        self.rows[len(self.row_keys)] = pos[self.mv, :2].ravel()
        self.row_keys.append(k)

    def expand(self, rng: np.random.Generator
               ) -> tuple[tuple[int, ...] | None, NDArray[np.float64] | None, bool]:
        """Pop the best arrangement and add its children: (its key, its poses, at the goal)."""
        if not self.heap:
            return None, None, False
        _, off, _, _, sk = heapq.heappop(self.heap)
        pos = self.states[sk]
        if off == 0:
            return sk, pos, True
        for k, pose in self.gen.children(pos, self.offs(pos), rng):
            child = pos.copy()
            child[k] = pose
            ck = self.key(child)
            if ck in self.parent:
                continue
            self.parent[ck] = (sk, k, (float(pose[0]), float(pose[1]), float(pose[2])))
            self.states[ck] = child
            self.push(ck, child)
            self.add_row(ck, child)
        return sk, pos, False

    def path(self, sk: tuple[int, ...]) -> list[Move]:
        """The moves from the root to ``sk``."""
        steps: list[Move] = []
        link = self.parent[sk]
        while link is not None:
            prev, k, pose = link
            steps.append((k, pose))
            link = self.parent[prev]
        steps.reverse()
        return steps

    def path_back(self, sk: tuple[int, ...]) -> list[Move]:
        """The moves from ``sk`` back to the root (each move undone, last first)."""
        steps: list[Move] = []
        link = self.parent[sk]
        while link is not None:
            prev, k, _ = link
            p = self.states[prev][k]
            steps.append((k, (float(p[0]), float(p[1]), float(p[2]))))
            link = self.parent[prev]
        return steps

    def nearest(self, pos: NDArray[np.float64], count: int) -> list[tuple[int, ...]]:
        """Keys of the ``count`` reached arrangements nearest ``pos`` (summed displacement)."""
        rows = self.rows[:len(self.row_keys)]
        d = np.abs(rows - pos[self.mv, :2].ravel()).sum(axis=1)
        if len(d) > count:
            idx = np.argpartition(d, count)[:count]
            idx = idx[np.argsort(d[idx], kind="stable")]
        else:
            idx = np.argsort(d, kind="stable")
        return [self.row_keys[int(i)] for i in idx]


def _connect(gen: _Generator, a: NDArray[np.float64], b: NDArray[np.float64]
             ) -> list[Move] | None:
    """Moves taking arrangement ``a`` to ``b``, each disc straight to its place in ``b`` as
    soon as the placement rule allows it there (None when no order works this way)."""
    pos = a.copy()
    todo = [int(k) for k in gen.mv if not (a[k] == b[k]).all()]
    out: list[Move] = []
    while todo:
        for k in todo:
            if _free_at(gen, pos, k, b[k]):
                pos[k] = b[k]
                out.append((k, (float(b[k, 0]), float(b[k, 1]), float(b[k, 2]))))
                todo.remove(k)
                break
        else:
            return None
    return out


def _free_at(gen: _Generator, pos: NDArray[np.float64], k: int, pose: NDArray[np.float64]
             ) -> bool:
    """Does the placement rule allow disc ``k`` at ``pose`` among the others at ``pos``?"""
    inst = gen.inst
    others = inst.others(k)
    need = inst.radius[k] + inst.radius[others] + inst.scene.clearance
    slack = np.hypot(pos[others, 0] - pose[0], pos[others, 1] - pose[1]) - need
    low = float(slack.min()) if len(slack) else np.inf
    if low < -1e-3 * gen.scale:
        return False
    b = gen.box[int(np.searchsorted(gen.mv, k))]
    inbox = b[0] <= pose[0] <= b[2] and b[1] <= pose[1] <= b[3]
    if low >= 1e-9 * gen.scale and inbox and not gen.regions:
        return True
    geoms = np.array([inst.footprint(int(j), pos[j]) for j in others], dtype=object)
    return bool(placeable(inst, k, pose[None, :], others, pos[others], geoms)[0])


def tight_search(inst: Instance, rng: np.random.Generator, deadline: float,
                 max_nodes: int = 20_000, corners: int = 4, novel: float = 1.0,
                 near: int = 3) -> TightResult:
    """Bidirectional width-based best-first search over arrangements with moves from the free
    regions (module docstring; docs/reach.md, section 4): a tree from the starts and one from
    the goals (the reversed scene: its moves undone are moves of this one), expanded in turn,
    novel arrangements first (:meth:`_Tree.novelty`, cells of ``novel`` radii); each expanded
    arrangement tries to reach its ``near`` nearest ones of the other tree directly
    (:func:`_connect`). Stops at ``deadline`` or after ``max_nodes`` expansions."""
    if not applicable(inst):
        return TightResult(None, 0)
    scale = float(np.min(inst.radius[inst.misplaced]))
    cell = scale / 20.0
    fwd = _Tree(inst, corners, cell, novel)
    trees = [fwd, _Tree(Instance(reversed_scene(inst.scene)), corners, cell, novel)]
    expanded = 0
    while expanded < max_nodes and (fwd.heap or trees[1].heap):
        if time.perf_counter() > deadline:  # every expansion: one takes 0.2 s at n = 40
            break
        side = expanded % 2
        tree, other = trees[side], trees[1 - side]
        expanded += 1
        sk, pos, done = tree.expand(rng)
        if sk is None or pos is None:
            continue
        if done:
            return TightResult(fwd.path(sk) if side == 0 else tree.path_back(sk), expanded)
        for ok in other.nearest(pos, near):
            b = other.states[ok]
            link = _connect(tree.gen, pos, b)
            if link is None:
                continue
            if side == 0:
                moves = fwd.path(sk) + link + other.path_back(ok)
            else:
                moves = other.path(ok) + _connect_rev(link, pos) + tree.path_back(sk)
            return TightResult(moves, expanded)
    return TightResult(None, expanded)


def _connect_rev(link: list[Move], a: NDArray[np.float64]) -> list[Move]:
    """The moves ``link`` (from ``a``, each disc moved once) undone, last first: back to ``a``."""
    return [(k, (float(a[k, 0]), float(a[k, 1]), float(a[k, 2]))) for k, _ in reversed(link)]


def rescue(inst: Instance, rng: np.random.Generator, deadline: float,
           max_objects: int = 40) -> Result | list[Move] | None:
    """What the dependency planner does when its constructions fail: first the proof of
    infeasibility (:func:`rearrange.bounds.reach.prove_infeasible`, within a quarter of the time
    left; an ``INFEASIBLE`` result naming it), then this search with four fifths of the time
    left (its moves), else None."""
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
    return tight_search(inst, rng, now + 0.8 * max(0.0, deadline - now)).moves
