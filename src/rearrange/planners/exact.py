"""Exact planner for small scenes: fewest actions, then shortest tool path, over a candidate set.

The problem is the paper's (section 2.1, Definition 1): pick-and-place actions, each setting one
object down at its goal or at a buffer pose, so that no placement collides; the objective is the
total tool path (section 2.2). Here the objective is *lexicographic*: first the number of actions,
then the path length (contract, "Metrics": home -> pick 1 -> place 1 -> ... -> home).

Buffer poses are continuous in the paper; an exact search needs a finite set, so optimality is
claimed **over the candidate set** only (:func:`candidate_set`): for each object, its goal, its
start (when misplaced) and its buffer candidates

- a regular grid of ``grid x grid`` cell centres over the workspace, at the object's start and goal
  headings (a rotation at a buffer is free for the tool; the paper's Table 4 rotates at buffers);
- ``samples`` seeded poses drawn normally around the object's goal with standard deviation
  ``min_dim`` at the goal heading: the paper's mutation distribution (section 2.3), which puts
  buffers where short paths are; a draw is kept when the object could be set down there with
  every other object at its start, or every other at its goal (most raw draws land on objects);
- the buffer poses of a plan by the ``dependency`` planner, run first on a share of the budget
  (``Params.seed_share``): its sampled, relocated buffers reach pockets the grid misses in crowded
  scenes, and with them in the set the optimum over the set is never worse than that plan (which
  is returned if the search is stopped before matching it);

each kept only when its footprint lies inside the workspace and clear of obstacles (the same
:meth:`~rearrange.geometry.Layout.first_conflict` the simulator uses).

Every pair of candidate footprints of different objects is classified once
(:func:`conflict_pairs`: a shapely STRtree query, a sure-overlap shortcut, and
:func:`rearrange.placement.conflicts` in both argument orders for near-contacts), so the search only
does array lookups. The plan found is still checked by the simulator
(:func:`rearrange.planners.common.solved`).

Search: iterative deepening on the number of actions ``D`` (from the lower bound below), each
depth a depth-first branch and bound on the path, with a transposition table keyed by the
arrangement and the tool position (states reached with more actions and more path are dropped).
A move never picks the object the previous action placed (two moves of one object in a row are
never better than one: the same final placement is then valid at once, and the path is shorter by
the triangle inequality).

Admissible bounds of a state with ``r`` actions left and misplaced set ``M``:

- actions: ``|M| + |MFVS|`` of the dependency graph of the *current* poses (edge ``j -> i`` when
  ``i``'s goal conflicts with ``j``'s current footprint): objects moved only once go straight to
  their goals, so they must be ordered, and the others form a feedback vertex set. The MFVS of
  these tiny graphs is found by enumeration after removing nodes on no cycle (beyond
  :data:`MFVS_CORE_LIMIT` nodes left, 1 per non-empty core, still admissible);
- path: ``sum_{i in M} |cur_i - goal_i|`` (every misplaced object is carried at least that far)
  plus the empty travel, bounded from below in two ways, the larger kept. Approach sums
  (:meth:`_Search.rest_bound`, also used to order children): a pick right after another object's
  placement is at least ``e[i][l]`` from it (the nearest candidate of another object that does
  not conflict with object ``i`` at location ``l``: the previous place could not overlap the
  picked object), and at least ``g[i][l]`` (the nearest such *goal*) unless the placement was one
  of the ``r - |M|`` extra ones; the first segment is measured from the tool; the return home
  from the nearest goal that can be last. And an assignment relaxation of the tool's tour
  (:meth:`_Search.assignment_bound`, per expanded node).

Incumbents: before the search, a constructive dive (the paper's greedy rules, section 3, over
the candidates); when it fails, a greedy best-first search over arrangements, each entered once,
which is complete: it finds some plan or proves that none exists over the candidate set (then
``Status.NO_PLAN`` with ``info["infeasible_over_candidates"]``; not ``INFEASIBLE``, since other
buffer poses might work). With an incumbent of ``U`` actions the deepening stops at ``U``.

``stop`` is called once when planning starts (a time limit's clock starts at its first call, so
the candidate precomputation counts) and once per node expansion. When it fires, the best plan so
far is returned with ``Status.FEASIBLE`` (``Status.NO_PLAN`` without one), and ``Result.info``
holds the proven gap: ``lower_bound_actions`` (no plan over the candidate set has fewer actions)
and ``lower_bound_path`` (no fewest-action plan over the candidate set is shorter).
``Status.OPTIMAL`` means optimal over the candidate set, never more. OR-Tools is not used: the
search is exact on its own.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.bounds.fvs import cycle_core, fvs_lower_bound
from rearrange.geometry import Layout
from rearrange.params import check, param
from rearrange.placement import ANGLE_TOL, POLYGON, Footprints, angle_diff, conflicts
from rearrange.planners.common import Move, failed, solved
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.simulate import at_pose
from rearrange.stop import Stop

NAME = "exact"
#: Objects a scene may have: arrangements and dependency graphs are bit masks in int64 arrays.
MAX_OBJECTS = 62
#: Rounds of goal-centred draws per object when sampling buffer poses.
SAMPLE_ROUNDS = 8
#: Largest cycle core (nodes left after removing those on no cycle) whose MFVS is enumerated.
MFVS_CORE_LIMIT = 16
#: Subsets tried per MFVS before settling for the size reached (a valid lower bound).
MFVS_SUBSET_LIMIT = 20000
#: Path comparisons are made with this slack so that round-off never decides optimality.
EPS = 1e-9
#: Cost of an impossible pairing in the assignment bound (finite, so the solver always succeeds).
_INFEASIBLE = 1e15


@dataclass(frozen=True)
class Params:
    """Parameters of the exact planner (the candidate set is this module's, not the paper's).

    - ``grid``: buffer grid cells per workspace axis (cell centres, at start and goal headings);
    - ``samples``: seeded buffer poses per object drawn around its goal (sigma ``min_dim``, the
      paper's mutation distribution, section 2.3), kept when free among the starts or among the
      goals of the others;
    - ``max_actions``: give up deepening beyond this many actions (None: until solved, proven
      infeasible over the candidate set, or stopped); a dive's longer plan is still returned;
    - ``seed_share``: share of the time budget (at most ``seed_time`` seconds; ``seed_time``
      itself without a time limit) given first to the ``dependency`` planner: the buffer poses
      of its plan join the candidate set, so the optimum over the set is never worse than that
      plan, and the plan is returned when the search is stopped before it matches it. 0 turns
      this off (the candidate set is then the grid and samples only). The run is also capped at
      ``seed_iterations`` iterations, so that on small scenes it ends by that cap or by its own
      patience rather than by the clock, and the same seed gives the same candidate set
      (``info["seed"]["by_clock"]`` says when the clock ended it instead).

    The defaults were chosen on the bundled example and generated scenes (``docs/exact.md``):
    dense goal-side samples find the short detours (8 actions, path 971.92 on the example without
    the seed plan, 962.83 with it, where
    a 12 x 12 grid with 16 samples gives 1089.33), a coarse grid covers the rest.
    """

    grid: int = param(10, ge=1)
    samples: int = param(64, ge=0)
    max_actions: int | None = param(None, kind=int, ge=0, optional=True)
    seed_share: float = param(0.25, ge=0, lt=1)
    seed_time: float = param(5.0, gt=0)
    seed_iterations: int = param(200, ge=1)

    def __post_init__(self) -> None:
        check(self)


@dataclass(frozen=True, eq=False)
class CandidateSet:
    """The finite set of poses the exact search may put each object at.

    ``poses[k]`` is a ``(L_k, 3)`` array: row 0 is object ``k``'s goal, row 1 its start when it is
    misplaced, the rest its buffer candidates. ``blocked[k]`` is a ``(L, L_k)`` boolean matrix over
    the global location index (``offsets[j] + l``): row ``g`` says which of ``k``'s locations
    conflict with the footprint at global location ``g`` (always False for ``k``'s own rows).
    """

    poses: tuple[NDArray[np.float64], ...]
    offsets: NDArray[np.intp]
    blocked: tuple[NDArray[np.bool_], ...]
    start: tuple[int, ...]
    how: str
    buffers: tuple[int, ...] = field(default=())

    @property
    def count(self) -> int:
        """Number of buffer candidates over all objects."""
        return sum(self.buffers)


def _buffer_poses(
    scene: Scene, k: int, params: Params, rng: np.random.Generator, arrangements: list[Layout]
) -> NDArray[np.float64]:
    """Grid and sampled buffer poses of object ``k`` before the workspace and obstacle check.

    Samples are drawn normally around the goal (sigma ``min_dim``, paper section 2.3) at the
    goal heading and kept when ``k`` could be set down there with every other object at its
    start or every other at its goal (``arrangements``): a pocket next to the goal that is free
    at some time is what short plans use, and most raw draws land on other objects. Draws come in
    rounds of ``4 * samples``, at most :data:`SAMPLE_ROUNDS` rounds; fewer than ``samples`` may
    be kept.
    """
    ws = scene.workspace
    o = scene.objects[k]
    xs = ws.xmin + (np.arange(params.grid) + 0.5) * ws.width / params.grid
    ys = ws.ymin + (np.arange(params.grid) + 0.5) * ws.height / params.grid
    headings = [o.start.theta]
    if angle_diff(o.goal.theta, o.start.theta) > ANGLE_TOL:
        headings.append(o.goal.theta)
    gx, gy, gt = np.meshgrid(xs, ys, headings, indexing="ij")
    grid = np.column_stack([gx.ravel(), gy.ravel(), gt.ravel()])
    kept: list[NDArray[np.float64]] = []
    count = 0
    for _ in range(SAMPLE_ROUNDS if params.samples else 0):
        xy = rng.normal(loc=(o.goal.x, o.goal.y), scale=scene.min_dim, size=(4 * params.samples, 2))
        draw = np.column_stack([xy, np.full(len(xy), o.goal.theta)])
        ok = np.zeros(len(draw), dtype=bool)
        for lay in arrangements:
            ok |= lay.free_mask(k, draw)
        kept.append(draw[ok][: params.samples - count])
        count += len(kept[-1])
        if count >= params.samples:
            break
    return np.vstack([grid, *kept])


def conflict_pairs(
    prints: Footprints, owner: NDArray[np.intp], clearance: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs ``a < b`` of footprints of different owners that conflict (placement rule).

    Pairs that surely conflict are found by a cheap predicate: with clearance 0, when the
    footprints shrunk by ``sqrt(1e-3 * area / pi)`` still intersect, the overlap holds a disc of
    that radius, an area 1000 times the contract's threshold; with a clearance, when they are
    within ``clearance * (1 - 1e-6)``. Only the remaining near-contacts are decided by
    :func:`rearrange.placement.conflicts`, in both argument orders (either object may be the one
    set down; a conflict in either order counts, so no placement the simulator refuses is kept).
    The polygons of curves contain them, so a shrunk polygon pair that meets still holds an
    overlap far above the threshold (the polygons are within 0.12 % of a radius of the curve).
    """
    geoms, areas = prints.geom, prints.area
    if len(geoms) == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    tree = shapely.STRtree(geoms)

    def pairs(t: shapely.STRtree, g: NDArray[np.object_], **query: Any) -> set[tuple[int, int]]:
        a, b = t.query(g, **query)
        keep = (a < b) & (owner[a] != owner[b])
        return set(zip(a[keep].tolist(), b[keep].tolist(), strict=True))

    if clearance > 0:
        near = pairs(tree, geoms, predicate="dwithin", distance=clearance)
        # Polygons of curves are larger than the curves: only polygon pairs are sure here.
        exact_kind = prints.kind == POLYGON
        sure = {(a, b) for a, b in pairs(tree, geoms, predicate="dwithin",
                                         distance=clearance * (1 - 1e-6))
                if exact_kind[a] and exact_kind[b]}
    else:
        near = pairs(tree, geoms, predicate="intersects")
        inner = shapely.buffer(geoms, -np.sqrt(1e-3 * areas / np.pi), join_style="mitre")
        sure = pairs(shapely.STRtree(inner), inner, predicate="intersects") & near
    rest = sorted(near - sure)
    ra = np.array([a for a, _ in rest], dtype=np.intp)
    rb = np.array([b for _, b in rest], dtype=np.intp)
    if len(rest):
        pa, pb = prints.take(ra), prints.take(rb)
        bad = conflicts(pa, pb, clearance) | conflicts(pb, pa, clearance)
        ra, rb = ra[bad], rb[bad]
    done = sorted(sure)
    qa = np.concatenate([np.array([a for a, _ in done], dtype=np.intp), ra])
    qb = np.concatenate([np.array([b for _, b in done], dtype=np.intp), rb])
    return qa, qb


def candidate_set(scene: Scene, params: Params, rng: np.random.Generator,
                  extra: dict[int, list[tuple[float, float, float]]] | None = None) -> CandidateSet:
    """The candidate poses of every object and their pairwise conflicts (see the module doc);
    ``extra`` adds buffer poses per object index (those of a heuristic plan), after the others.
    """
    layout = scene.layout()
    for k in range(scene.n):
        layout.lift(k)
    arrangements = [scene.layout(), scene.layout(scene.goals)]
    poses: list[NDArray[np.float64]] = []
    start: list[int] = []
    buffers: list[int] = []
    for k, o in enumerate(scene.objects):
        fixed = [o.goal.as_tuple()] + ([o.start.as_tuple()] if o.misplaced else [])
        keep = []
        more: list[tuple[float, float, float]] = []
        for q in (extra or {}).get(k, []):
            if not any(at_pose(np.asarray(q), m) for m in more):
                more.append((float(q[0]), float(q[1]), float(q[2])))
        for p in np.vstack([_buffer_poses(scene, k, params, rng, arrangements),
                            np.array(more, dtype=float).reshape(-1, 3)]):
            if any(at_pose(p, f) for f in fixed):
                continue
            # The simulator's own test with every object lifted: workspace and obstacles only.
            if layout.first_conflict(k, p) is None:
                keep.append(p)
        rows = np.array(fixed + [tuple(p) for p in keep], dtype=float).reshape(-1, 3)
        poses.append(rows)
        start.append(1 if o.misplaced else 0)
        buffers.append(len(keep))
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in poses])]).astype(np.intp)
    total = int(offsets[-1])
    owner = np.repeat(np.arange(scene.n), [len(p) for p in poses])
    # Footprints built exactly as Layout builds them, so the pairwise test is the simulator's.
    prints = Footprints.concat([scene.bodies[k].prints(poses[k]) for k in range(scene.n)])
    blocked = [np.zeros((total, len(p)), dtype=bool) for p in poses]
    qa, qb = conflict_pairs(prints, owner, scene.clearance)
    for ga, gb in ((qa, qb), (qb, qa)):
        for k in range(scene.n):
            sel = owner[gb] == k
            blocked[k][ga[sel], gb[sel] - offsets[k]] = True
    how = (
        f"per object: goal, start, and buffers = {params.grid}x{params.grid} grid cell centres "
        f"over the workspace at the start and goal headings + {params.samples} seeded normal "
        f"samples around the goal (sigma = min_dim = {scene.min_dim:g}, paper section 2.3) at "
        "the goal heading that are free among the others' starts or among their goals; all "
        "kept when inside the workspace and clear of obstacles"
    )
    if extra:
        how += (f"; plus the {sum(len(v) for v in extra.values())} buffer poses of a "
                "dependency-planner plan")
    return CandidateSet(tuple(poses), offsets, tuple(blocked), tuple(start), how, tuple(buffers))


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


