"""Construction of the dependency planner: a walk over ready moves with lazy, FVS-aware buffers.

The walk executes the scene from its start poses, keeping the current dependency graph and a plan
(a feedback vertex set: the objects it means to park). Each step makes the cheapest of the free
goal moves and the planned buffer moves (with a laziness surcharge: TRLB's running buffers); a
buffer pose is allocated at the move, sampled around the detour and *strict* (adding no cycle)
where possible; when nothing can move it re-plans (another object of a cycle, or a pose that costs
a second visit). :func:`construct` runs one walk, :func:`beam` several. docs/dependency.md,
section 2, has the details and the argument that strict walks reach the action bound.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rearrange.bounds.fvs import fvs_bits, large_core_fvs
from rearrange.params import check, param
from rearrange.planners.dependency.instance import (
    GRID_FROM,
    Instance,
    Move,
    cell_pairs,
    deep_limit,
    pair_conflicts,
    placeable,
)
from rearrange.planners.dependency.operators import sample_around

START, BUFFER, GOAL = 0, 1, 2
#: A planned buffer move whose allocation failed is tried again after this many moves.
RETRY_AFTER = 3
#: Sizes of the candidate batches of one allocation, in ``samples``: the larger ones are drawn
#: only when the smaller found no free pose (free space can be a few per mille of the plane).
SAMPLE_FACTORS = (1, 4, 16)
#: Acyclicity checks per exact FVS in the walk (it computes many; beyond, greedy).
WALK_FVS_CHECKS = 300
#: Most alternative objects a re-plan evaluates (closest to the tool first).
FALLBACK_CANDIDATES = 12
#: Scenes of more objects than this sample more buffer candidates per allocation
#: (:func:`sample_scale`); smaller scenes sample ``BuildParams.samples`` as they always did.
LARGE_SCENE = 256
#: Most times ``BuildParams.samples`` a large scene's allocations draw.
MAX_SAMPLE_SCALE = 32


def sample_scale(n: int) -> int:
    """How many times ``BuildParams.samples`` the walk's allocations draw in a scene of ``n``
    objects: 1 up to :data:`LARGE_SCENE`, then ``n / 32`` up to :data:`MAX_SAMPLE_SCALE`. In a
    plane hundreds of objects wide the uniform candidates are spread thin and the few free,
    goal-free spots are missed: rectangles at density 0.4, n = 1000, walk to 1212-1225 actions
    with the plain count and to 1110 (one buffer visit per FVS object) with 32 times it, in
    less time (fewer re-plans); docs/speed.md, "Large scenes"."""
    return 1 if n <= LARGE_SCENE else max(1, min(MAX_SAMPLE_SCALE, n // 32))


@dataclass(frozen=True)
class BuildParams:
    """Knobs of one construction.

    - ``lazy``: surcharge of a buffer move, in mean start-goal distances.
    - ``goal_penalty``: cost of a buffer pose per unfilled goal it covers, in object diameters
      (each delays that goal until the object leaves again).
    - ``samples``: candidate buffer poses per allocation (:data:`SAMPLE_FACTORS` times more
      when none is free).
    - ``noise``: every score is multiplied by ``1 + noise * U(0, 1)`` (0: deterministic greedy).
    """

    lazy: float = param(0.5, ge=0)
    goal_penalty: float = param(1.0, ge=0)
    samples: int = param(160, ge=1)
    noise: float = param(0.0, ge=0)

    def __post_init__(self) -> None:
        check(self)


class _Goals:
    """Goal footprints: which goals does a footprint conflict with."""

    def __init__(self, inst: Instance):
        self.inst = inst
        self.geoms = inst.scene.goal_footprints
        self.clearance = inst.scene.clearance

    def hits(self, k: int, poses: NDArray[np.float64],
             geoms: NDArray[np.object_] | None = None) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Pairs ``(input index, goal index)`` where object ``k`` at ``poses`` (footprints
        ``geoms``, built here where a test needs them when None) conflicts with another
        object's goal (:func:`pair_conflicts`: it never misses a conflict, so a goal it calls
        free is free).

        The pairs are found by centre distance, not by a tree of the goal footprints: with a
        few dozen goals one distance matrix is cheaper than a tree query, and every pair the
        tree would drop (footprints apart) is one :func:`pair_conflicts` calls free anyway.
        """
        inst = self.inst
        if len(poses) == 0:
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
        goals = inst.goals
        # Squared centre distances, with margins far above their rounding error: "near" keeps
        # a few more pairs than the distances would, "deep" a few fewer; the pairs in between
        # get the exact test, so the answer is that of the distances.
        if len(goals) >= GRID_FROM:
            # Many goals: only the pairs in neighbouring cells of a grid as wide as the longest
            # reach are measured (the same arithmetic), in the dense matrix's order.
            top = float(inst.radius[k] + inst.radius.max() + self.clearance)
            q, g = cell_pairs(poses[:, 0], poses[:, 1], goals[:, 0], goals[:, 1],
                              top * (1.0 + 1e-6) + 1e-9)
            dx = poses[q, 0] - goals[g, 0]
            dy = poses[q, 1] - goals[g, 1]
            d2p = dx * dx
            d2p += dy * dy
            reach = inst.radius[k] + inst.radius[g] + self.clearance
            near = (d2p < reach * reach * (1.0 + 1e-9)) & (g != k)
            q, g, d2p = q[near], g[near], d2p[near]
            order = np.lexsort((g, q))
            q, g, d2p = q[order], g[order], d2p[order]
        else:
            dx = poses[:, None, 0] - goals[None, :, 0]
            dy = poses[:, None, 1] - goals[None, :, 1]
            d2 = dx * dx
            d2 += dy * dy
            reach = inst.radius[k] + inst.radius + self.clearance
            near = d2 < reach * reach * (1.0 + 1e-9)
            near[:, k] = False
            q, g = np.nonzero(near)
            d2p = d2[q, g]
        lim = deep_limit(inst, k, g)
        deep = d2p < np.where(lim > 0, lim * lim * (1.0 - 1e-9), -np.inf)
        test = np.flatnonzero(~deep)
        if len(test):
            qt, gt = q[test], g[test]
            if geoms is None:
                rows, inv = np.unique(qt, return_inverse=True)
                fp = inst.scene.bodies[k].footprints(poses[rows])[inv]
            else:
                fp = geoms[qt]
            deep[test] = pair_conflicts(inst, np.full(len(qt), k, dtype=np.intp), poses[qt], fp,
                                        gt, goals[gt], self.geoms[gt])
        return q[deep], g[deep]


