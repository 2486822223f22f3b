"""The placement rule against an independent high-resolution reference (issue: exact curves).

The reference knows nothing of :mod:`rearrange.placement`: discs by the textbook lens formula,
everything else by shapely polygons of 16384 vertices inscribed in and circumscribing each curve,
which bracket the true intersection area (and distance). Pairs are placed by bisection so that
their overlap is just above or just below the contract's threshold (1e-6 of the smaller area),
or their distance just above or below the clearance; a case counts only where the reference is
decisive, and most are.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely

from rearrange import Scene, validate
from rearrange.geometry import Body, Circle, Ellipse, Polygon, Rectangle
from rearrange.placement import OVERLAP_TOL, Footprints, conflicts, lens_area
from rearrange.plans import Action, Plan

KINDS = ("rectangle", "circle", "ellipse", "polygon")
REF_VERTICES = 16384


def make_shape(kind: str, rng: np.random.Generator):
    if kind == "rectangle":
        return Rectangle(width=float(rng.uniform(2, 20)), height=float(rng.uniform(2, 20)))
    if kind == "circle":
        return Circle(radius=float(rng.uniform(1, 12)))
    if kind == "ellipse":
        return Ellipse(width=float(rng.uniform(2, 24)), height=float(rng.uniform(2, 24)))
    # A random convex polygon (hull of points on an ellipse-ish blob) or an L shape.
    if rng.uniform() < 0.7:
        pts = rng.normal(size=(9, 2)) * rng.uniform(2, 8, size=2)
        hull = shapely.convex_hull(shapely.multipoints(pts))
        c = np.asarray(hull.exterior.coords)[:-1]
        return Polygon(points=tuple(map(tuple, c.tolist())))
    s = float(rng.uniform(2, 8))
    return Polygon(points=((0, 0), (2 * s, 0), (2 * s, s), (s, s), (s, 2 * s), (0, 2 * s)))


def ref_polys(shape, pose, n: int) -> tuple[shapely.Polygon, shapely.Polygon, float]:
    """(inscribed, circumscribing) reference polygons and the true area, built independently."""
    x, y, th = pose
    t = math.radians(th)
    c, s = math.cos(t), math.sin(t)

    def place(pts: np.ndarray) -> shapely.Polygon:
        return shapely.Polygon(np.column_stack([pts[:, 0] * c - pts[:, 1] * s + x,
                                                pts[:, 0] * s + pts[:, 1] * c + y]))

    if isinstance(shape, Rectangle | Polygon):
        if isinstance(shape, Rectangle):
            w, h = shape.width / 2, shape.height / 2
            pts = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
        else:
            pts = np.asarray(shape.points, dtype=float)
        p = place(pts)
        return p, p, p.area
    a, b = ((shape.radius, shape.radius) if isinstance(shape, Circle)
            else (shape.width / 2, shape.height / 2))
    u = np.linspace(0, 2 * math.pi, n, endpoint=False)
    ring = np.column_stack([a * np.cos(u), b * np.sin(u)])
    return place(ring), place(ring / math.cos(math.pi / n)), math.pi * a * b


def ref_area(sa, pa, sb, pb, n: int = REF_VERTICES) -> tuple[float, float]:
    """Bracket ``(lo, hi)`` of the true intersection area."""
    if isinstance(sa, Circle) and isinstance(sb, Circle):
        d = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
        r1, r2 = sa.radius, sb.radius
        if d >= r1 + r2:
            v = 0.0
        elif d <= abs(r1 - r2):
            v = math.pi * min(r1, r2) ** 2
        else:
            v = (r1 * r1 * math.acos((d * d + r1 * r1 - r2 * r2) / (2 * d * r1))
                 + r2 * r2 * math.acos((d * d + r2 * r2 - r1 * r1) / (2 * d * r2))
                 - 0.5 * math.sqrt((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2)
                                   * (d + r1 + r2)))
        return v, v
    ia, oa, _ = ref_polys(sa, pa, n)
    ib, ob, _ = ref_polys(sb, pb, n)
    return ia.intersection(ib).area, oa.intersection(ob).area


def ref_distance(sa, pa, sb, pb, n: int = 4096) -> tuple[float, float]:
    """Bracket ``(lo, hi)`` of the true distance (exact with a disc and a polygon or a disc)."""
    if isinstance(sb, Circle) and not isinstance(sa, Circle):
        sa, pa, sb, pb = sb, pb, sa, pa
    if isinstance(sa, Circle) and not isinstance(sb, Ellipse):
        other = (shapely.Point(pb[0], pb[1]) if isinstance(sb, Circle)
                 else ref_polys(sb, pb, 8)[0])
        rb = sb.radius if isinstance(sb, Circle) else 0.0
        v = max(0.0, shapely.Point(pa[0], pa[1]).distance(other) - sa.radius - rb)
        return v, v
    ia, oa, _ = ref_polys(sa, pa, n)
    ib, ob, _ = ref_polys(sb, pb, n)
    return oa.distance(ob), ia.distance(ib)


def true_area(shape) -> float:
    return ref_polys(shape, (0, 0, 0), 8)[2]


def ours(sa, pa, sb, pb, clearance: float) -> bool:
    fa = Body(sa).prints(np.array([pa], dtype=float))
    fb = Body(sb).prints(np.array([pb], dtype=float))
    one = bool(conflicts(fa, fb, clearance)[0])
    assert one == bool(conflicts(fb, fa, clearance)[0]), "the rule must be symmetric"
    return one


def touching(sa, sb, rng) -> tuple[tuple, np.ndarray, float, float]:
    """Random headings and direction; the centre distance at which the two shapes touch."""
    ta, tb = float(rng.uniform(0, 360)), float(rng.uniform(0, 360))
    phi = float(rng.uniform(0, 2 * math.pi))
    u = np.array([math.cos(phi), math.sin(phi)])
    pa = (0.0, 0.0, ta)
    lo, hi = 0.0, 100.0
    for _ in range(40):
        mid = (lo + hi) / 2
        qa = ref_polys(sa, pa, 512)[1]
        qb = ref_polys(sb, (float(u[0] * mid), float(u[1] * mid), tb), 512)[1]
        lo, hi = (mid, hi) if qa.intersects(qb) else (lo, mid)
    return pa, u, hi, tb


def at(u: np.ndarray, d: float, tb: float) -> tuple[float, float, float]:
    return (float(u[0] * d), float(u[1] * d), tb)


def threshold_depth(sa, sb, pa, u, d0, tb, thr: float) -> float:
    """Penetration (along ``u``, from touching) whose overlap area is about ``thr``: a few
    power-law steps (the area of a shallow overlap grows like depth^1.5)."""
    p = 1e-3 * min(d0, 1.0)
    for _ in range(6):
        a = sum(ref_area(sa, pa, sb, at(u, d0 - p, tb), 4096)) / 2
        p = p * 10 if a <= 0 else p * (thr / a) ** (2 / 3)
    return p


def clearance_distance(sa, sb, pa, u, d0, tb, c: float) -> float:
    """Centre distance at which the reference distance is about ``c`` (secant steps)."""
    d_prev, f_prev = d0, 0.0
    d = d0 + c
    for _ in range(8):
        f = sum(ref_distance(sa, pa, sb, at(u, d, tb), 1024)) / 2
        if abs(f - c) < 1e-9 * c or f == f_prev:
            break
        d, d_prev, f_prev = d + (c - f) * (d - d_prev) / (f - f_prev), d, f
    return d


PAIRS = list(itertools.combinations_with_replacement(KINDS, 2))


def pair_seed(ka: str, kb: str, salt: int = 0) -> int:
    """A seed per shape pair that is the same in every process (``hash`` of a string is not:
    Python salts it per process, so a failing case could not be run again)."""
    return salt + PAIRS.index((ka, kb))


@pytest.mark.parametrize(("ka", "kb"), PAIRS, ids=[f"{a}-{b}" for a, b in PAIRS])
def test_overlap_rule_matches_the_reference_near_the_threshold(ka: str, kb: str) -> None:
    rng = np.random.default_rng(pair_seed(ka, kb))
    decided = 0
    cases = 0
    for _ in range(3):
        sa, sb = make_shape(ka, rng), make_shape(kb, rng)
        thr = OVERLAP_TOL * min(true_area(sa), true_area(sb))
        pa, u, d0, tb = touching(sa, sb, rng)
        depth = threshold_depth(sa, sb, pa, u, d0, tb, thr)
        for factor in (0.0, 0.8, 0.97, 1.03, 1.25, 50.0):
            pb = at(u, d0 - depth * factor ** (2 / 3), tb)
            lo, hi = ref_area(sa, pa, sb, pb)
            cases += 1
            if lo > thr:
                assert ours(sa, pa, sb, pb, 0.0), (sa, pa, sb, pb, lo, thr)
                decided += 1
            elif hi <= thr:
                assert not ours(sa, pa, sb, pb, 0.0), (sa, pa, sb, pb, hi, thr)
                decided += 1
    assert decided >= 0.8 * cases


@pytest.mark.parametrize(("ka", "kb"), PAIRS, ids=[f"{a}-{b}" for a, b in PAIRS])
def test_clearance_rule_matches_the_reference_near_the_clearance(ka: str, kb: str) -> None:
    rng = np.random.default_rng(pair_seed(ka, kb, 100))
    decided = 0
    cases = 0
    for _ in range(3):
        sa, sb = make_shape(ka, rng), make_shape(kb, rng)
        c = float(rng.uniform(0.2, 3.0))
        pa, u, d0, tb = touching(sa, sb, rng)
        dc = clearance_distance(sa, sb, pa, u, d0, tb, c)
        for delta in (-1e-2, -1e-4, 1e-4, 1e-2):
            pb = at(u, dc + delta * c, tb)
            lo, hi = ref_distance(sa, pa, sb, pb)
            cases += 1
            if hi < c - 1e-12:
                assert ours(sa, pa, sb, pb, c)
                decided += 1
            elif lo >= c:
                assert not ours(sa, pa, sb, pb, c)
                decided += 1
    assert decided >= 0.8 * cases


def test_lens_area_against_the_textbook_formula() -> None:
    rng = np.random.default_rng(1)
    r1, r2 = rng.uniform(0.5, 5, 200), rng.uniform(0.5, 5, 200)
    d = rng.uniform(0, 1, 200) * (r1 + r2) * 1.05
    ours_ = lens_area(d, r1, r2)
    for v, di, a, b in zip(ours_, d, r1, r2, strict=True):
        want = ref_area(Circle(radius=a), (0, 0, 0), Circle(radius=b), (di, 0, 0))[0]
        assert v == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_inscribed_polygons_would_miss_this_overlap() -> None:
    """The regression of the issue: two discs overlapping by 0.1 % of the radius (far above the
    area tolerance) whose inscribed 64-gons are disjoint. The rule must call it a conflict."""
    r = 100.0
    d = 2 * r - 0.001 * r
    # Between two vertices of the 64-gons, where they fall furthest inside the circle.
    phi = math.pi / 64
    pb = (d * math.cos(phi), d * math.sin(phi), 0.0)
    a = Circle(radius=r)
    lo, _ = ref_area(a, (0, 0, 0), a, pb)
    assert lo > OVERLAP_TOL * math.pi * r * r
    inscribed = ref_polys(a, (0, 0, 0), 64)[0], ref_polys(a, pb, 64)[0]
    assert not inscribed[0].intersects(inscribed[1])
    assert ours(a, (0, 0, 0), a, pb, 0.0)


def _disc_scene(gap: float) -> Scene:
    """Two discs of radius 10; B's goal is ``gap`` from touching A's (negative: overlap)."""
    return Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
        "objects": [
            {"id": "A", "shape": {"type": "circle", "radius": 10},
             "start": {"x": 30, "y": 50}, "goal": {"x": 30, "y": 50}},
            {"id": "B", "shape": {"type": "circle", "radius": 10},
             "start": {"x": 80, "y": 80}, "goal": {"x": 50 + gap, "y": 50}},
        ],
    })


def test_validator_rejects_a_disc_placed_into_another() -> None:
    # B's place pose overlaps A's disc by 0.02 units (0.2 % of the radius): lens area ~0.05,
    # far above 1e-6 of 314; the inscribed 64-gons of the old rule were 0.024 apart.
    scene = _disc_scene(0.0)
    pick = {"x": 80, "y": 80, "theta": 0}
    for dx, valid in ((-0.02, False), (0.0, True)):
        place = {"x": 50 + dx, "y": 50.0, "theta": 0.0}
        plan = Plan(scene=scene, planner="hand",
                    actions=(Action.model_validate({"object": "B", "pick": pick,
                                                    "place": place}),))
        v = validate(plan)
        if valid:
            assert v.valid, v.reason
        else:
            assert not v.valid and v.step == 1 and "overlaps object 'A'" in v.reason


def test_scene_with_overlapping_goal_discs_is_bad_input() -> None:
    from rearrange.errors import InputError

    with pytest.raises(InputError, match="overlaps"):
        _disc_scene(-0.02)
    _disc_scene(0.0)  # touching is allowed


def test_footprints_polygon_contains_the_curve() -> None:
    for shape in (Circle(radius=3), Ellipse(width=8, height=2)):
        body = Body(shape)
        poly = shapely.Polygon(body.coords)
        inner, _, _ = ref_polys(shape, (0, 0, 0), 4096)
        assert poly.buffer(1e-9).contains(inner)
        fp = body.prints(np.array([[1.0, 2.0, 30.0]]))
        assert isinstance(fp, Footprints) and fp.area[0] == pytest.approx(true_area(shape))


def independent_disc_check(plan: Plan) -> list[str]:
    """Every placement of a disc plan against every disc on the plane, by the textbook lens
    formula: the overlaps beyond the contract's tolerance (none for a valid plan)."""
    scene = plan.scene
    pos = {o.id: (o.start.x, o.start.y) for o in scene.objects}
    rad = {o.id: o.shape.radius for o in scene.objects}
    bad = []
    for step, a in enumerate(plan.actions, start=1):
        for other, (x, y) in pos.items():
            if other == a.object:
                continue
            r1, r2 = rad[a.object], rad[other]
            lo, _ = ref_area(Circle(radius=r1), (a.place.x, a.place.y, 0),
                             Circle(radius=r2), (x, y, 0))
            if lo > OVERLAP_TOL * math.pi * min(r1, r2) ** 2:
                bad.append(f"step {step}: {a.object} overlaps {other} by area {lo:.3g}")
        pos[a.object] = (a.place.x, a.place.y)
    return bad