class _Stopped(Exception):
    """The stop criterion fired; ``bound`` is the proven path bound of the depth being searched."""

    def __init__(self, bound: float):
        super().__init__()
        self.bound = bound


class _Search:
    """The state, precomputed tables and incumbent of one exact search."""

    def __init__(self, scene: Scene, cands: CandidateSet, stop: Stop):
        self.cands = cands
        self.stop = stop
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
        goal_rows = cands.offsets[:-1]
        for k in range(n):
            d = np.hypot(self.xy[k][:, None, 0] - all_xy[None, :, 0],
                         self.xy[k][:, None, 1] - all_xy[None, :, 1])
            d[cands.blocked[k].T | (owner == k)[None, :]] = np.inf
            self.e.append(np.minimum(d.min(axis=1), big))
            # Bit i of gblock[k][l]: object k at l conflicts with object i's goal.
            gb = np.zeros(len(self.xy[k]), dtype=np.int64)
            for i in range(n):
                if i != k:
                    gb |= cands.blocked[k][goal_rows[i]].astype(np.int64) << i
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
        self.moves: list[tuple[int, int]] = []
        self.mfvs_cache: dict[tuple[int, ...], int] = {}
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

    # ---- bounds -----------------------------------------------------------------------------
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

    def free(self, k: int, locs: list[int]) -> NDArray[np.bool_]:
        """Which of ``k``'s locations are free given the others' current locations."""
        rows = [int(self.cands.offsets[j]) + locs[j] for j in range(self.n) if j != k]
        return np.logical_not(self.cands.blocked[k][rows].any(axis=0))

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
        """Greedy best-first search over arrangements, each entered once, for any plan at all.

        Used when the dive fails. Arrangements are expanded lowest action bound first (fewest
        actions so far on ties); every valid move is generated (a move of the object just
        placed too), so the search is complete: it returns True when every arrangement
        reachable over the candidate set was expanded and none has every object at its goal
        (proven infeasible), False once it has found a plan (the incumbent). Calls ``stop``
        once per expansion.
        """
        start = tuple(self.cands.start)
        parent: dict[tuple[int, ...], tuple[tuple[int, ...], tuple[int, int]] | None] = {
            start: None}
        heap = [(self.action_bound(list(start)), 0, 0, start)]
        pushed = 0
        while heap:
            self.expansions += 1
            if self.stop(self.best_cost):
                raise _Stopped(math.inf)
            _, depth, _, key = heapq.heappop(heap)
            locs = list(key)
            if not any(locs):
                moves: list[tuple[int, int]] = []
                at: tuple[int, ...] = key
                while (link := parent[at]) is not None:
                    at, move = link
                    moves.append(move)
                moves.reverse()
                self.offer(moves, self.path_of(moves))
                return False
            for k in range(self.n):
                free = self.free(k, locs)
                free[locs[k]] = False
                for loc in np.flatnonzero(free).tolist():
                    new = (*key[:k], loc, *key[k + 1:])
                    if new in parent:
                        continue
                    parent[new] = (key, (k, loc))
                    pushed += 1
                    heapq.heappush(heap, (self.action_bound(list(new)), depth + 1, pushed, new))
        return True