@dataclass(frozen=True)
class Spot:
    """A buffer pose for one object: pose, covered unfilled goals, detour cost, strictness."""

    pose: NDArray[np.float64]
    covered: tuple[int, ...]
    cost: float
    strict: bool


#: A re-planning move: ``(key, object, spot, plan after)``, key ``(extra actions, detour, index)``.
Option = tuple[tuple[float, float, int], int, Spot, set[int]]


def small_fvs(g: nx.DiGraph, without: Collection[int] = (),
              edges_of: Mapping[int, Iterable[int]] | None = None) -> frozenset[int]:
    """A small feedback vertex set of ``g``: minimum when cheap (:func:`fvs_bits`).

    ``without``: nodes left out (as if ``g`` were the subgraph of the others); ``edges_of``:
    nodes whose out-edges are replaced by edges to the given nodes of ``g``. Both avoid
    building a modified graph for the walk's many "what if" questions.
    """
    drop = set(without)
    nodes = sorted(v for v in g if v not in drop)
    pos = {v: i for i, v in enumerate(nodes)}
    succ = g.succ
    repl = edges_of or {}
    if len(nodes) > WALK_FVS_CHECKS:
        # Large graphs (scenes of hundreds of objects) usually go greedy at once: the same set
        # from successor lists, without the bit sets' O(nodes) big-integer work per step.
        lists = [[pos[w] for w in (repl[v] if v in repl else succ[v]) if w in pos]
                 for v in nodes]
        chosen = large_core_fvs(lists, WALK_FVS_CHECKS)
        if chosen is not None:
            return frozenset(nodes[i] for i in chosen)
    out = [sum(1 << pos[w] for w in (repl[v] if v in repl else succ[v]) if w in pos)
           for v in nodes]
    bits = fvs_bits(out, (1 << len(nodes)) - 1, budget=WALK_FVS_CHECKS)
    return frozenset(nodes[i] for i in range(len(nodes)) if bits >> i & 1)


