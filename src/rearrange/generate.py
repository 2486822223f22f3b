"""Seeded scene generators: independent random start and goal arrangements at a target density.

:func:`generate` makes ``n`` objects of one kind (or ``"mixed"``) covering ``density`` of the
workspace, then samples start and goal arrangements by rejection with a relaxation fallback,
each checked with the contract's placement rule. The same arguments give the same scene;
unreachable densities are an :class:`~rearrange.errors.InputError` on ``density``. Sizes,
headings, the fallback and the limits: docs/generate.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from pydantic import TypeAdapter
from scipy.spatial import cKDTree

from rearrange.errors import InputError
from rearrange.geometry import Body, Circle, Ellipse, Rules, Shape
from rearrange.placement import Footprints, conflicts
from rearrange.scene import Scene

#: The shape kinds :func:`generate` accepts.
SHAPES = ("rectangle", "circle", "ellipse", "polygon", "mixed")
#: The kinds ``"mixed"`` cycles through, by object index.
KINDS = ("rectangle", "circle", "ellipse", "polygon")
#: Highest density attempted for any kind: the hexagonal optimum for discs (0.9069) needs an
#: unbounded plane, and random headings keep other shapes further from tiling.
MAX_DENSITY = 0.85

# Best known (proven optimal for these n) largest smallest distance m between n points in a unit
# square; n equal discs fit a square of side 1 with radius m / (2 (1 + m)).
_SPREAD = {
    2: math.sqrt(2.0),
    3: math.sqrt(6.0) - math.sqrt(2.0),
    4: 1.0,
    5: math.sqrt(2.0) / 2,
    6: math.sqrt(13.0) / 6,
    7: 4.0 - 2.0 * math.sqrt(3.0),
    8: (math.sqrt(6.0) - math.sqrt(2.0)) / 2,
    9: 0.5,
    10: 0.421279543983903,
    11: 0.398207310236844,
    12: 0.388730126323020,
    13: 0.366096007696425,
    14: 0.348915260374019,
    15: 0.341081377402108,
    16: 1.0 / 3.0,
    17: 0.306153985300147,
    18: 0.300463766705490,
    19: 0.289541020139233,
    20: 0.286611652351681,
}

# Search effort; every bound is a count, never a clock, so the same seed gives the same scene.
_CANDIDATES = 512  # candidate poses per rejection round, shared by the unplaced objects
_PER_OBJECT = 64  # at most this many candidates per object and round
_ROUNDS = 80  # rejection rounds per arrangement
_STALL = 6  # consecutive rounds without a placement that end rejection early
_RELAX_WORK = 300  # relaxations from fresh random centres after the first one fails: this many
#                    divided by n, at least 6 and at most 40 (small scenes are cheap to retry)
_MAX_ITER = 800  # L-BFGS iterations per relaxation (successes take under 400)
_WINDOW = 25  # a relaxation that lowers its value by less than a fifth in this many iterations
#               has jammed and is abandoned
_MEMORY = 8  # L-BFGS curvature pairs kept
_AXES = 90  # separating-axis directions for non-disc shapes (2 degree spacing)
_HEADING_TRIES = 64  # random headings tried per object before the fitting ones are enumerated

_SHAPE_ADAPTER: TypeAdapter[Any] = TypeAdapter(Shape)
#: Most objects a generated scene may have.
MAX_OBJECTS = 100_000


def disc_density_limit(n: int) -> float:
    """Densest known packing of ``n`` equal discs in a square (``pi/4`` for one disc).

    Proven optimal for the ``n <= 20`` tabulated here; ``MAX_DENSITY`` for larger ``n``.
    """
    if n == 1:
        return math.pi / 4
    m = _SPREAD.get(n)
    if m is None:
        return MAX_DENSITY
    r = m / (2.0 * (1.0 + m))
    return min(MAX_DENSITY, n * math.pi * r * r)


def generate(
    n: int,
    density: float,
    shape: str = "circle",
    seed: int = 0,
    width: float = 1000.0,
    height: float = 1000.0,
    aspect: tuple[float, float] = (1.0, 3.0),
    clearance: float = 0.0,
) -> Scene:
    """A random well-formed scene of ``n`` objects covering ``density`` of the workspace.

    Parameters
    ----------
    n
        Number of objects; their ids are ``1..n``.
    density
        Total footprint area over workspace area (contract, "Metrics").
    shape
        One of :data:`SHAPES`.
    seed
        The generator's seed: the same arguments give the same scene.
    width, height
        The workspace ``[0, width] x [0, height]``.
    aspect
        Bounds of the long/short side ratio of non-disc objects.
    clearance
        The scene's clearance, respected by both arrangements.

    Returns
    -------
    Scene
        Named like ``circle-n20-d0.30-s0``.

    Raises
    ------
    InputError
        On field ``density`` when the density cannot be reached, else on the offending
        argument. Every sampling choice: docs/generate.md.
    """
    _check_arguments(n, density, shape, width, height, aspect, clearance)
    rng = np.random.default_rng(seed)
    area = density * width * height / n
    shapes = [_make_shape(kind, area, aspect, rng) for kind in _kinds(shape, n)]
    if shape == "circle":
        bodies = [Body(_shape_model(shapes[0]))] * n  # all equal: one Body serves them all
    else:
        bodies = [Body(_shape_model(s)) for s in shapes]
    rules = Rules(0.0, 0.0, float(width), float(height), float(clearance))
    _check_reachable(shape, n, density, shapes, bodies, rules)
    starts = _arrangement(bodies, rules, rng, shape, density)
    goals = _arrangement(bodies, rules, rng, shape, density)
    objects = [
        {
            "id": k + 1,
            "shape": shapes[k],
            "start": _pose_dict(starts[k]),
            "goal": _pose_dict(goals[k]),
        }
        for k in range(n)
    ]
    data: dict[str, Any] = {
        "name": f"{shape}-n{n}-d{density:.2f}-s{seed}",
        "workspace": {"xmin": 0.0, "ymin": 0.0, "xmax": float(width), "ymax": float(height)},
        "objects": objects,
    }
    if clearance > 0:
        data["clearance"] = float(clearance)
    return Scene.from_dict(data)


# ---- arguments and sizes ------------------------------------------------------------------------


def _check_arguments(
    n: int,
    density: float,
    shape: str,
    width: float,
    height: float,
    aspect: tuple[float, float],
    clearance: float,
) -> None:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_OBJECTS:
        raise InputError("n", f"must be a whole number in [1, {MAX_OBJECTS}], got {n!r}")
    if shape not in SHAPES:
        raise InputError("shape", f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")
    for opt, v in (("width", width), ("height", height)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(opt, f"must be a positive number, got {v!r}")
    if not (math.isfinite(density) and density > 0):
        raise InputError("density", f"must be a number > 0, got {density!r}")
    lo, hi = aspect
    if not (math.isfinite(lo) and math.isfinite(hi) and 1.0 <= lo <= hi):
        raise InputError("aspect", f"must be two ratios 1 <= low <= high, got {aspect!r}")
    if not (math.isfinite(clearance) and clearance >= 0):
        raise InputError("clearance", f"must be a number >= 0, got {clearance!r}")


def _kinds(shape: str, n: int) -> list[str]:
    return [KINDS[k % len(KINDS)] for k in range(n)] if shape == "mixed" else [shape] * n


def _make_shape(
    kind: str, area: float, aspect: tuple[float, float], rng: np.random.Generator
) -> dict[str, Any]:
    """A shape dict of ``kind`` with exactly ``area`` (up to round-off)."""
    if kind == "circle":
        return {"type": "circle", "radius": math.sqrt(area / math.pi)}
    a = float(rng.uniform(aspect[0], aspect[1]))
    if kind == "rectangle":
        w = math.sqrt(area * a)
        return {"type": "rectangle", "width": w, "height": area / w}
    if kind == "ellipse":
        w = math.sqrt(4.0 * area * a / math.pi)
        return {"type": "ellipse", "width": w, "height": 4.0 * area / (math.pi * w)}
    while True:
        pts = rng.uniform((-a / 2, -0.5), (a / 2, 0.5), size=(int(rng.integers(5, 9)), 2))
        hull = shapely.convex_hull(shapely.multipoints(pts))
        # A thin hull (nearly collinear draws) would become a sliver far longer than the aspect
        # asked for once scaled to its area (432 x 70 for 1 % of a 300 x 300 plane was seen):
        # draw again unless it fills at least 30 % of its a x 1 box.
        if isinstance(hull, shapely.Polygon) and hull.area > 0.3 * a:
            break
    ring = np.asarray(hull.exterior.coords)[:-1]
    c = np.asarray(hull.centroid.coords)[0]
    ring = (ring - c) * math.sqrt(area / hull.area)
    return {"type": "polygon", "points": [(float(x), float(y)) for x, y in ring]}


def _shape_model(d: dict[str, Any]) -> Any:
    """The pydantic shape model of a shape dict (validated like any scene shape)."""
    return _SHAPE_ADAPTER.validate_python(d)


def _pose_dict(p: NDArray[np.float64]) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "theta": float(p[2])}


def _check_reachable(
    shape: str,
    n: int,
    density: float,
    shapes: list[dict[str, Any]],
    bodies: list[Body],
    rules: Rules,
) -> None:
    """Raise at once for densities that are known to be out of reach."""
    w, h = rules.xmax - rules.xmin, rules.ymax - rules.ymin
    if density >= 1.0:
        raise InputError(
            "density",
            f"{density:g} would need footprints covering the whole workspace"
            " or more; use a density below 1",
        )
    if density > MAX_DENSITY:
        raise InputError(
            "density",
            f"{density:g} is above {MAX_DENSITY:g}, the densest random "
            "arrangement this generator attempts; use a lower density",
        )
    for body, d in zip(bodies, shapes, strict=True):
        if not _fitting_headings(body, rules, np.arange(0.0, 180.0, 0.5)).size:
            size = " x ".join(f"{v:.4g}" for v in _nominal_size(d))
            raise InputError(
                "density",
                f"each {d['type']} would be {size}, too large for the "
                f"{w:g} x {h:g} workspace at any heading; use more objects or a lower "
                "density",
            )
    if shape == "circle" and w == h:
        # Equal discs with clearance c pack like discs of radius r + c/2 in a square of side W + c.
        r = float(shapes[0]["radius"]) + rules.clearance / 2
        effective = n * math.pi * r * r / (w + rules.clearance) ** 2
        limit = disc_density_limit(n)
        if effective > limit:
            extra = " with this clearance" if rules.clearance > 0 else ""
            raise InputError(
                "density",
                f"{n} equal discs{extra} cannot cover more than "
                f"{limit:.3f} of a square workspace (densest known packing); "
                "use a lower density or more objects",
            )


def _nominal_size(d: dict[str, Any]) -> tuple[float, ...]:
    if d["type"] == "circle":
        return (2 * d["radius"],)
    if d["type"] == "polygon":
        pts = np.asarray(d["points"])
        return tuple(float(v) for v in pts.max(0) - pts.min(0))
    return (d["width"], d["height"])


def _fitting_headings(body: Body, rules: Rules, thetas: NDArray[np.float64]) -> NDArray[np.float64]:
    """The ``thetas`` at which ``body`` fits inside the workspace."""
    b = body.bounds(np.column_stack([np.zeros_like(thetas), np.zeros_like(thetas), thetas]))
    fits = ((b[:, 2] - b[:, 0]) <= rules.xmax - rules.xmin) & (
        (b[:, 3] - b[:, 1]) <= rules.ymax - rules.ymin
    )
    return thetas[fits]


# ---- objects at fixed headings ------------------------------------------------------------------


@dataclass(frozen=True)
class _Fixed:
    """Objects at fixed headings: footprint offsets, allowed centres, circumradii."""

    thetas: NDArray[np.float64]
    lo: NDArray[np.float64]  # (n, 2) lowest allowed centre
    hi: NDArray[np.float64]  # (n, 2) highest allowed centre
    areas: NDArray[np.float64]  # true footprint areas (what the overlap rule compares)
    radius: NDArray[np.float64]  # circumradius of each footprint about its local origin
    group: NDArray[np.intp]  # which vertex-count group each object is in
    slot: NDArray[np.intp]  # its row in that group's offsets
    offsets: tuple[NDArray[np.float64], ...]  # per group: (members, vertices, 2)
    kinds: NDArray[np.int8]  # placement kind of each object (rearrange.placement)
    axes: NDArray[np.float64]  # (n, 2) semi-axes of curves

    @classmethod
    def build(cls, bodies: list[Body], rules: Rules, thetas: NDArray[np.float64]) -> _Fixed:
        n = len(bodies)
        # Objects sharing a Body (all discs of a disc scene) are handled in one vectorised call.
        by_body: dict[int, list[int]] = {}
        for k, b in enumerate(bodies):
            by_body.setdefault(id(b), []).append(k)
        bounds = np.empty((n, 4))
        outline_of: dict[int, tuple[NDArray[np.float64], int]] = {}
        stacks: list[NDArray[np.float64]] = []
        for members in by_body.values():
            body = bodies[members[0]]
            poses = np.column_stack(
                [np.zeros(len(members)), np.zeros(len(members)), thetas[members]]
            )
            bounds[members] = body.bounds(poses)
            stacks.append(body.outlines(poses))
            for row, k in enumerate(members):
                outline_of[k] = (stacks[-1][row], body.coords.shape[0])
        lo = np.column_stack([rules.xmin - bounds[:, 0], rules.ymin - bounds[:, 1]])
        hi = np.column_stack([rules.xmax - bounds[:, 2], rules.ymax - bounds[:, 3]])
        sizes = sorted({m for _, m in outline_of.values()})
        group = np.array([sizes.index(outline_of[k][1]) for k in range(n)], dtype=np.intp)
        slot = np.zeros(n, dtype=np.intp)
        offsets = []
        for g in range(len(sizes)):
            members_g = np.flatnonzero(group == g)
            slot[members_g] = np.arange(len(members_g))
            offsets.append(np.stack([outline_of[int(k)][0] for k in members_g]))
        radius = np.array([b.radius for b in bodies])
        areas = np.array([b.area for b in bodies])
        kinds = np.array([b.kind for b in bodies], dtype=np.int8)
        axes = np.array([b.axes for b in bodies], dtype=float).reshape(n, 2)
        return cls(thetas, lo, hi, areas, radius, group, slot, tuple(offsets), kinds, axes)

    def footprints(self, obj: NDArray[np.intp], xy: NDArray[np.float64]) -> NDArray[np.object_]:
        """Footprint polygons of objects ``obj`` with centres ``xy``."""
        out = np.empty(len(obj), dtype=object)
        for g, off in enumerate(self.offsets):
            sel = np.flatnonzero(self.group[obj] == g)
            if sel.size:
                out[sel] = shapely.polygons(off[self.slot[obj[sel]]] + xy[sel, None, :])
        return out

    def random_centres(
        self, obj: NDArray[np.intp], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Uniform centres at which objects ``obj`` lie inside the workspace."""
        return rng.uniform(self.lo[obj], self.hi[obj])


