"""Schedules: moves, the stays they create, and their order constraints (docs/dependency.md).

A schedule is a list of moves ``(object index, place pose)`` executed from the start poses. Every
move ends one *stay* of its object and begins the next. Two conflicting stays of different
objects must never be on the plane together, so one ends before the other begins: with each
object's moves in sequence these constraints form a DAG, and every order respecting it is valid.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.metrics import tool_path
from rearrange.planners.dependency.instance import Instance, Move, pair_conflicts


@dataclass(frozen=True, eq=False)
class Timeline:
    """Per move ``t`` of a schedule: object, pick and place pose, and its object's neighbours.

    ``prev[t]`` is the object's previous move (-1: it is picked at its start) and ``next[t]``
    its next move (``len``: it stays for good, which is the goal).
    """

    obj: NDArray[np.intp]
    pick: NDArray[np.float64]
    place: NDArray[np.float64]
    prev: NDArray[np.intp]
    next: NDArray[np.intp]

    def __len__(self) -> int:
        return len(self.obj)


def timeline(inst: Instance, moves: Sequence[Move]) -> Timeline:
    """The :class:`Timeline` of ``moves``."""
    m = len(moves)
    obj = np.array([k for k, _ in moves], dtype=np.intp)
    place = np.array([p for _, p in moves], dtype=float).reshape(m, 3)
    pick = np.empty((m, 3))
    prev = np.full(m, -1, dtype=np.intp)
    nxt = np.full(m, m, dtype=np.intp)
    last: dict[int, int] = {}
    for t, k in enumerate(obj.tolist()):
        if k in last:
            p = last[k]
            prev[t], nxt[p] = p, t
            pick[t] = place[p]
        else:
            pick[t] = inst.starts[k]
        last[k] = t
    return Timeline(obj, pick, place, prev, nxt)


def path_length(inst: Instance, moves: Sequence[Move]) -> float:
    """Tool path of ``moves`` (contract, "Metrics"), home legs included when there is a home."""
    if not moves:
        return 0.0
    tl = timeline(inst, moves)
    loaded, empty = tool_path(tl.pick, tl.place, inst.home)
    return loaded + empty


def cost_key(inst: Instance, moves: Sequence[Move]) -> tuple[int, float]:
    """What the planner minimises, lexicographically: actions first, then tool path."""
    return (len(moves), path_length(inst, moves))


@dataclass(frozen=True, eq=False)
class Stays:
    """Every stay of a schedule: object, pose, footprint, first and last move.

    A stay begins with the move that places the object (-1 for its start) and ends with the move
    that picks it up again (the schedule's length for a stay that lasts: the goal).
    """

    obj: NDArray[np.intp]
    pose: NDArray[np.float64]
    geom: NDArray[np.object_]
    begin: NDArray[np.intp]
    end: NDArray[np.intp]


def stays(inst: Instance, moves: Sequence[Move], tl: Timeline | None = None) -> Stays:
    """The :class:`Stays` of ``moves``: start stays of moved objects, then one per move."""
    tl = timeline(inst, moves) if tl is None else tl
    m = len(tl)
    first = tl.prev < 0
    moved = tl.obj[first]
    obj = np.concatenate([moved, tl.obj])
    pose = np.vstack([inst.starts[moved].reshape(-1, 3), tl.place.reshape(-1, 3)])
    begin = np.concatenate([np.full(len(moved), -1, dtype=np.intp), np.arange(m, dtype=np.intp)])
    end = np.concatenate([np.flatnonzero(first).astype(np.intp), tl.next])
    geom = np.array([inst.scene.start_footprints[k] for k in moved.tolist()]
                    + [inst.footprint(int(k), p) for k, p in zip(tl.obj, tl.place, strict=True)],
                    dtype=object)
    return Stays(obj, pose, geom, begin, end)


def conflict_pairs(inst: Instance, st: Stays) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Pairs ``(a, b)``, ``a < b``, of stays of different objects whose footprints conflict."""
    if len(st.obj) < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    tree = shapely.STRtree(st.geom)
    c = inst.scene.clearance
    if c > 0:
        a, b = tree.query(st.geom, predicate="dwithin", distance=c)
    else:
        a, b = tree.query(st.geom, predicate="intersects")
    keep = (a < b) & (st.obj[a] != st.obj[b])
    a, b = a[keep], b[keep]
    bad = pair_conflicts(inst, st.obj[a], st.pose[a], st.geom[a], st.obj[b], st.pose[b],
                         st.geom[b])
    return a[bad], b[bad]


def constraints(inst: Instance, moves: Sequence[Move]) -> list[tuple[int, int]] | None:
    """Order constraints ``(s, t)``: move ``s`` must come before move ``t`` (module docstring).

    None when the schedule is invalid: two conflicting stays are on the plane together.
    """
    tl = timeline(inst, moves)
    st = stays(inst, moves, tl)
    a, b = conflict_pairs(inst, st)
    out = [(int(p), int(t)) for p, t in zip(tl.prev, range(len(tl)), strict=True) if p >= 0]
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        if st.end[x] <= st.begin[y]:
            out.append((int(st.end[x]), int(st.begin[y])))
        elif st.end[y] <= st.begin[x]:
            out.append((int(st.end[y]), int(st.begin[x])))
        else:
            return None
    return out