#: Dense disc scenes whose discs nearly touch, the regime of the issue: (objects, density, seed).
#: With the old rule (inscribed 64-gons, before d7a854b) the dependency plans of the second and
#: third set a disc into another (lens areas 0.083 and 0.50 against thresholds 0.045 and 0.033).
DENSE = ((7, 0.5, 1), (10, 0.45, 2), (12, 0.4, 3))
#: Per planner: the scenes it finds a plan for within the iterations (the baselines and the
#: paper's raster planners solve none of the dense ones), iterations, parameters.
PLANNER_CASES: dict[str, tuple[tuple[tuple[int, float, int], ...], int, dict | None]] = {
    "dependency": (DENSE, 3, None),
    "clear-then-place": (DENSE, 1, None),
    "greedy": (((5, 0.3, 1), (6, 0.35, 1)), 1, None),
    # Its plan on this scene sets a disc touching another (gap 2e-9 of the radius).
    "exact": (((5, 0.4, 2),), 1, {"grid": 6, "samples": 16, "seed_iterations": 20,
                                   "seed_time": 1e4}),
    "ga": (((6, 0.3, 3),), 5, {"constructive": {"population": 4, "max_iterations": 400}}),
    "constructive": (((6, 0.3, 3),), 50, {"population": 4, "max_iterations": 400}),
}