def _moves(search: _Search) -> list[Move]:
    assert search.best_moves is not None
    return [(k, tuple(search.cands.poses[k][loc])) for k, loc in search.best_moves]


def _seed_plan(scene: Scene, stop: Stop, rng: np.random.Generator,
               params: Params) -> dict[str, Any] | None:
    """The ``dependency`` planner's plan within ``seed_share`` of the budget and
    ``seed_iterations`` iterations (``Params``): ``{"moves", "path", "time_s", "iterations",
    "by_clock"}`` (no moves when it found none); its generator is derived from ``rng`` without
    advancing it, so the rest of the candidate set is drawn as without a seed."""
    from rearrange.planners import dependency
    from rearrange.stop import AnyOf, MaxIterations, MaxRuntime, remaining

    left = remaining(stop)
    budget = params.seed_time if not math.isfinite(left) else min(params.seed_time,
                                                                    params.seed_share * left)
    if budget <= 0:
        return None
    child = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])  # type: ignore[attr-defined]
    t0 = time.perf_counter()
    res = dependency.plan(scene, AnyOf([MaxIterations(params.seed_iterations),
                                        MaxRuntime(budget)]), child, dependency.Params())
    elapsed = time.perf_counter() - t0
    # The loop ends by its patience or the cap, or else by the clock (then it may differ).
    by_clock = res.iterations < params.seed_iterations and elapsed >= budget
    facts = {"time_s": elapsed, "iterations": res.iterations, "by_clock": by_clock}
    if res.plan is None or not res.status.solved:
        return {"moves": [], "path": math.inf, **facts}
    index = scene.index
    moves = [(index[a.object], a.place.as_tuple()) for a in res.plan.actions]
    return {"moves": moves, "path": float(res.cost), **facts}


