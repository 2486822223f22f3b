"""The seeded scene generator: density, well-formedness, determinism, dense discs, bad requests."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rearrange import InputError, Scene, plan, validate
from rearrange.generate import KINDS, SHAPES, disc_density_limit, generate
from rearrange.geometry import Body, Pose, shape_area


def check_scene(sc: Scene, density: float, n: int) -> None:
    """Well-formed (the scene's own checks, again from its file form) at the wanted density."""
    assert sc.n == n
    assert sc.density == pytest.approx(density, rel=0.01)
    again = Scene.from_dict(sc.to_dict())
    assert again == sc
    for poses in (sc.starts, sc.goals):
        # No two footprints share interior: the union's area is the sum of the areas, for
        # polygons inside the true shapes (inscribed 256-gons for curves; the body polygons of
        # curves contain them and may overlap where discs touch).
        geoms = [_inner_polygon(o.shape, p) for o, p in zip(sc.objects, poses, strict=True)]
        union = shapely.union_all(geoms).area
        assert union == pytest.approx(sum(g.area for g in geoms), rel=1e-7)


def _inner_polygon(shape, pose) -> shapely.Polygon:
    """A polygon inside the true footprint: exact for rectangles and polygons."""
    from rearrange.geometry import Circle, Ellipse
    from rearrange.placement import curve_coords, polygons

    if isinstance(shape, Circle | Ellipse):
        a, b = ((shape.radius, shape.radius) if isinstance(shape, Circle)
                else (shape.width / 2, shape.height / 2))
        return polygons(curve_coords(a, b, 256, outer=False), np.asarray([pose]))[0]
    return Body(shape).footprint(Pose(x=pose[0], y=pose[1], theta=pose[2]))


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize(("n", "density"), [(7, 0.3), (25, 0.45)])
def test_every_kind_reaches_the_density(shape: str, n: int, density: float) -> None:
    sc = generate(n, density, shape, seed=3)
    check_scene(sc, density, n)
    assert sc.name == f"{shape}-n{n}-d{density:.2f}-s3"
    kinds = [o.shape.type for o in sc.objects]
    assert kinds == ([KINDS[k % 4] for k in range(n)] if shape == "mixed" else [shape] * n)
    # Equal areas: every footprint holds density / n of the workspace.
    areas = [shape_area(o.shape) for o in sc.objects]
    assert areas == pytest.approx([density * 1e6 / n] * n, rel=1e-9)


@pytest.mark.parametrize("n", [7, 10, 20, 40, 100])
def test_dense_discs_for_the_benchmark(n: int) -> None:
    # Far beyond where rejection alone jams (about 0.55): the relaxation fallback places them.
    sc = generate(n, 0.6, "circle", seed=0)
    check_scene(sc, 0.6, n)
    r = math.sqrt(0.6 * 1000 * 1000 / (math.pi * n))  # TRLB's radius
    assert all(o.shape.radius == pytest.approx(r, rel=1e-12) for o in sc.objects)
    assert all(o.start.theta == 0 and o.goal.theta == 0 for o in sc.objects)
    for poses in (sc.starts, sc.goals):
        d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
        assert d[np.triu_indices(n, 1)].min() >= 2 * r
        assert poses[:, :2].min() >= r and poses[:, :2].max() <= 1000 - r


@pytest.mark.parametrize(("n", "shape"), [(10, "rectangle"), (20, "polygon"), (7, "mixed")])
def test_dense_shapes_move_and_turn_into_place(n: int, shape: str) -> None:
    # Rejection jams well below 0.6 for these; the relaxation also turns them, and headings stay
    # spread over the whole circle.
    sc = generate(n, 0.6, shape, seed=1)
    check_scene(sc, 0.6, n)
    circles = [o for o in sc.objects if o.shape.type == "circle"]
    assert all(o.start.theta == 0 and o.goal.theta == 0 for o in circles)
    turned = [o for o in sc.objects if o.shape.type != "circle"]
    headings = np.array([o.start.theta for o in turned] + [o.goal.theta for o in turned])
    assert headings.min() >= 0 and headings.max() < 360 and np.std(headings) > 50


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    for shape in ("circle", "mixed"):
        a = generate(12, 0.5, shape, seed=11)
        assert generate(12, 0.5, shape, seed=11).to_dict() == a.to_dict()
        assert not np.allclose(generate(12, 0.5, shape, seed=12).starts, a.starts)


def test_start_and_goal_are_independent_with_random_headings() -> None:
    sc = generate(30, 0.3, "rectangle", seed=1)
    assert not np.allclose(sc.starts, sc.goals)
    assert sc.misplaced.all()
    headings = np.concatenate([sc.starts[:, 2], sc.goals[:, 2]])
    assert headings.min() >= 0 and headings.max() < 360 and np.std(headings) > 50
    ratios = [
        max(o.shape.width, o.shape.height) / min(o.shape.width, o.shape.height) for o in sc.objects
    ]
    assert min(ratios) >= 1.0 and max(ratios) <= 3.0 and np.ptp(ratios) > 0.5


def test_aspect_workspace_and_clearance_are_honoured() -> None:
    sc = generate(
        20, 0.35, "ellipse", seed=2, width=2000.0, height=500.0, aspect=(2.0, 2.0), clearance=4.0
    )
    check_scene(sc, 0.35, 20)
    assert (sc.workspace.xmax, sc.workspace.ymax, sc.clearance) == (2000, 500, 4)
    assert all(o.shape.width / o.shape.height == pytest.approx(2.0) for o in sc.objects)
    for geoms in (sc.start_footprints, sc.goal_footprints):
        gaps = [geoms[i].distance(geoms[j]) for i in range(20) for j in range(i)]
        assert min(gaps) >= 4.0


def test_polygons_are_convex_and_centred() -> None:
    sc = generate(15, 0.4, "polygon", seed=5)
    for o in sc.objects:
        poly = shapely.Polygon(o.shape.points)
        assert poly.convex_hull.area == pytest.approx(poly.area, rel=1e-9)
        assert np.allclose(
            np.asarray(poly.centroid.coords)[0], 0.0, atol=1e-6 * math.sqrt(poly.area)
        )
        assert 3 <= len(o.shape.points) <= 8


def test_generated_scene_is_plannable() -> None:
    sc = generate(8, 0.3, "mixed", seed=4)
    result = plan(sc, planner="greedy", seed=0, time_limit=5.0)
    assert result.plan is not None
    assert validate(result.plan).valid


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"n": 7, "density": 1.2}, "covering the whole workspace"),
        ({"n": 50, "density": 0.9}, "above 0.85"),
        ({"n": 1, "density": 0.8}, "too large for the 1000 x 1000 workspace"),
        ({"n": 7, "density": 0.68}, "cannot cover more than 0.669"),
        ({"n": 4, "density": 0.7, "clearance": 100.0}, "with this clearance cannot cover"),
        ({"n": 1, "density": 0.5, "shape": "rectangle", "aspect": (20.0, 20.0)}, "too large"),
        (
            {"n": 2, "density": 0.5, "width": 100.0, "height": 2000.0},
            "too large for the 100 x 2000",
        ),
    ],
)
def test_unreachable_densities_raise_at_once(kwargs: dict, reason: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(InputError) as info:
        generate(**kwargs)
    assert time.perf_counter() - t0 < 5.0
    assert info.value.field == "density"
    assert reason in info.value.message


def test_hard_density_fails_after_bounded_search() -> None:
    # 7 discs of diameter 381 in a 2000 x 500 strip: one zig-zag row would need 2550 of length,
    # which no quick check knows, so the search has to give up by itself.
    t0 = time.perf_counter()
    with pytest.raises(InputError) as info:
        generate(7, 0.8, "circle", width=2000.0, height=500.0)
    assert time.perf_counter() - t0 < 10.0
    assert (
        info.value.field == "density"
        and "could not arrange 7 circle objects" in info.value.message
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n": 0, "density": 0.3}, "n"),
        ({"n": 2.5, "density": 0.3}, "n"),
        ({"n": 5, "density": 0.3, "shape": "star"}, "shape"),
        ({"n": 5, "density": -0.1}, "density"),
        ({"n": 5, "density": float("nan")}, "density"),
        ({"n": 5, "density": 0.3, "width": 0.0}, "width"),
        ({"n": 5, "density": 0.3, "height": float("inf")}, "height"),
        ({"n": 5, "density": 0.3, "aspect": (0.5, 2.0)}, "aspect"),
        ({"n": 5, "density": 0.3, "aspect": (3.0, 2.0)}, "aspect"),
        ({"n": 5, "density": 0.3, "clearance": -1.0}, "clearance"),
    ],
)
def test_bad_arguments(kwargs: dict, field: str) -> None:
    with pytest.raises(InputError) as info:
        generate(**kwargs)
    assert info.value.field == field


def test_disc_density_limits() -> None:
    # n = 4 and 9 are square grids (pi / 4); n = 5 adds the centre of a 2 x 2 grid.
    assert disc_density_limit(4) == pytest.approx(math.pi / 4)
    assert disc_density_limit(9) == pytest.approx(math.pi / 4)
    r5 = (math.sqrt(2) / 2) / (2 * (1 + math.sqrt(2) / 2))
    assert disc_density_limit(5) == pytest.approx(5 * math.pi * r5**2)
    assert disc_density_limit(1000) == 0.85


@settings(max_examples=15, deadline=None)
@given(
    n=st.integers(1, 12),
    density=st.floats(0.05, 0.4),
    shape=st.sampled_from(SHAPES),
    seed=st.integers(0, 2**32 - 1),
)
def test_any_moderate_request_gives_a_well_formed_scene(
    n: int, density: float, shape: str, seed: int
) -> None:
    try:
        scene = generate(n, density, shape, seed=seed)
    except InputError as exc:
        # A few elongated shapes holding a large share of the plane cannot fit at any
        # heading: refused with a clear --density message (tested above), nothing to check.
        assert "too large for the" in str(exc)
        assume(False)
    check_scene(scene, density, n)
