"""The paper's "trivial solution" (section 2.2): clear every occupied goal, then place everything.

Phase 1 moves every blocker (an edge of :func:`rearrange.bounds.dependency_graph`) to its goal or
a buffer spot; phase 2 places the rest; both are ordered for travel by
:mod:`rearrange.planners.tour` under the precedences the buffer choices create. A blocker without
a spot ends with ``Status.NO_PLAN``. The choices the paper leaves open: docs/planners.md,
"clear-then-place".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rearrange.bounds import dependency_graph
from rearrange.params import check, param
from rearrange.placement import conflict_pairs, conflicts
from rearrange.planners import tour
from rearrange.planners.common import Move, failed, solved
from rearrange.planners.greedy import buffer_spot
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.stop import Stop, remaining

NAME = "clear-then-place"


@dataclass(frozen=True)
class Params:
    """Parameters of clear-then-place (paper, section 2.2; the paper gives no numbers).

    - ``samples``: candidate poses drawn per buffer-spot search.
    - ``goal_heading``: also try the goal heading at the buffer (rotating there is free).
    - ``any_heading``: when no spot is found with those headings, try random headings too.
    - ``direct``: a blocker whose goal no start footprint blocks goes straight to its goal in
      phase 1 instead of through a buffer.
    - ``goal_overlap``: allow a buffer spot on the goal of an object placed later (module
      docstring); False keeps the strict "blocks no goal" rule and fails when it cannot.
    """

    samples: int = param(256, ge=1)
    goal_heading: bool = param(True)
    any_heading: bool = param(True)
    direct: bool = param(True)
    goal_overlap: bool = param(True)

    def __post_init__(self) -> None:
        check(self)


@dataclass
class _Clearing:
    """Phase 1's place pose per blocker and the precedences, as object-index pairs, among the
    clearing moves (``first``) and among the placement moves (``second``)."""

    places: dict[int, NDArray[np.float64]] = field(default_factory=dict)
    first: list[tuple[int, int]] = field(default_factory=list)
    second: list[tuple[int, int]] = field(default_factory=list)


class _Goals:
    """Goal footprints in an STRtree: which goals does a footprint of object ``k`` cover?"""

    def __init__(self, scene: Scene):
        self.scene = scene

    def hits(self, k: int, poses: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """``(candidate, goal)`` index pairs where ``k`` at ``poses[candidate]`` conflicts with
        another object's goal footprint (placement rule, clearance included)."""
        sc = self.scene
        qi, gi = conflict_pairs(sc.bodies[k].prints(np.atleast_2d(poses)), sc.goal_prints,
                                sc.clearance)
        keep = gi != k
        return qi[keep], gi[keep]


def _clear(
    scene: Scene, rng: np.random.Generator, stop: Stop, params: Params, blockers: list[int],
    direct: set[int],
) -> _Clearing | str:
    """Phase 1's place pose per blocker with the precedences it implies, or why there is none."""
    layout = scene.layout()
    goals, starts, areas = scene.goals, scene.starts, scene.areas
    index = _Goals(scene)
    # Penalty per covered goal: larger than any detour, so a spot covering no goal always wins.
    penalty = 4.0 * math.hypot(scene.workspace.width, scene.workspace.height)
    later = nx.DiGraph()
    later.add_nodes_from(np.flatnonzero(scene.misplaced).tolist())
    out = _Clearing()
    moved: list[int] = []
    for j in sorted(blockers, key=lambda b: (-areas[b], b)):
        if remaining(stop) <= 0:
            return "time limit reached while choosing buffer spots"
        if j in direct:
            spot = goals[j].copy()
        else:
            # Goals a spot must never cover: those filled in phase 1, and those of objects that
            # must reach their goal before j does (a cycle otherwise); with the strict rule, all.
            if params.goal_overlap:
                keep_clear = (direct | nx.ancestors(later, j)) - {j}
            else:
                keep_clear = set(range(scene.n)) - {j}
            start, goal = starts[j], goals[j]

            def cost(p: NDArray[np.float64], k: int = j, s: NDArray[np.float64] = start,
                     g: NDArray[np.float64] = goal) -> NDArray[np.float64]:
                d = np.hypot(p[:, 0] - s[0], p[:, 1] - s[1]) + np.hypot(p[:, 0] - g[0],
                                                                        p[:, 1] - g[1])
                if params.goal_overlap:
                    qi, _ = index.hits(k, p)
                    d = d + penalty * np.bincount(qi, minlength=len(p))
                return d

            found = buffer_spot(
                layout, j, rng, cost=cost,
                centres=[goal[:2], start[:2], (start[:2] + goal[:2]) / 2],
                scale=scene.bodies[j].radius, samples=params.samples,
                thetas=[start[2], goal[2]] if params.goal_heading else [start[2]],
                blockers=scene.goal_prints.take(sorted(keep_clear)),
                any_heading=params.any_heading,
            )
            if found is None:
                rule = "blocks no goal" if not params.goal_overlap else "keeps the order acyclic"
                return (f"no buffer spot for object {scene.objects[j].id!r} that is free and "
                        f"{rule}")
            spot = found
            _, covered = index.hits(j, spot[None, :])
            for i in covered.tolist():
                later.add_edge(j, int(i))
                out.second.append((j, int(i)))
        if moved:
            m = np.array(moved)
            one = scene.bodies[j].prints(spot[None, :])
            hit = conflicts(one.take(np.zeros(len(m), dtype=np.intp)), scene.start_prints.take(m),
                            scene.clearance)
            out.first.extend((int(e), j) for e in m[hit])
        out.places[j] = spot
        layout.move(j, spot)
        moved.append(j)
    return out