def plan(scene: Scene, stop: Stop, rng: np.random.Generator, params: Params) -> Result:
    """Fewest actions, then shortest path, over the candidate set (see the module doc)."""
    # A time limit's clock starts at the first call: start it now, so that building the
    # candidate set counts against the budget.
    stop(math.inf)
    if scene.n > MAX_OBJECTS:
        return failed(f"exact: at most {MAX_OBJECTS} objects (this scene has {scene.n})",
                      Status.UNSUPPORTED)
    if not scene.misplaced.any():
        info0: dict[str, Any] = {
            "candidates": {"count": 0, "per_object": [0] * scene.n,
                           "how": "none needed: every object is at its goal"},
            "action_bound": 0, "lower_bound_actions": 0, "lower_bound_path": 0.0,
            "expansions": 0, "depth": 0, "proven": True, "infeasible_over_candidates": False,
        }
        return solved(scene, [], NAME, params, Status.OPTIMAL,
                      message="optimal: every object is already at its goal", info=info0)
    seed = _seed_plan(scene, stop, rng, params) if params.seed_share > 0 else None
    extra: dict[int, list[tuple[float, float, float]]] = {}
    for k, p in (seed or {}).get("moves", []):
        if not at_pose(np.asarray(p), scene.objects[k].goal.as_tuple()):
            extra.setdefault(k, []).append(p)
    cands = candidate_set(scene, params, rng, extra)
    s = _Search(scene, cands, stop)
    start = list(cands.start)
    root_bound = s.action_bound(start)
    info: dict[str, Any] = {
        "candidates": {"count": cands.count, "per_object": list(cands.buffers), "how": cands.how},
        "action_bound": root_bound,
    }
    s.dive()
    info["dive"] = ({"actions": s.best_actions, "path": s.best_cost}
                    if s.best_moves is not None else None)
    depth = root_bound
    proven = False
    exhausted = False
    bound_path = s.path_bound(start, depth)
    deepening = False
    try:
        if s.best_moves is None:
            exhausted = s.probe()
            info["probe"] = ({"actions": s.best_actions, "path": s.best_cost}
                             if s.best_moves is not None else None)
        deepening = not exhausted
        # With an incumbent of U actions the deepening ends at depth U at the latest.
        while deepening and (params.max_actions is None or depth <= params.max_actions):
            s.search(depth)
            if s.best_actions <= depth:
                proven = True
                break
            depth += 1
        bound_path = s.best_cost if proven else min(
            s.path_bound(start, depth), s.path_bound(start, depth + 1))
    except _Stopped as stopped:
        # The bound of the interrupted depth covers plans of that many actions; longer plans
        # are covered by the root bound one action up (it only grows with more actions).
        if not deepening:
            bound_path = min(s.path_bound(start, depth), s.path_bound(start, depth + 1))
        elif s.best_actions <= depth:
            bound_path = min(stopped.bound, s.best_cost)
        else:
            bound_path = min(stopped.bound, s.path_bound(start, depth + 1))
    info.update({
        "lower_bound_actions": depth if not exhausted else None,
        "lower_bound_path": bound_path if not exhausted else None,
        "expansions": s.expansions,
        "depth": depth,
        "proven": proven,
        "infeasible_over_candidates": exhausted,
    })
    if proven:
        status = Status.OPTIMAL
        msg = (f"optimal over the candidate set ({cands.count} buffer candidates): "
               f"{s.best_actions} actions, path {s.best_cost:.2f}")
    else:
        status = Status.FEASIBLE
        msg = (f"stopped: best {s.best_actions} actions, path {s.best_cost:.2f}; proven over the "
               f"candidate set: actions >= {depth}, path >= {bound_path:.2f} for the "
               "fewest-action plan")
    if seed is not None:
        info["seed"] = {"planner": "dependency", "actions": len(seed["moves"]),
                        "path": seed["path"], "time_s": seed["time_s"],
                        "iterations": seed["iterations"], "by_clock": seed["by_clock"]}
    if seed and seed["moves"] and (s.best_moves is None or (len(seed["moves"]), seed["path"])
                                   < (s.best_actions, s.best_cost - EPS)):
        # Stopped before the search matched the seed plan (its poses are candidates, so a
        # finished search never ends worse): the better plan is returned, as found.
        return solved(scene, seed["moves"], NAME, params, Status.FEASIBLE,
                      message=f"stopped before matching the dependency planner's plan: "
                              f"{len(seed['moves'])} actions, path {seed['path']:.2f}; proven "
                              f"over the candidate set: actions >= {depth}",
                      iterations=s.expansions, stats=s.stats, info=info)
    if s.best_moves is None:
        why = ("no plan exists over the candidate set (exhaustive search)" if exhausted else
               f"no plan found; none has fewer than {depth} actions over the candidate set")
        return failed(why, iterations=s.expansions, stats=s.stats, info=info)
    result = solved(scene, _moves(s), NAME, params, status, message=msg,
                    iterations=s.expansions, stats=s.stats, info=info)
    if proven and result.plan is not None:
        # The same number the plan's metrics give (the search sums the path in another order).
        info["lower_bound_path"] = result.cost
    return result
