"""The exact search: a constructive dive, a complete best-first probe, and iterative deepening on
the number of actions with a depth-first branch and bound on the path (docs/exact.md, "Search")."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rearrange.planners.candidates import State, best_first
from rearrange.planners.exact.bounds import Bounded
from rearrange.planners.exact.candidates import CandidateSet
from rearrange.planners.exact.tables import _popcount
from rearrange.scene import Scene
from rearrange.stop import Stop

#: Path comparisons are made with this slack so that round-off never decides optimality.
EPS = 1e-9


class _Stopped(Exception):
    """The stop criterion fired; ``bound`` is the proven path bound of the depth being searched."""

    def __init__(self, bound: float):
        super().__init__()
        self.bound = bound


class Search(Bounded):
    """The state, precomputed tables and incumbent of one exact search."""

    def __init__(self, scene: Scene, cands: CandidateSet, stop: Stop):
        super().__init__(scene, cands)
        self.stop = stop
        self.moves: list[tuple[int, int]] = []
        self.seen: dict[tuple[tuple[int, ...], int], list[list[Any]]] = {}
        self.dead: dict[tuple[tuple[int, ...], int], int] = {}
        self.open_prunes = 0
        self.pending: list[float] = []
        self.depth = 0
        self.expansions = 0
        self.best_moves: list[tuple[int, int]] | None = None
        self.best_actions = math.inf
        self.best_cost = math.inf
        self.stats: list[dict[str, float]] = []
        self.t0 = time.perf_counter()

    # ---- incumbent --------------------------------------------------------------------------
    def offer(self, moves: list[tuple[int, int]], path: float) -> None:
        """Keep ``moves`` when lexicographically better than the incumbent."""
        a = len(moves)
        if a < self.best_actions or (a == self.best_actions and path < self.best_cost - EPS):
            self.best_moves = list(moves)
            self.best_actions = a
            self.best_cost = path
            self.stats.append({"iteration": float(self.expansions), "best": path,
                               "actions": float(a), "depth": float(self.depth),
                               "time": time.perf_counter() - self.t0})

    def dive(self) -> None:
        """A constructive incumbent (the paper's greedy rules, section 3, over the candidates).

        Put the misplaced object whose goal is free and nearest (tool to pick, plus the carry)
        at its goal; else move a blocking object to a free candidate, choosing the move that
        leaves the fewest unfilled goals blocked, then the one that clears the most, then the
        shortest detour; an arrangement met before is never entered again (so blockers cannot
        swap spots for ever). Gives up after ``4 n + 4`` actions or when no blocker can move.
        """
        locs = list(self.cands.start)
        moves: list[tuple[int, int]] = []
        last = -1
        visited = {tuple(locs)}
        for _ in range(4 * self.n + 4):
            m = 0
            for i, loc in enumerate(locs):
                if loc:
                    m |= 1 << i
            if m == 0:
                self.offer(moves, self.path_of(moves))
                return
            tool = self.xy[last][locs[last]] if last >= 0 else self.home
            direct = [i for i in range(self.n)
                      if locs[i] and i != last and self.free(i, locs)[0]]
            if direct:
                reach = [float(self.dgoal[i][locs[i]]) + (
                    float(np.hypot(*(self.xy[i][locs[i]] - tool))) if tool is not None else 0.0)
                    for i in direct]
                k = direct[int(np.argmin(reach))]
                moves.append((k, 0))
                locs[k] = 0
                visited.add(tuple(locs))
                last = k
                continue
            best: tuple[tuple[int, int, float], int, int] | None = None
            for j in range(self.n):
                blocking = _popcount(int(self.gblock[j][locs[j]]) & m)
                if j == last or blocking == 0:
                    continue
                ok = self.free(j, locs)
                ok[0] = False
                ok[locs[j]] = False
                ls = np.array([loc for loc in np.flatnonzero(ok)
                               if (*locs[:j], loc, *locs[j + 1:]) not in visited], dtype=np.intp)
                if len(ls) == 0:
                    continue
                left = np.array([_popcount(int(v) & m) for v in self.gblock[j][ls]])
                detour = (np.hypot(*(self.xy[j][ls] - self.xy[j][locs[j]]).T)
                          + self.dgoal[j][ls])
                c = int(np.lexsort((detour, left))[0])
                score = (int(left[c]), -blocking, float(detour[c]))
                if best is None or score < best[0]:
                    best = (score, j, int(ls[c]))
            if best is None:
                return
            _, j, loc = best
            moves.append((j, loc))
            locs[j] = loc
            visited.add(tuple(locs))
            last = j

    # ---- depth-first branch and bound -------------------------------------------------------
    def children(
        self, last: int, g_p: float, r: int
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """All moves within the action budget ``r``: objects, locations, bounds ``f``, paths."""
        n, locs = self.n, self.locs
        m_list = [i for i in range(n) if locs[i]]
        m_mask = 0
        for i in m_list:
            m_mask |= 1 << i
        out_raw = [int(self.gblock[j][locs[j]]) for j in range(n)]
        rp = r - 1
        ks, ls_all = [], []
        for k in range(n):
            if k == last:
                continue
            free = self.free(k, locs)
            free[locs[k]] = False
            ls = np.flatnonzero(free)
            if len(ls) == 0:
                continue
            base = m_mask & ~(1 << k)
            # Action bound per distinct (goal?, unfilled goals blocked at the new pose) group;
            # only the blocked goals of objects still misplaced matter.
            h = np.empty(len(ls), dtype=np.int64)
            keys = np.where(ls == 0, -1, self.gblock[k][ls] & base)
            for key in np.unique(keys).tolist():
                mask = base if key == -1 else base | (1 << k)
                out = [out_raw[j] & mask if mask >> j & 1 else 0 for j in range(n)]
                out[k] = 0 if key == -1 else key
                h[keys == key] = _popcount(mask) + self.mfvs(tuple(out))
            ls = ls[h <= rp]
            if len(ls):
                ks.append(np.full(len(ls), k, dtype=np.intp))
                ls_all.append(ls)
        if not ks:
            empty_i = np.zeros(0, dtype=np.intp)
            empty_f = np.zeros(0)
            return empty_i, empty_i, empty_f, empty_f
        kk, ll = np.concatenate(ks), np.concatenate(ls_all)
        t = self.xy_flat[self.offsets[kk] + ll]
        src = self.xy_flat[self.offsets[kk] + np.array(locs, dtype=np.intp)[kk]]
        gp = g_p + np.hypot(*(t - src).T)
        tool = self.xy[last][locs[last]] if last >= 0 else self.home
        if tool is not None:
            gp = gp + np.hypot(*(src - tool).T)
        if rp == 0:
            rest = np.hypot(*(t - self.home).T) if self.home is not None else np.zeros(len(kk))
        else:
            own = ll != 0
            in_m = np.array([bool(locs[i]) for i in range(n)])[kk]
            extra = rp - (len(m_list) - in_m.astype(np.int64)) - own.astype(np.int64)
            rest = self.rest_bound(t, kk, own, ll, extra)
        f = gp + rest
        ok = np.isfinite(f)
        return kk[ok], ll[ok], f[ok], gp[ok]

    def expand(self, last: int, g_a: int, g_p: float, f: float) -> None:
        """Depth-first branch and bound below the current state (``self.locs``).

        Two tables prune revisits. ``seen`` (per depth) drops a state reached with no fewer
        actions and no less path than before. ``dead`` (kept across depths) records the largest
        budget a state was proven unable to finish in; it is only written when no plan of the
        current depth exists yet (so no subtree was cut by the path bound) and no revisit inside
        the subtree was dropped in favour of a state still being explored (whose verdict is not
        in yet).
        """
        self.expansions += 1
        if self.stop(self.best_cost):
            raise _Stopped(min([f, *self.pending]))
        key = (tuple(self.locs), last)
        budget = self.depth - g_a
        if self.dead.get(key, -1) >= budget:
            return
        entries = self.seen.get(key)
        if entries is None:
            entries = []
            self.seen[key] = entries
        for ga, gp, still_open in entries:
            if ga <= g_a and gp <= g_p + EPS:
                self.open_prunes += still_open
                return
        entries[:] = [e for e in entries if not (g_a <= e[0] and g_p <= e[1])]
        entry: list[Any] = [g_a, g_p, True]
        entries.append(entry)
        prunes = self.open_prunes
        try:
            self._branch(last, g_a, g_p, f)
        finally:
            entry[2] = False
        if self.best_actions > self.depth and self.open_prunes == prunes:
            self.dead[key] = budget

    def _branch(self, last: int, g_a: int, g_p: float, f: float) -> None:
        """The goal test, the assignment bound and the children of the current state."""
        if not any(self.locs):
            tool = self.xy[last][self.locs[last]] if last >= 0 else None
            back = (float(np.hypot(*(tool - self.home)))
                    if tool is not None and self.home is not None else 0.0)
            self.offer(self.moves, g_p + back)
            return
        r = self.depth - g_a
        f = max(f, g_p + self.assignment_bound(last, r))
        if self.best_actions == self.depth and f >= self.best_cost - EPS:
            return
        ks, ls, fs, gps = self.children(last, g_p, r)
        order = np.lexsort((ls, ks, fs))
        self.pending.append(math.inf)
        try:
            for pos, c in enumerate(order):
                if self.best_actions == self.depth and fs[c] >= self.best_cost - EPS:
                    break
                self.pending[-1] = float(fs[order[pos + 1]]) if pos + 1 < len(order) else math.inf
                k, loc = int(ks[c]), int(ls[c])
                old = self.locs[k]
                self.locs[k] = loc
                self.moves.append((k, loc))
                try:
                    self.expand(k, g_a + 1, float(gps[c]), float(fs[c]))
                finally:
                    self.locs[k] = old
                    self.moves.pop()
        finally:
            self.pending.pop()

    def search(self, depth: int) -> None:
        """One depth of the iterative deepening, from the start arrangement."""
        self.depth = depth
        self.seen = {}
        start = list(self.cands.start)
        self.locs = start
        self.expand(-1, 0, 0.0, self.path_bound(start, depth))

    def probe(self) -> bool:
        """Greedy best-first search (:func:`~rearrange.planners.candidates.best_first`) for any
        plan at all, lowest action bound first; used when the dive fails.

        Complete over the candidate set: True when every reachable arrangement was expanded and
        none has every object at its goal (proven infeasible over the candidates), False once it
        has found a plan (the incumbent). Calls ``stop`` once per expansion.
        """

        def rate(state: State) -> Callable[[int, int, State], float]:
            return lambda u, loc, child: self.action_bound(list(child))

        def halt(expanded: int, stored: int) -> bool:
            self.expansions += 1
            return self.stop(self.best_cost)

        found = best_first(self.cands.table, tuple(self.cands.start), (0,) * self.n, rate, halt)
        if found.moves is not None:
            self.offer(found.moves, self.path_of(found.moves))
            return False
        if not found.exhausted:
            raise _Stopped(math.inf)
        return True
