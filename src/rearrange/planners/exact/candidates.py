"""The exact planner's finite candidate set: per object its goal, its start and buffer poses (a
grid and goal-centred samples), with every pairwise conflict classified once (docs/exact.md)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray

from rearrange.geometry import Layout
from rearrange.placement import ANGLE_TOL, POLYGON, Footprints, angle_diff, conflicts
from rearrange.planners.candidates import PoseTable
from rearrange.scene import Scene
from rearrange.simulate import at_pose

if TYPE_CHECKING:
    from rearrange.planners.exact.planner import Params

#: Rounds of goal-centred draws per object when sampling buffer poses.
SAMPLE_ROUNDS = 8


@dataclass(frozen=True, eq=False)
class CandidateSet:
    """The finite set of poses the exact search may put each object at: a
    :class:`~rearrange.planners.candidates.PoseTable` over every object (table index = scene
    index) whose local candidate 0 is the object's goal, 1 its start when it is misplaced, the
    rest its buffer candidates; ``start`` is the local index every object starts at.
    """

    table: PoseTable
    start: tuple[int, ...]
    how: str
    buffers: tuple[int, ...] = field(default=())

    @property
    def poses(self) -> tuple[NDArray[np.float64], ...]:
        """The ``(L_k, 3)`` candidate poses of every object."""
        return tuple(self.table.object_poses(k) for k in range(self.table.m))

    @property
    def offsets(self) -> NDArray[np.intp]:
        """Global index of every object's first candidate (and the total last)."""
        return self.table.first

    @property
    def blocked(self) -> tuple[NDArray[np.bool_], ...]:
        """See :class:`~rearrange.planners.candidates.PoseTable`."""
        return self.table.blocked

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
    goal = o.target
    headings = [o.start.theta]
    if angle_diff(goal.theta, o.start.theta) > ANGLE_TOL:
        headings.append(goal.theta)
    # The workspace grid, and one of the same cell size over each buffer zone (docs/variants.md).
    boxes = [(ws.xmin, ws.ymin, ws.xmax, ws.ymax)]
    boxes += [tuple(shapely.bounds(g)) for g in scene.rules.regions.zones.geom] if (
        scene.rules.regions is not None) else []
    cell = (ws.width / params.grid, ws.height / params.grid)
    grids = []
    for x0, y0, x1, y1 in boxes:
        nx, ny = (max(1, min(params.grid, round((x1 - x0) / cell[0]))),
                  max(1, min(params.grid, round((y1 - y0) / cell[1]))))
        xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
        ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
        gx, gy, gt = np.meshgrid(xs, ys, headings, indexing="ij")
        grids.append(np.column_stack([gx.ravel(), gy.ravel(), gt.ravel()]))
    grid = np.vstack(grids)
    kept: list[NDArray[np.float64]] = []
    count = 0
    for _ in range(SAMPLE_ROUNDS if params.samples else 0):
        xy = rng.normal(loc=(goal.x, goal.y), scale=scene.min_dim, size=(4 * params.samples, 2))
        draw = np.column_stack([xy, np.full(len(xy), goal.theta)])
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
    a, b = shapely.STRtree(geoms).query(
        geoms, **({"predicate": "dwithin", "distance": clearance} if clearance > 0
                  else {"predicate": "intersects"}))
    keep = (a < b) & (owner[a] != owner[b])
    # Sorted by (a, b), as every consumer expects.
    order = np.lexsort((b[keep], a[keep]))
    na, nb = a[keep][order].astype(np.intp), b[keep][order].astype(np.intp)
    if clearance > 0:
        # Polygons of curves are larger than the curves: only polygon pairs are sure here.
        poly = (prints.kind[na] == POLYGON) & (prints.kind[nb] == POLYGON)
        sure = np.zeros(len(na), dtype=bool)
        sure[poly] = shapely.dwithin(geoms[na[poly]], geoms[nb[poly]], clearance * (1 - 1e-6))
    else:
        inner = shapely.buffer(geoms, -np.sqrt(1e-3 * areas / np.pi), join_style="mitre")
        sure = shapely.intersects(inner[na], inner[nb])
    ra, rb = na[~sure], nb[~sure]
    if len(ra):
        pa, pb = prints.take(ra), prints.take(rb)
        bad = conflicts(pa, pb, clearance) | conflicts(pb, pa, clearance)
        ra, rb = ra[bad], rb[bad]
    qa = np.concatenate([na[sure], ra])
    qb = np.concatenate([nb[sure], rb])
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
        fixed = [o.target.as_tuple()] + ([o.start.as_tuple()] if o.misplaced else [])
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
    owner = np.repeat(np.arange(scene.n), [len(p) for p in poses])
    # Footprints built exactly as Layout builds them, so the pairwise test is the simulator's.
    prints = Footprints.concat([scene.bodies[k].prints(poses[k]) for k in range(scene.n)])
    table = PoseTable.from_pairs(np.arange(scene.n), poses,
                                 *conflict_pairs(prints, owner, scene.clearance))
    how = (
        f"per object: goal, start, and buffers = {params.grid}x{params.grid} grid cell centres "
        f"over the workspace at the start and goal headings + {params.samples} seeded normal "
        f"samples around the goal (sigma = min_dim = {scene.min_dim:g}, paper section 2.3) at "
        "the goal heading that are free among the others' starts or among their goals; all "
        "kept when inside the workspace and clear of obstacles"
    )
    if scene.rules.regions is not None:
        how += ("; with the scene's buffer zones and keep-out regions: a grid of the same cell "
                "size over each zone, every buffer kept only where the regions allow it")
    if extra:
        how += (f"; plus the {sum(len(v) for v in extra.values())} buffer poses of a "
                "dependency-planner plan")
    return CandidateSet(table, tuple(start), how, tuple(buffers))