def _order(
    scene: Scene, picks: NDArray[np.float64], drops: NDArray[np.float64], first: int,
    before: list[tuple[int, int]], time_limit: float,
) -> list[int]:
    """Travel-optimised order of the moves ``picks[m] -> drops[m]``: moves ``< first`` (phase 1)
    all come before the others (phase 2); ``before`` holds the precedences within each phase, by
    move position. See docs/planners.md, "clear-then-place"."""
    home = None if scene.home is None else (scene.home.x, scene.home.y)
    total = len(picks)
    phases = [(a, b) for a in range(first) for b in range(first, total)]
    joint = tour.Problem.from_points(picks, drops, home, home, before + phases)
    if total <= tour.EXACT_LIMIT:
        return list(tour.held_karp(joint).order)
    one = [(a, b) for a, b in before if b < first]
    two = [(a - first, b - first) for a, b in before if a >= first]
    p1 = tour.Problem.from_points(picks[:first], drops[:first], home, None, one)
    o1 = list(tour.solve(p1, time_limit=time_limit / 3).order)
    joint_at = drops[o1[-1]] if o1 else home
    p2 = tour.Problem.from_points(picks[first:], drops[first:], joint_at, home, two)
    o2 = [first + m for m in tour.solve(p2, time_limit=time_limit / 3).order]
    return list(tour.local_search(joint, o1 + o2, time_limit=time_limit / 3).order)


def plan(scene: Scene, stop: Stop, rng: np.random.Generator, params: Params) -> Result:
    """Plan ``scene`` by clearing every blocker, then placing every object.

    The choices made: docs/planners.md, "clear-then-place".

    One iteration: ``stop`` is called once before it; the time budget is also checked while
    buffer spots are chosen and bounds the order optimisation. ``info`` counts the blockers, the
    direct moves and the precedences.
    """
    if stop(math.inf):
        return failed("stopped before planning", Status.NO_PLAN, iterations=0)
    graph = dependency_graph(scene)
    blockers = sorted(j for j in graph if graph.out_degree(j) > 0)
    direct = {j for j in blockers if graph.in_degree(j) == 0} if params.direct else set()
    clearing = _clear(scene, rng, stop, params, blockers, direct)
    if isinstance(clearing, str):
        return failed(clearing, Status.NO_PLAN, iterations=1)
    places = clearing.places
    rest = [i for i in np.flatnonzero(scene.misplaced).tolist() if i not in direct]
    # The tour names moves by position: the clearing moves, then the placements.
    first_pos = {j: m for m, j in enumerate(blockers)}
    second_pos = {i: len(blockers) + m for m, i in enumerate(rest)}
    before = ([(first_pos[a], first_pos[b]) for a, b in clearing.first]
              + [(second_pos[a], second_pos[b]) for a, b in clearing.second])
    objects = blockers + rest
    starts, goals = scene.starts, scene.goals
    picks = np.array([starts[j] for j in blockers] + [places.get(i, starts[i]) for i in rest])
    drops = np.array([places[j] for j in blockers] + [goals[i] for i in rest])
    order = _order(scene, picks.reshape(-1, 3), drops.reshape(-1, 3), len(blockers), before,
                   remaining(stop))
    moves: list[Move] = [(objects[m], tuple(float(v) for v in drops[m])) for m in order]
    res = solved(scene, moves, NAME, params, iterations=1)
    res.info.update(blockers=len(blockers), direct=len(direct),
                    precedences=len(before))
    return res
