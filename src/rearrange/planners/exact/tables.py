"""The exact search's precomputed tables over the candidate set: positions, approach distances,
goal-blocking bit masks, free locations, path of a move list and the action bound (|M| + |MFVS|)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rearrange.bounds.fvs import cycle_core, fvs_lower_bound
from rearrange.planners.exact.candidates import CandidateSet
from rearrange.scene import Scene

#: Largest cycle core (nodes left after removing those on no cycle) whose MFVS is enumerated.
MFVS_CORE_LIMIT = 16
#: Subsets tried per MFVS before settling for the size reached (a valid lower bound).
MFVS_SUBSET_LIMIT = 20000


def _popcount(x: int) -> int:
    return bin(x).count("1")


def mfvs_size(out: tuple[int, ...]) -> int:
    """Size of a minimum feedback vertex set of the graph with successor bit masks ``out``.

    Exact when the cycle core has at most :data:`MFVS_CORE_LIMIT` nodes and the enumeration stays
    within :data:`MFVS_SUBSET_LIMIT` subsets; otherwise a valid lower bound
    (:func:`rearrange.bounds.fvs.fvs_lower_bound`; 1 for a larger non-empty core).
    """
    everyone = (1 << len(out)) - 1
    core = cycle_core(out, everyone)
    if core.bit_count() > MFVS_CORE_LIMIT:
        return 1
    return fvs_lower_bound(out, core, MFVS_SUBSET_LIMIT)


class Tables:
    """Lookups derived once from a scene and its candidate set (docs/exact.md, "Search")."""

    def __init__(self, scene: Scene, cands: CandidateSet):
        self.cands = cands
        n = scene.n
        self.n = n
        self.xy = [p[:, :2].copy() for p in cands.poses]
        self.goal_xy = np.array([p[0, :2] for p in cands.poses]).reshape(n, 2)
        self.dgoal = [np.hypot(*(xy - xy[0]).T) for xy in self.xy]
        all_xy = np.vstack(self.xy)
        owner = np.repeat(np.arange(n), [len(p) for p in cands.poses])
        w = scene.workspace
        # Any finite cap below the true value keeps the bound admissible; this one prunes.
        big = 10.0 * math.hypot(w.width, w.height)
        self.e: list[NDArray[np.float64]] = []
        self.gblock: list[NDArray[np.int64]] = []
        self.g: list[NDArray[np.float64]] = []
        hits = cands.table.goal_hits(0)
        for k in range(n):
            d = np.hypot(self.xy[k][:, None, 0] - all_xy[None, :, 0],
                         self.xy[k][:, None, 1] - all_xy[None, :, 1])
            d[cands.blocked[k].T | (owner == k)[None, :]] = np.inf
            self.e.append(np.minimum(d.min(axis=1), big))
            # Bit i of gblock[k][l]: object k at l conflicts with object i's goal.
            lo = int(cands.offsets[k])
            gb = np.array(hits[lo:lo + len(self.xy[k])], dtype=np.int64)
            self.gblock.append(gb)
            # g[k][l]: nearest goal of another object that does not conflict with k at l (a
            # goal placed just before k is picked there cannot overlap it).
            dg = np.hypot(self.xy[k][:, None, 0] - self.goal_xy[None, :, 0],
                          self.xy[k][:, None, 1] - self.goal_xy[None, :, 1])
            bits = (gb[:, None] >> np.arange(n)[None, :]) & 1
            dg[(bits == 1) | (np.arange(n) == k)[None, :]] = np.inf
            self.g.append(np.minimum(dg.min(axis=1), big))
        self.emin = float(min((float(e.min()) for e in self.e if len(e)), default=0.0))
        self.home = None if scene.home is None else np.array([scene.home.x, scene.home.y])
        self.hg = (np.zeros(n) if self.home is None
                   else np.hypot(*(self.goal_xy - self.home).T))
        # The same tables over the global location index (offsets[k] + l), for gathers.
        self.offsets = cands.offsets[:-1]
        self.xy_flat = all_xy
        self.g_flat = np.concatenate(self.g)
        self.e_flat = np.concatenate(self.e)
        self.dgoal_flat = np.concatenate(self.dgoal)
        self.locs = list(cands.start)
        self.mfvs_cache: dict[tuple[int, ...], int] = {}

    def mfvs(self, out: tuple[int, ...]) -> int:
        """Cached :func:`mfvs_size`."""
        v = self.mfvs_cache.get(out)
        if v is None:
            v = mfvs_size(out)
            self.mfvs_cache[out] = v
        return v

    def action_bound(self, locs: list[int]) -> int:
        """``|M| + |MFVS|`` of the current dependency graph."""
        m = 0
        for i, loc in enumerate(locs):
            if loc:
                m |= 1 << i
        out = tuple(int(self.gblock[j][locs[j]]) & m if m >> j & 1 else 0 for j in range(self.n))
        return _popcount(m) + self.mfvs(out)

    def path_of(self, moves: list[tuple[int, int]]) -> float:
        """Exact tool path of a move list (contract, "Metrics")."""
        locs = list(self.cands.start)
        pos = self.home
        total = 0.0
        for k, loc in moves:
            src = self.xy[k][locs[k]]
            if pos is not None:
                total += float(np.hypot(*(src - pos)))
            pos = self.xy[k][loc]
            total += float(np.hypot(*(pos - src)))
            locs[k] = loc
        if pos is not None and self.home is not None:
            total += float(np.hypot(*(pos - self.home)))
        return total

    def free(self, k: int, locs: list[int]) -> NDArray[np.bool_]:
        """Which of ``k``'s locations are free given the others' current locations."""
        return self.cands.table.free(k, locs)
