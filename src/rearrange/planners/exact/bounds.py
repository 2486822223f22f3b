"""Admissible bounds of an exact-search state: the rest of the path by approach sums and by an
assignment relaxation of the tool's tour (docs/exact.md, "Bounds")."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rearrange.planners.exact.tables import Tables

#: Cost of an impossible pairing in the assignment bound (finite, so the solver always succeeds).
_INFEASIBLE = 1e15


class Bounded(Tables):
    """The tables plus the path bounds of the arrangement ``self.locs``."""

    def rest_bound(
        self, t: NDArray[np.float64] | None, kk: NDArray[np.intp], own: NDArray[np.bool_],
        own_l: NDArray[np.intp], extra: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """Lower bound on the rest of the path for ``q`` children of the current state.

        Child ``p`` moved object ``kk[p]`` (``-1``: none, the current state itself) to
        ``own_l[p]``, where it is still misplaced when ``own[p]``; ``t[p]`` is the tool position
        (None: unknown, before the first action without a home) and ``extra[p] >= 0`` the actions
        left beyond one per misplaced object; at least one action is left. The bound is loaded
        (direct carries) + approach segments + the return home.

        Approach segments, one per action: the first from the tool; a first pick of misplaced
        ``i`` later follows a placement that did not overlap ``i``, at a goal (>= ``g``) or, for at
        most ``extra`` of them, a buffer (>= ``e``); any other pick follows a placement (>=
        ``emin``). Of two such sums (``g`` with the ``extra`` largest savings ``g - e`` given
        back, and ``e`` alone) the larger is kept; both are valid.
        """
        q = len(kk)
        locs = self.locs
        m = [i for i in range(self.n) if locs[i]]
        atg = [i for i in range(self.n) if not locs[i]]
        rows = np.array([self.offsets[i] + locs[i] for i in m], dtype=np.intp)
        cur = self.xy_flat[rows].reshape(-1, 2)
        g, e, dg = self.g_flat[rows], self.e_flat[rows], self.dgoal_flat[rows]
        # Column j of the parent's misplaced objects is not an "other" of the child that moved it.
        keep = np.array(m, dtype=np.intp)[None, :] != kk[:, None]
        at = self.offsets[np.maximum(kk, 0)] + own_l
        own_g = np.where(own, self.g_flat[at], 0.0)
        own_e = np.where(own, self.e_flat[at], 0.0)
        loaded = (dg * keep).sum(axis=1) + np.where(own, self.dgoal_flat[at], 0.0)
        gains = np.column_stack([(g - e) * keep, own_g - own_e])
        gains = -np.sort(-gains, axis=1)
        cum = np.column_stack([np.zeros(q), np.cumsum(gains, axis=1)])
        given_back = cum[np.arange(q), np.minimum(extra, gains.shape[1])]
        if t is None:
            # Only the state itself (nothing moved yet): the best first pick is free.
            c_new = np.full(q, -float(g.max()) if len(g) else np.inf)
            c_old = np.full(q, -float(e.max()) if len(e) else np.inf)
        elif m:
            dt = np.hypot(t[:, None, 0] - cur[None, :, 0], t[:, None, 1] - cur[None, :, 1])
            c_new = np.where(keep, dt - g[None, :], np.inf).min(axis=1)
            c_old = np.where(keep, dt - e[None, :], np.inf).min(axis=1)
        else:
            c_new = c_old = np.full(q, np.inf)
        if atg:
            if t is None:
                first = np.zeros(q)
            else:
                gxy = self.goal_xy[atg]
                d = np.hypot(t[:, None, 0] - gxy[None, :, 0], t[:, None, 1] - gxy[None, :, 1])
                # The object just moved is not picked again at once.
                first = np.where(np.array(atg)[None, :] != kk[:, None], d, np.inf).min(axis=1)
            c_new = np.where(extra > 0, np.minimum(c_new, first - self.emin), c_new)
            c_old = np.where(extra > 0, np.minimum(c_old, first - self.emin), c_old)
        approach = np.maximum((g * keep).sum(axis=1) + own_g - given_back + c_new,
                              (e * keep).sum(axis=1) + own_e + c_old) + extra * self.emin
        home = np.zeros(q)
        if self.home is not None:
            # The last action puts some object at its goal: one moved once (misplaced) when
            # there is no extra action, any object otherwise.
            hm = (np.where(keep, self.hg[m][None, :], np.inf).min(axis=1) if m
                  else np.full(q, np.inf))
            hm = np.where(own, np.minimum(hm, self.hg[np.maximum(kk, 0)]), hm)
            home = np.where(extra > 0, float(self.hg.min()), hm)
        out: NDArray[np.float64] = loaded + approach + home
        return out

    def assignment_bound(self, last: int, r: int) -> float:
        """Lower bound on the rest of the path (``r >= 1`` actions left) by an assignment.

        Every approach segment joins a *source* (the tool, the final goal placement of a
        misplaced object, or one of the ``extra`` other placements) to a *sink* (the first pick
        of a misplaced object, one of the ``extra`` other picks, or the end), each used once: a
        relaxation of the tool's tour (an asymmetric TSP path) that a linear assignment solves.
        A goal placement of ``j`` cannot precede the first pick of ``i`` when ``j``'s goal
        conflicts with ``i``'s current footprint, nor can it precede ``i == j``; other segments
        are bounded below by ``e``, ``emin`` and the goals' distances home. The loaded carries
        (direct distances) are added.
        """
        from scipy.optimize import linear_sum_assignment

        locs = self.locs
        m = [i for i in range(self.n) if locs[i]]
        extra = r - len(m)
        if extra < 0:
            return math.inf
        a = len(m)
        size = r + 1
        cost = np.full((size, size), _INFEASIBLE)
        cur = np.array([self.xy[i][locs[i]] for i in m]).reshape(-1, 2)
        gm = self.goal_xy[m]
        tool = self.xy[last][locs[last]] if last >= 0 else self.home
        atg = [g for g in range(self.n) if not locs[g] and g != last]
        picks, others, end = slice(0, a), slice(a, a + extra), a + extra
        # Row 0: the tool. The object just placed is not picked again at once.
        if tool is None:
            cost[0, picks] = 0.0
            if atg:
                cost[0, others] = 0.0
        else:
            cost[0, picks] = np.hypot(*(cur - tool).T)
            if atg:
                cost[0, others] = float(np.min(np.hypot(*(self.goal_xy[atg] - tool).T)))
        if last >= 0 and locs[last]:
            cost[0, m.index(last)] = _INFEASIBLE
        # Rows 1..a: the final goal placements of the misplaced objects.
        d = np.hypot(gm[:, None, 0] - cur[None, :, 0], gm[:, None, 1] - cur[None, :, 1])
        blocked = np.array([[(int(self.gblock[i][locs[i]]) >> j) & 1 for i in m] for j in m],
                           dtype=bool).reshape(a, a)
        d[blocked | np.eye(a, dtype=bool)] = _INFEASIBLE
        cost[1:a + 1, picks] = d
        cost[1:a + 1, others] = np.array([self.e[j][0] for j in m])[:, None]
        cost[1:a + 1, end] = self.hg[m] if self.home is not None else 0.0
        # Rows a+1..: the other placements.
        if extra:
            cost[a + 1:, picks] = np.array([self.e[i][locs[i]] for i in m])[None, :]
            cost[a + 1:, others] = self.emin
            cost[a + 1:, end] = float(self.hg.min()) if self.home is not None else 0.0
        rows, cols = linear_sum_assignment(cost)
        total = float(cost[rows, cols].sum())
        if total >= _INFEASIBLE:
            return math.inf
        return total + sum(float(self.dgoal[i][locs[i]]) for i in m)

    def path_bound(self, locs: list[int], r: int) -> float:
        """Lower bound on the path from arrangement ``locs`` (tool at home) with ``r`` actions."""
        self.locs = list(locs)
        m = [i for i in range(self.n) if locs[i]]
        if r < len(m):
            return math.inf
        if r == 0:
            return 0.0
        t = None if self.home is None else self.home[None, :]
        none = np.zeros(1, dtype=np.intp)
        cheap = float(self.rest_bound(t, none - 1, np.zeros(1, dtype=bool), none,
                                      np.array([r - len(m)]))[0])
        return max(cheap, self.assignment_bound(-1, r))