@pytest.mark.parametrize("planner", sorted(PLANNER_CASES))
def test_no_planner_places_a_disc_into_another(planner: str) -> None:
    """Whatever plan a planner returns on disc scenes is valid and passes the independent
    lens-area check; every planner returns at least one plan here, so every one is checked."""
    from rearrange import plan as plan_scene
    from rearrange.generate import generate

    cells, iterations, params = PLANNER_CASES[planner]
    checked = 0
    for n, density, seed in cells:
        scene = generate(n, density, "circle", seed)
        res = plan_scene(scene, planner=planner, seed=0, time_limit=None, iterations=iterations,
                         params=params)
        if res.plan is None:
            continue
        assert validate(res.plan).valid
        assert independent_disc_check(res.plan) == []
        checked += 1
    assert checked >= 1


@pytest.mark.parametrize(("ka", "kb"), [("ellipse", "ellipse"), ("ellipse", "circle"),
                                        ("ellipse", "polygon")])
def test_clearance_near_ties_decided_on_the_near_parts(ka: str, kb: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Offsets of 3e-6 to 3e-5 of the clearance reach the brackets cut to the near parts
    (placement.CLIP_FROM: whole 16,384-gons took 4-10 s); the verdicts match the whole-polygon
    reference."""
    import rearrange.placement as P

    cut = []
    real = P._near_parts

    def counted(*args):  # type: ignore[no-untyped-def]
        cut.append(1)
        return real(*args)

    monkeypatch.setattr(P, "_near_parts", counted)
    rng = np.random.default_rng(11 + len(ka + kb))
    decided = 0
    for _ in range(2):
        sa, sb = make_shape(ka, rng), make_shape(kb, rng)
        c = float(rng.uniform(0.2, 3.0))
        pa, u, d0, tb = touching(sa, sb, rng)
        dc = clearance_distance(sa, sb, pa, u, d0, tb, c)
        for delta in (-3e-6, 3e-6, -3e-5, 3e-5):
            pb = at(u, dc + delta * c, tb)
            lo, hi = ref_distance(sa, pa, sb, pb)
            got = ours(sa, pa, sb, pb, c)
            if hi < c - 1e-12:
                assert got
                decided += 1
            elif lo >= c:
                assert not got
                decided += 1
    assert decided >= 3
    assert cut, "no pair reached the cut brackets"