def _headings(
    bodies: list[Body], rules: Rules, rng: np.random.Generator, discs: bool
) -> NDArray[np.float64]:
    """A random heading per object at which it fits the workspace (0 for discs)."""
    n = len(bodies)
    out = np.zeros(n)
    if discs:
        return out
    for k, body in enumerate(bodies):
        if isinstance(body.shape, Circle):
            continue  # a disc's footprint does not depend on its heading: keep 0
        tries = rng.uniform(0.0, 360.0, _HEADING_TRIES)
        ok = _fitting_headings(body, rules, tries)
        if ok.size:
            out[k] = ok[0]
        else:
            # Only a narrow range of headings fits (a long object in a tight workspace).
            grid = _fitting_headings(body, rules, np.arange(0.0, 360.0, 0.25))
            out[k] = grid[rng.integers(len(grid))]
    return out


# ---- one arrangement ----------------------------------------------------------------------------


def _arrangement(
    bodies: list[Body],
    rules: Rules,
    rng: np.random.Generator,
    shape: str,
    density: float,
) -> NDArray[np.float64]:
    """Poses ``(n, 3)`` of one valid arrangement: rejection first, relaxation as the fallback."""
    discs = shape == "circle"
    fixed = _Fixed.build(bodies, rules, _headings(bodies, rules, rng, discs))
    xy, placed = _rejection(fixed, rules, rng, discs)
    restarts = int(np.clip(_RELAX_WORK // len(bodies), 6, 40))
    for attempt in range(restarts + 1):
        if attempt:
            fixed = _Fixed.build(bodies, rules, _headings(bodies, rules, rng, discs))
            placed = np.zeros(len(bodies), dtype=bool)
        if not placed.all():
            todo = np.flatnonzero(~placed)
            xy = xy.copy()
            xy[todo] = fixed.random_centres(todo, rng)
            if discs:
                xy = _relax_discs(fixed, rules, xy)
            else:
                xy, thetas = _relax_shapes(bodies, fixed, rules, xy)
                fixed = _Fixed.build(bodies, rules, thetas)
        if _valid(fixed, rules, xy):
            return np.column_stack([xy, fixed.thetas])
        placed = np.zeros(len(bodies), dtype=bool)
    raise InputError(
        "density",
        f"could not arrange {len(bodies)} {shape} objects at density "
        f"{density:g} in a {rules.xmax - rules.xmin:g} x {rules.ymax - rules.ymin:g} "
        f"workspace (rejection sampling, then {restarts + 1} relaxations, failed); use "
        "a lower density, fewer objects or a larger workspace",
    )


def _disc_gap(fixed: _Fixed, rules: Rules) -> float:
    """Smallest allowed distance between two disc centres (all discs are equal)."""
    return 2.0 * float(fixed.radius[0]) + rules.clearance


def _rejection(
    fixed: _Fixed,
    rules: Rules,
    rng: np.random.Generator,
    discs: bool,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Random sequential placement in rounds; returns centres and which objects were placed."""
    n = len(fixed.thetas)
    xy = np.zeros((n, 2))
    placed = np.zeros(n, dtype=bool)
    geoms = np.empty(n, dtype=object)
    stall = 0
    for _ in range(_ROUNDS):
        todo = np.flatnonzero(~placed)
        if todo.size == 0:
            break
        q = int(np.clip(_CANDIDATES // todo.size, 1, _PER_OBJECT))
        obj = np.repeat(todo, q)
        cand = fixed.random_centres(obj, rng)
        done = np.flatnonzero(placed)
        if discs:
            ok = _free_discs(cand, xy[done], _disc_gap(fixed, rules))
            cand_geoms = None
        else:
            cand_geoms = fixed.footprints(obj, cand)
            ok = _free_shapes(cand_geoms, geoms[done], rules.clearance)
        # The first free candidate of each object, in object order.
        hit = np.flatnonzero(ok)
        first = hit[np.unique(obj[hit], return_index=True)[1]] if hit.size else hit
        if discs:
            keep = _greedy(first.size, _disc_pairs(cand[first], _disc_gap(fixed, rules)))
        else:
            assert cand_geoms is not None
            keep = _greedy(first.size, _touching_pairs(cand_geoms[first], rules.clearance))
        chosen = first[keep]
        k = obj[chosen]
        xy[k] = cand[chosen]
        placed[k] = True
        if cand_geoms is not None:
            geoms[k] = cand_geoms[chosen]
        stall = 0 if chosen.size else stall + 1
        if stall >= _STALL:
            break
    return xy, placed


def _free_discs(
    cand: NDArray[np.float64], placed: NDArray[np.float64], gap: float
) -> NDArray[np.bool_]:
    if len(placed) == 0:
        return np.ones(len(cand), dtype=bool)
    d, _ = cKDTree(placed).query(cand, k=1, distance_upper_bound=gap)
    return np.asarray(d >= gap, dtype=bool)


def _disc_pairs(xy: NDArray[np.float64], gap: float) -> NDArray[np.intp]:
    """Index pairs ``(a, b)``, ``a < b``, of discs closer than ``gap``."""
    if len(xy) < 2:
        return np.zeros((0, 2), dtype=np.intp)
    pairs = cKDTree(xy).query_pairs(gap, output_type="ndarray")
    d = np.hypot(*(xy[pairs[:, 0]] - xy[pairs[:, 1]]).T)
    return np.asarray(pairs[d < gap], dtype=np.intp)


def _query(tree: shapely.STRtree, geoms: NDArray[np.object_], clearance: float) -> NDArray[np.intp]:
    if clearance > 0:
        return np.asarray(tree.query(geoms, predicate="dwithin", distance=clearance))
    return np.asarray(tree.query(geoms, predicate="intersects"))


def _free_shapes(
    cand: NDArray[np.object_],
    placed: NDArray[np.object_],
    clearance: float,
) -> NDArray[np.bool_]:
    """Which candidate footprints keep clear of every placed footprint.

    Stricter than the placement rule (touching, or exactly the clearance apart, counts as a
    conflict), which only ever throws away a candidate of measure zero and saves the area test.
    """
    ok = np.ones(len(cand), dtype=bool)
    if len(placed) == 0:
        return ok
    qi, _ = _query(shapely.STRtree(placed), cand, clearance)
    ok[qi] = False
    return ok


def _touching_pairs(geoms: NDArray[np.object_], clearance: float) -> NDArray[np.intp]:
    """Index pairs ``(a, b)``, ``a < b``, of footprints that touch or come within the clearance."""
    if len(geoms) < 2:
        return np.zeros((0, 2), dtype=np.intp)
    a, b = _query(shapely.STRtree(geoms), geoms, clearance)
    keep = a < b
    return np.column_stack([a[keep], b[keep]]).astype(np.intp)


def _greedy(count: int, pairs: NDArray[np.intp]) -> NDArray[np.bool_]:
    """Accept items in order, each unless it conflicts with an earlier accepted one."""
    keep = np.ones(count, dtype=bool)
    if len(pairs) == 0:
        return keep
    order = np.lexsort((pairs[:, 0], pairs[:, 1]))
    for a, b in pairs[order]:
        if keep[a]:
            keep[b] = False
    return keep


# ---- relaxation ---------------------------------------------------------------------------------

Energy = Callable[[NDArray[np.float64]], tuple[float, NDArray[np.float64]]]


def _margin(rules: Rules) -> float:
    """Slack the relaxation keeps beyond every constraint, so round-off never breaks one."""
    return 1e-7 * max(rules.xmax - rules.xmin, rules.ymax - rules.ymin)


def _lbfgs(fun: Energy, x: NDArray[np.float64], good_enough: float) -> NDArray[np.float64]:
    """Minimise ``fun`` (value, gradient) from ``x`` until its value is at most ``good_enough``.

    A plain L-BFGS (two-loop recursion, Armijo backtracking) in numpy. SciPy's L-BFGS-B would do,
    but its BLAS calls on these tiny problems wake a thread pool that costs 50x the arithmetic on a
    busy machine. Gives up after :data:`_MAX_ITER` iterations, or when :data:`_WINDOW`
    iterations have not lowered the value by a fifth (a jammed state).
    """
    f, g = fun(x)
    hist: list[tuple[NDArray[np.float64], NDArray[np.float64], float]] = []
    checkpoint = f
    for it in range(1, _MAX_ITER + 1):
        if f <= good_enough:
            break
        q = g.copy()
        alphas = []
        for s, y, rho in reversed(hist):
            a = rho * float(np.sum(s * q))
            q -= a * y
            alphas.append(a)
        if hist:
            s, y, _ = hist[-1]
            q *= float(np.sum(s * y)) / float(np.sum(y * y))
        for (s, y, rho), a in zip(hist, reversed(alphas), strict=True):
            q += s * (a - rho * float(np.sum(y * q)))
        d = -q
        slope = float(np.sum(g * d))
        if slope >= 0:
            # Not a descent direction (curvature pairs went stale): fall back to the gradient.
            d, slope, hist = -g, -float(np.sum(g * g)), []
        step = 1.0
        while True:
            xn = x + step * d
            fn, gn = fun(xn)
            if fn <= f + 1e-4 * step * slope:
                break
            step *= 0.5
            if step < 1e-12:
                return x
        s, y = xn - x, gn - g
        sy = float(np.sum(s * y))
        if sy > 0:
            hist.append((s, y, 1.0 / sy))
            del hist[:-_MEMORY]
        x, f, g = xn, fn, gn
        if it % _WINDOW == 0:
            if f > 0.8 * checkpoint:
                break
            checkpoint = f
    return x


def _relax_discs(fixed: _Fixed, rules: Rules, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Push equal discs apart and into the workspace from centres ``xy``.

    Minimises the sum of squared violations: overlaps ``gap - distance`` of every pair (exact for
    discs) and the distance of every centre outside its box. Every target carries twice
    :func:`_margin` of slack and the search stops once the sum is below the margin squared, so
    every violation left is smaller than the margin and the constraints hold with room to spare.
    """
    m = _margin(rules)
    lo, hi = fixed.lo + 2 * m, fixed.hi - 2 * m
    gap = _disc_gap(fixed, rules) + 2 * m
    n = len(xy)

    def energy(flat: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        p = flat.reshape(n, 2)
        grad = np.zeros((n, 2))
        below = np.minimum(p - lo, 0.0)
        above = np.maximum(p - hi, 0.0)
        grad += 2.0 * (below + above)
        total = float(np.sum(below * below) + np.sum(above * above))
        pairs = cKDTree(p).query_pairs(gap, output_type="ndarray")
        if len(pairs):
            vec = p[pairs[:, 0]] - p[pairs[:, 1]]
            dist = np.hypot(vec[:, 0], vec[:, 1])
            over = gap - dist
            # Coincident centres have no direction; any fixed one separates them.
            unit = np.where(dist[:, None] > 0, vec / np.maximum(dist, 1e-300)[:, None], (1.0, 0.0))
            push = (2.0 * over)[:, None] * unit
            np.add.at(grad, pairs[:, 0], -push)
            np.add.at(grad, pairs[:, 1], push)
            total += float(np.sum(over * over))
        return total, grad.ravel()

    return _lbfgs(energy, xy.ravel().copy(), m * m).reshape(n, 2)


class _Supports:
    """Support functions of the true shapes along fixed axes, as functions of the headings.

    Rectangles and polygons use their vertices (exact); circles and ellipses the analytic support
    ``sqrt((a u.e1)^2 + (b u.e2)^2)`` of the true curve, which contains its footprint polygon, so
    the separation it proves holds for the footprint too.
    """

    def __init__(self, bodies: list[Body], axes: NDArray[np.float64]):
        self.ax, self.ay = axes[:, 0], axes[:, 1]
        n = len(bodies)
        self.n = n
        curved = [k for k, b in enumerate(bodies) if isinstance(b.shape, Circle | Ellipse)]
        self.curved = np.array(curved, dtype=np.intp)
        half = []
        for k in curved:
            sh = bodies[k].shape
            if isinstance(sh, Circle):
                half.append((sh.radius, sh.radius))
            elif isinstance(sh, Ellipse):
                half.append((sh.width / 2, sh.height / 2))
        self.half = np.array(half, dtype=float).reshape(-1, 2)
        groups: dict[int, list[int]] = {}
        for k, b in enumerate(bodies):
            if not isinstance(b.shape, Circle | Ellipse):
                groups.setdefault(len(b.coords), []).append(k)
        self.groups = [
            (np.array(ks, dtype=np.intp), np.stack([bodies[k].coords for k in ks]))
            for ks in groups.values()
        ]

    def __call__(self, theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """``(plus, minus, d_plus, d_minus)``, each (n, K): supports along the axes and their
        opposites at headings ``theta`` (radians), and their derivatives by the heading."""
        n, k_axes = self.n, len(self.ax)
        plus, minus = np.empty((n, k_axes)), np.empty((n, k_axes))
        d_plus, d_minus = np.empty((n, k_axes)), np.empty((n, k_axes))
        if self.curved.size:
            t = theta[self.curved][:, None]
            c, s = np.cos(t), np.sin(t)
            p1 = self.ax * c + self.ay * s  # axis . e1
            p2 = self.ay * c - self.ax * s  # axis . e2
            a, b = self.half[:, :1], self.half[:, 1:]
            h = np.sqrt((a * p1) ** 2 + (b * p2) ** 2)
            dh = (a * a - b * b) * p1 * p2 / h
            plus[self.curved] = minus[self.curved] = h
            d_plus[self.curved] = d_minus[self.curved] = dh
        for members, local in self.groups:
            t = theta[members][:, None]
            c, s = np.cos(t), np.sin(t)
            wx = local[:, :, 0] * c - local[:, :, 1] * s  # (members, vertices)
            wy = local[:, :, 0] * s + local[:, :, 1] * c
            proj = wx[:, :, None] * self.ax + wy[:, :, None] * self.ay  # (members, vertices, K)
            turn = wy[:, :, None] * -self.ax + wx[:, :, None] * self.ay  # d(proj)/d(theta)
            hi, lo = np.argmax(proj, axis=1), np.argmin(proj, axis=1)
            plus[members] = np.take_along_axis(proj, hi[:, None, :], 1)[:, 0]
            minus[members] = -np.take_along_axis(proj, lo[:, None, :], 1)[:, 0]
            d_plus[members] = np.take_along_axis(turn, hi[:, None, :], 1)[:, 0]
            d_minus[members] = -np.take_along_axis(turn, lo[:, None, :], 1)[:, 0]
        return plus, minus, d_plus, d_minus


def _relax_shapes(
    bodies: list[Body], fixed: _Fixed, rules: Rules, xy: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Push footprints apart and into the workspace, moving and turning them; ``(xy, thetas)``.

    Minimises the sum of squared violations over centres and headings: separating-axis overlap
    depths of every pair and how far every footprint reaches outside the workspace. The depth of
    a pair is its smallest interval overlap over :data:`_AXES` fixed directions, plus the
    clearance; a depth at or below zero means a gap of at least the clearance along some axis,
    which proves the pair apart (a subset of the axes can only over-state the true depth). The
    slack and stopping rule are those of :func:`_relax_discs`. Headings are scaled by each
    object's circumradius so that turning and moving weigh alike.
    """
    m = _margin(rules)
    need = rules.clearance + 2 * m
    phi = np.arange(_AXES) * (math.pi / _AXES)
    ax, ay = np.cos(phi), np.sin(phi)
    supports = _Supports(bodies, np.column_stack([ax, ay]))
    radius = fixed.radius
    reach = 2.0 * float(radius.max()) + need
    x_axis, y_axis = 0, _AXES // 2  # phi = 0 and phi = 90 degrees
    lo = np.array([rules.xmin, rules.ymin]) + 2 * m
    hi = np.array([rules.xmax, rules.ymax]) - 2 * m
    n = len(xy)

    def energy(flat: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        z = flat.reshape(n, 3)
        p, theta = z[:, :2], z[:, 2] / radius
        plus, minus, d_plus, d_minus = supports(theta)
        grad = np.zeros((n, 3))
        total = 0.0
        # Walls: the footprint's extent along x (axis 0) and y (axis K/2).
        for col, axis in ((0, x_axis), (1, y_axis)):
            below = np.minimum(p[:, col] - minus[:, axis] - lo[col], 0.0)
            above = np.maximum(p[:, col] + plus[:, axis] - hi[col], 0.0)
            total += float(np.sum(below * below) + np.sum(above * above))
            grad[:, col] += 2.0 * (below + above)
            grad[:, 2] += 2.0 * (above * d_plus[:, axis] - below * d_minus[:, axis])
        pairs = cKDTree(p).query_pairs(reach, output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            dx, dy = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1]
            near = np.hypot(dx, dy) < radius[i] + radius[j] + need
            i, j, dx, dy = i[near], j[near], dx[near], dy[near]
            t = dx[:, None] * ax + dy[:, None] * ay  # (pairs, axes), no BLAS on purpose
            # Interval overlap along each axis: i's upper end past j's lower end, or the reverse.
            i_above = t + plus[i] + minus[j]
            j_above = plus[j] + minus[i] - t
            ov = np.minimum(i_above, j_above)
            best = np.argmin(ov, axis=1)
            rows = np.arange(len(i))
            depth = ov[rows, best] + need
            hit = depth > 0
            rows, best, depth = rows[hit], best[hit], depth[hit]
            i, j = i[hit], j[hit]
            first = i_above[rows, best] <= j_above[rows, best]
            coef = 2.0 * depth
            # Branch "i above": depth = t + plus_i + minus_j; else depth = -t + plus_j + minus_i.
            sign = np.where(first, coef, -coef)
            g = np.column_stack([sign * ax[best], sign * ay[best]])
            np.add.at(grad[:, :2], i, g)
            np.add.at(grad[:, :2], j, -g)
            turn_i = np.where(first, d_plus[i, best], d_minus[i, best])
            turn_j = np.where(first, d_minus[j, best], d_plus[j, best])
            np.add.at(grad[:, 2], i, coef * turn_i)
            np.add.at(grad[:, 2], j, coef * turn_j)
            total += float(np.sum(depth * depth))
        grad[:, 2] /= radius
        return total, grad.ravel()

    z0 = np.column_stack([xy, np.radians(fixed.thetas) * radius]).ravel()
    z = _lbfgs(energy, z0, m * m).reshape(n, 3)
    thetas = np.degrees(z[:, 2] / radius) % 360.0
    return z[:, :2].copy(), thetas


def _valid(fixed: _Fixed, rules: Rules, xy: NDArray[np.float64]) -> bool:
    """Does the arrangement obey the contract's placement rule (workspace, overlap, clearance)?"""
    e = rules.eps
    if np.any(xy < fixed.lo - e) or np.any(xy > fixed.hi + e):
        return False
    n = len(xy)
    geoms = fixed.footprints(np.arange(n), xy)
    pairs = _touching_pairs(geoms, rules.clearance)
    a, b = pairs[:, 0], pairs[:, 1]
    prints = Footprints(fixed.kinds, np.column_stack([xy, fixed.thetas]), fixed.axes,
                        fixed.areas, geoms)
    return not conflicts(prints.take(a), prints.take(b), rules.clearance).any()


def with_variants(scene: Scene, classes: int | None = None,
                  tray: Sequence[float] | None = None,
                  keep_out: Sequence[Sequence[float]] = (), tray_only: bool = False) -> Scene:
    """``scene`` with optional variants (docs/variants.md).

    ``classes``: the objects of each shape are made interchangeable in ``classes`` classes
    (``c0``, ``c1``, ... round robin in object order; with several shapes, one set of classes
    per shape: ``s1c0``, ...). ``tray``: a ``(width, height)`` buffer zone beside the
    workspace's right edge, its bottom at the workspace's; ``tray_only`` allows buffers only
    there. ``keep_out``: ``(xmin, ymin, xmax, ymax)`` rectangles no buffer may overlap.
    """
    if classes is not None and (not isinstance(classes, int) or classes < 1):
        raise InputError("classes", f"must be an integer >= 1, got {classes!r}")
    d = scene.to_dict()
    if classes is not None:
        kinds: dict[str, int] = {}
        seen: dict[str, int] = {}
        for o in d["objects"]:
            key = repr(sorted(o["shape"].items()))
            s = kinds.setdefault(key, len(kinds))
            t = seen.get(key, 0)
            seen[key] = t + 1
            o["class"] = f"c{t % classes}"
            if s:
                o["class"] = f"s{s}c{t % classes}"
    ws = scene.workspace
    if tray is not None:
        if len(tray) != 2:
            raise InputError("tray", f"expected width and height, got {tray!r}")
        tw, th = (float(v) for v in tray)
        if not (math.isfinite(tw) and math.isfinite(th) and tw > 0 and th > 0):
            raise InputError("tray", f"width and height must be > 0, got {tray!r}")
        gap = 0.02 * ws.width
        d["buffer_zones"] = [{"shape": {"type": "rectangle", "width": tw, "height": th},
                              "pose": {"x": ws.xmax + gap + tw / 2, "y": ws.ymin + th / 2,
                                       "theta": 0.0}}]
        if tray_only:
            d["buffers_in_workspace"] = False
    elif tray_only:
        raise InputError("tray_only", "needs a tray")
    regions = []
    for k, box in enumerate(keep_out):
        if len(box) != 4 or not all(math.isfinite(float(v)) for v in box):
            raise InputError("keep_out", f"region {k + 1}: expected XMIN,YMIN,XMAX,YMAX")
        x0, y0, x1, y1 = (float(v) for v in box)
        if x1 <= x0 or y1 <= y0:
            raise InputError("keep_out", f"region {k + 1}: needs XMAX > XMIN and YMAX > YMIN")
        regions.append({"shape": {"type": "rectangle", "width": x1 - x0, "height": y1 - y0},
                        "pose": {"x": (x0 + x1) / 2, "y": (y0 + y1) / 2, "theta": 0.0}})
    if regions:
        d["keep_out"] = regions
    return Scene.from_dict(d)