def upstream(g: nx.DiGraph, a: int, parked: set[int]) -> set[int]:
    """Objects with a path to ``a`` in ``g`` that avoids ``parked`` (objects that will be moved
    to a buffer first: their edges go with them)."""
    seen: set[int] = set()
    stack = [a]
    while stack:
        v = stack.pop()
        for u in g.predecessors(v):
            if u in seen or u in parked or u == a:
                continue
            seen.add(u)
            stack.append(u)
    return seen


class Walk:
    """The state of one construction (see the module docstring)."""

    def __init__(self, inst: Instance, plan: Iterable[int], params: BuildParams,
                 rng: np.random.Generator):
        self.inst = inst
        self.params = params
        self.rng = rng
        #: Candidates per allocation (:func:`sample_scale` times ``params.samples``).
        self.samples = params.samples * sample_scale(inst.n)
        sc = inst.scene
        self.goals = _Goals(inst)
        n = sc.n
        self.poses = sc.starts.copy()
        self.geoms = sc.start_footprints.copy()
        self.loc = np.full(n, GOAL, dtype=np.int8)
        self.loc[inst.misplaced] = START
        self.plan = {int(k) for k in plan if self.loc[k] != GOAL}
        self.blockers: list[set[int]] = [set() for _ in range(n)]
        self.covers: list[set[int]] = [set() for _ in range(n)]
        for j, i in inst.graph.edges:
            self.blockers[i].add(int(j))
            self.covers[j].add(int(i))
        self._movable = set(inst.misplaced.tolist())
        self._ready_all()
        self.tool = None if inst.home is None else np.array(inst.home, dtype=float)
        self.moves: list[Move] = []
        self.path = 0.0
        self.failed_at: dict[int, int] = {}
        # Re-planning stops evaluating options past this moment (set by the caller).
        self.deadline = math.inf
        carry = np.hypot(*(inst.goals[:, :2] - inst.starts[:, :2]).T)
        unit = float(carry[inst.misplaced].mean()) if len(inst.misplaced) else 1.0
        self.unit = max(unit, 1e-9)

    def resume(self, moves: list[Move]) -> None:
        """Continue from the state after ``moves`` (a valid prefix of a plan, made from the
        start poses): poses, tool and covered goals follow them; the plan becomes a small FVS
        of the graph there. The walk's own moves start with ``moves``."""
        inst = self.inst
        for k, pose in moves:
            self.poses[k] = pose
            self.loc[k] = GOAL if inst.is_goal(k, pose) else BUFFER
            self.geoms[k] = inst.footprint(k, pose)
            self.tool = np.array(pose[:2], dtype=float)
        self.blockers = [set() for _ in range(inst.n)]
        self.covers = [set() for _ in range(inst.n)]
        moved = np.flatnonzero(self.loc == BUFFER)
        for k in moved.tolist():
            _, g = self.goals.hits(k, self.poses[k:k + 1], self.geoms[k:k + 1])
            self.covers[k] = {int(i) for i in g if self.loc[i] != GOAL}
        for k in np.flatnonzero(self.loc == START).tolist():
            self.covers[k] = {int(i) for i in self.inst.graph.successors(k) if self.loc[i] != GOAL}
        for k, cov in enumerate(self.covers):
            for i in cov:
                self.blockers[i].add(k)
        self.moves = list(moves)
        self._ready_all()
        self.plan = set(small_fvs(self.graph()))

    # ---- bookkeeping -----------------------------------------------------------------------
    def _ready_all(self) -> None:
        """``ready``: the misplaced objects not at their goal whose goal nothing blocks."""
        self.ready = {i for i in self._movable if self.loc[i] != GOAL and not self.blockers[i]}

    def _refresh(self, i: int) -> None:
        if i in self._movable and self.loc[i] != GOAL and not self.blockers[i]:
            self.ready.add(i)
        else:
            self.ready.discard(i)

    def _dist(self, k: int) -> float:
        if self.tool is None:
            return 0.0
        p = self.poses[k]
        return float(math.hypot(p[0] - self.tool[0], p[1] - self.tool[1]))

    def _noisy(self, score: float) -> float:
        if self.params.noise <= 0:
            return score
        return score * (1.0 + self.params.noise * float(self.rng.random()))

    def _put(self, k: int, place: NDArray[np.float64], covered: Iterable[int]) -> None:
        for i in self.covers[k]:
            self.blockers[i].discard(k)
            self._refresh(i)
        self.covers[k] = set(covered)
        for i in self.covers[k]:
            self.blockers[i].add(k)
            self.ready.discard(i)
        self._refresh(k)
        pose = (float(place[0]), float(place[1]), float(place[2]))
        self.path += self._dist(k) + math.hypot(pose[0] - self.poses[k, 0],
                                                 pose[1] - self.poses[k, 1])
        self.moves.append((k, pose))
        self.poses[k] = pose
        self.geoms[k] = self.inst.footprint(k, pose)
        self.tool = np.array(pose[:2])

    def goal_move(self, i: int) -> None:
        """Place ``i`` at its goal (its goal must be free)."""
        self.loc[i] = GOAL
        self.plan.discard(i)
        self._put(i, self.inst.goals[i], ())

    def buffer_move(self, j: int, spot: Spot) -> None:
        """Park ``j`` at ``spot``."""
        self.loc[j] = BUFFER
        self._put(j, spot.pose, spot.covered)

    def done(self) -> bool:
        """Is every object at its goal?"""
        return bool(np.all(self.loc == GOAL))

    def graph(self) -> nx.DiGraph:
        """The current dependency graph over the objects not at their goal."""
        g = nx.DiGraph()
        open_ = [int(k) for k in np.flatnonzero(self.loc != GOAL)]
        g.add_nodes_from(open_)
        g.add_edges_from((k, i) for k in open_ for i in self.covers[k])
        return g

    # ---- buffer poses ------------------------------------------------------------------------
    def allocate(self, j: int, up: set[int] | Callable[[], set[int]], many: int = 1,
                 factors: tuple[int, ...] = SAMPLE_FACTORS) -> list[Spot]:
        """The best buffer poses for ``j`` now (up to ``many``, covering different sets of
        goals), best first; empty when no sampled pose is free.

        Cost of a pose ``x``: ``|here - x| + |x - goal| + |x - next pick|`` (the next pick is
        the nearest object this move frees) plus ``goal_penalty`` diameters per covered goal.
        A pose covering no goal of ``up`` is strict and preferred; otherwise the pose covering
        fewest of them is returned. Poses that still cover every goal ``j`` covers now are
        never returned: they break no cycle. ``up`` may be a function giving the set, called
        only when some pose qualifies (it draws nothing from the generator).
        """
        inst, p = self.inst, self.params
        here = self.poses[j]
        goal = inst.goals[j]
        freed = [i for i in self.covers[j] if self.blockers[i] == {j}]
        pts = [here[:2], goal[:2]]
        if freed:
            d = [math.hypot(*(self.poses[i, :2] - here[:2])) for i in freed]
            pts.append(self.poses[freed[int(np.argmin(d))], :2])
        pts_a = np.array(pts, dtype=float)
        attract = np.vstack([pts_a, (here[:2] + goal[:2]) / 2])
        bounds = inst.buffer_box
        radius = float(inst.radius[j])
        upw: NDArray[np.float64] | None = None
        cur = np.zeros(inst.n)
        cur[list(self.covers[j])] = 1.0
        others = inst.others(j)
        o_poses, o_geoms = self.poses[others], self.geoms[others]
        for factor in factors:
            thetas = inst.buffer_thetas(j)
            if factor > 1 and not inst.round_shape[j]:
                # Free space is scarce: any heading may be the one that fits.
                thetas = [*thetas, *self.rng.uniform(0.0, 360.0, size=4).tolist()]
            cand = sample_around(self.rng, attract, radius, thetas,
                                 max(1, factor * self.samples // 16), bounds,
                                 uniform=factor * self.samples // 4)
            usable = inst.usable_buffer(j, cand)
            if not usable.all():
                cand = cand[usable]
            cand = cand[placeable(inst, j, cand, others, o_poses, o_geoms)]
            if not len(cand):
                continue
            q, g = self.goals.hits(j, cand)
            open_goal = self.loc[g] != GOAL
            q, g = q[open_goal], g[open_goal]
            cost = np.hypot(cand[:, None, 0] - pts_a[None, :, 0],
                            cand[:, None, 1] - pts_a[None, :, 1]).sum(axis=1)
            cost += p.goal_penalty * 2 * radius * np.bincount(q, minlength=len(cand))
            if self.covers[j]:
                # A pose that keeps every goal the object covers now breaks no cycle.
                kept = np.bincount(q, weights=cur[g], minlength=len(cand))
                cost[kept >= len(self.covers[j])] = np.inf
                if np.isinf(cost).all():
                    continue
            if upw is None:
                upw = np.zeros(inst.n)
                upw[list(up() if callable(up) else up)] = 1.0
            bad = np.bincount(q, weights=upw[g], minlength=len(cand))
            out: list[Spot] = []
            seen: set[tuple[int, ...]] = set()
            for b in np.lexsort((cost, bad)).tolist():
                if not math.isfinite(cost[b]) or len(out) >= many:
                    break
                covered = tuple(sorted(int(i) for i in g[q == b]))
                if covered in seen:
                    continue
                seen.add(covered)
                out.append(Spot(cand[b], covered, float(cost[b]), bool(bad[b] == 0)))
            if out:
                return out
        return []

    # ---- the walk ------------------------------------------------------------------------------
    def copy(self) -> Walk:
        """An independent copy of the state (sharing the scene data and the generator)."""
        new = Walk.__new__(Walk)
        new.__dict__.update(self.__dict__)
        new.poses = self.poses.copy()
        new.geoms = self.geoms.copy()
        new.loc = self.loc.copy()
        new.plan = set(self.plan)
        new.blockers = [set(b) for b in self.blockers]
        new.ready = set(self.ready)
        new.covers = [set(c) for c in self.covers]
        new.tool = None if self.tool is None else self.tool.copy()
        new.moves = list(self.moves)
        new.failed_at = dict(self.failed_at)
        return new

    def advance(self) -> bool:
        """Make the next goal move or planned strict buffer move (module docstring); False
        when neither is possible (the walk must re-plan: :meth:`options`)."""
        lazy = self.params.lazy * self.unit
        options: list[tuple[float, int, int]] = []
        best = self._best_goal()
        if best is not None:
            options.append((best[0], 0, best[1]))
        stuck = not options
        for j in sorted(self.plan):
            if self.covers[j] and (stuck or len(self.moves) - self.failed_at.get(j, -99)
                                   >= RETRY_AFTER):
                options.append((self._noisy(self._dist(j) + lazy), 1, j))
        options.sort()
        for _, kind, k in options:
            if kind == 0:
                self.goal_move(k)
                return True
            spots = self.allocate(k, self._upstream(k, self.plan - {k}))
            if spots and spots[0].strict:
                self.buffer_move(k, spots[0])
                self.plan.discard(k)
                return True
            self.failed_at[k] = len(self.moves)
        return False

    def _upstream(self, a: int, parked: set[int]) -> set[int]:
        """:func:`upstream` in :meth:`graph` without building it: the predecessors of ``v``
        there are its blockers not at their goal."""
        seen: set[int] = set()
        stack = [a]
        while stack:
            v = stack.pop()
            for u in self.blockers[v]:
                if u in seen or u in parked or u == a or self.loc[u] == GOAL:
                    continue
                seen.add(u)
                stack.append(u)
        return seen

    def _best_goal(self) -> tuple[float, int] | None:
        """The goal move :meth:`advance` would try first: the smallest ``(score, object)`` over
        the ready objects (score: the tool's distance to it, with noise), None when none is
        ready. Noise draws one number per ready object in index order; without noise the
        nearest few are found with numpy and decided with the exact scalar distance."""
        if not self.ready:
            return None
        if self.params.noise > 0:
            return min((self._noisy(self._dist(i)), i) for i in sorted(self.ready))
        if self.tool is None:
            return 0.0, min(self.ready)
        arr = np.fromiter(self.ready, dtype=np.intp, count=len(self.ready))
        d = np.hypot(self.poses[arr, 0] - self.tool[0], self.poses[arr, 1] - self.tool[1])
        near = arr[d <= d.min() * (1.0 + 1e-9) + 1e-12].tolist()
        return min((self._dist(i), i) for i in near)

    def options(self, many: int = 1) -> list[Option]:
        """Re-planning moves when no goal is free and no planned object has a strict pose,
        best first (:data:`Option`). Extra actions: this move plus the planned buffer moves
        after it, minus those planned now. Up to ``many`` poses per object (covering different
        goals)."""
        g = self.graph()
        plan = self.plan if nx.is_directed_acyclic_graph(g.subgraph(set(g) - self.plan)) \
            else set(small_fvs(g))
        cyclic = [v for c in nx.strongly_connected_components(g) if len(c) > 1 for v in c]
        alternatives = sorted((v for v in cyclic if v not in plan),
                              key=lambda v: (self._dist(v), v))
        planned = [a for a in sorted(plan) if self.covers[a]]
        candidates = planned + alternatives[:FALLBACK_CANDIDATES]
        # The rest of the plan after parking each candidate; for an alternative object a small
        # FVS without it, computed only when one of its poses qualifies (most find none).
        rests: dict[int, set[int]] = {a: plan - {a} for a in planned}

        def rest_of(a: int) -> set[int]:
            if a not in rests:
                rests[a] = set(small_fvs(g, without={a}))
            return rests[a]

        out: list[Option] = []
        # Cheap batches for every candidate first; the large ones only for candidates that
        # found nothing, and only when no option keeps the plan's size.
        empty = []
        for a in candidates:
            if out and time.perf_counter() > self.deadline:
                break
            found = self._option(g, plan, a, rest_of, many, SAMPLE_FACTORS[:-1])
            if not found:
                empty.append(a)
            out += found
        if not any(o[0][0] <= 0 for o in out):
            for a in empty:
                if out and time.perf_counter() > self.deadline:
                    break
                out += self._option(g, plan, a, rest_of, many, SAMPLE_FACTORS[-1:])
        if not out:
            for a in sorted(k for k in g if self.covers[k] and k not in plan):
                for spot in self.allocate(a, self._upstream(a, plan), many):
                    out.append(((1.0, spot.cost / self.unit, a), a, spot, plan))
                if out:
                    break
        out.sort(key=lambda o: o[0])
        return out

    def _option(self, g: nx.DiGraph, plan: set[int], a: int,
                rest_of: Callable[[int], set[int]], many: int,
                factors: tuple[int, ...]) -> list[Option]:
        """The options of parking ``a`` (the rest of the plan then ``rest_of(a)``)."""
        out: list[Option] = []
        for spot in self.allocate(a, lambda: self._upstream(a, rest_of(a)), many, factors):
            after = rest_of(a)
            if not spot.strict:
                after = set(small_fvs(g, edges_of={a: spot.covered}))
            extra = 1 + len(after) - len(plan)
            key = (self._noisy(float(extra)), self._noisy(spot.cost / self.unit), a)
            out.append((key, a, spot, after))
        return out

    def take(self, option: Option) -> None:
        """Make a re-planning move from :meth:`options`."""
        _, a, spot, after = option
        self.buffer_move(a, spot)
        self.plan = set(after)

    def blocked_names(self) -> str:
        """Ids of the objects that block a goal (for messages)."""
        return ", ".join(str(self.inst.scene.ids[int(k)]) for k in np.flatnonzero(self.loc != GOAL)
                         if self.covers[int(k)])

    def step(self) -> str | None:
        """Make one move; the reason when no move is possible."""
        if self.advance():
            return None
        opts = self.options()
        if not opts:
            return ("no goal is free and no buffer spot fits any blocking object "
                    f"({self.blocked_names()})")
        self.take(opts[0])
        return None

    def estimate(self) -> int:
        """Moves so far plus an estimate of the moves left: objects not at their goal plus a
        greedy FVS of the current graph (each cycle costs one extra move)."""
        return len(self.moves) + int(np.sum(self.loc != GOAL)) + len(small_fvs(self.graph()))


def construct(
    inst: Instance,
    plan: Iterable[int],
    rng: np.random.Generator,
    params: BuildParams,
    deadline: float = math.inf,
    max_moves: int | None = None,
    prefix: list[Move] | None = None,
) -> tuple[list[Move] | None, str]:
    """One construction (module docstring): ``(moves, "")`` or ``(None, reason)``.

    ``plan`` is the set of objects meant for a buffer (a feedback vertex set of the dependency
    graph; anything else is repaired as the walk goes). With ``prefix`` (moves of a valid plan)
    the walk continues from where they leave the scene, re-planning the rest.
    """
    walk = Walk(inst, plan, params, rng)
    walk.deadline = deadline
    if prefix:
        walk.resume(prefix)
    cap = max_moves if max_moves is not None else 3 * len(inst.misplaced) + 4 + len(prefix or [])
    while not walk.done():
        if len(walk.moves) >= cap:
            return None, (f"gave up after {len(walk.moves)} actions "
                          "(objects keep blocking each other)")
        if time.perf_counter() > deadline:
            return None, f"time limit reached after {len(walk.moves)} actions"
        why = walk.step()
        if why is not None:
            return None, f"stalled after {len(walk.moves)} actions: {why}"
    return walk.moves, ""


def beam(
    inst: Instance,
    plan: Iterable[int],
    rng: np.random.Generator,
    params: BuildParams,
    width: int,
    branch: int,
    deadline: float = math.inf,
) -> tuple[list[Move] | None, str]:
    """Beam search over the walk's re-planning decisions: ``(moves, "")`` or ``(None, why)``.

    Every walk runs on its own until it must re-plan (:meth:`Walk.advance` fails); there it
    branches into its ``branch`` best options (:meth:`Walk.options`, two poses per object), and
    of all the children the ``width`` with the lowest :meth:`Walk.estimate` (then shortest path
    so far) go on. The plan with the fewest actions, then the shortest path, among the walks
    that finish is returned; children whose estimate cannot beat it are dropped.
    """
    cap = 3 * len(inst.misplaced) + 4
    root = Walk(inst, plan, params, rng)
    root.deadline = deadline
    frontier = [root]
    best: Walk | None = None
    why = "no walk finished"
    while frontier:
        children: list[Walk] = []
        for w in frontier:
            if time.perf_counter() > deadline:
                return (best.moves, "") if best else (None, "time limit reached")
            while not w.done() and len(w.moves) < cap and w.advance():
                if time.perf_counter() > deadline:
                    return (best.moves, "") if best else (None, "time limit reached")
            if w.done():
                if best is None or (len(w.moves), w.path) < (len(best.moves), best.path):
                    best = w
                continue
            if len(w.moves) >= cap:
                why = f"gave up after {len(w.moves)} actions (objects keep blocking each other)"
                continue
            opts = w.options(many=2)
            if not opts:
                why = (f"stalled after {len(w.moves)} actions: no goal is free and no buffer "
                       f"spot fits any blocking object ({w.blocked_names()})")
            for o in opts[:branch]:
                c = w.copy()
                c.take(o)
                children.append(c)
        scored: list[tuple[int, float, int, Walk]] = []
        seen: set[tuple[int, ...]] = set()
        for c in children:
            est = c.estimate()
            if best is not None and est >= len(best.moves):
                continue
            sig = tuple(np.round(c.poses[:, :2]).astype(int).ravel().tolist())
            if sig in seen:
                continue
            seen.add(sig)
            scored.append((est, c.path, len(scored), c))
        scored.sort(key=lambda t: t[:3])
        frontier = [t[3] for t in scored[:width]]
    if best is None:
        return None, why
    return best.moves, ""
