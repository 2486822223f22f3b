"""Scene schema, well-formedness checks, derived data, round trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely

from conftest import DATA, rect, scene_of
from rearrange import InputError, Scene
from rearrange.geometry import Body, Circle, Ellipse, Polygon, Pose, Rectangle, shape_area


def test_example_loads(example: Scene) -> None:
    assert example.n == 7
    assert example.ids == (1, 2, 3, 4, 5, 6, 7)
    assert example.workspace.area == 300 * 300
    assert example.min_dim == 16  # object 4 is 45 x 16
    assert example.misplaced.all()
    assert example.density == pytest.approx(
        sum(o.shape.width * o.shape.height for o in example.objects) / 90000
    )


def test_round_trip(tmp_path, example: Scene) -> None:
    path = tmp_path / "s.json"
    example.save(path)
    again = Scene.load(path)
    assert again == example
    assert json.loads(path.read_text())["format"] == "rearrange-scene/1"


def test_every_shape_kind_and_extensions() -> None:
    sc = Scene.from_dict(
        {
            "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
            "units": "mm",
            "home": {"x": 0, "y": 0},
            "clearance": 1,
            "x-note": "kept out",
            "obstacles": [
                {
                    "shape": {"type": "rectangle", "width": 10, "height": 10},
                    "pose": {"x": 50, "y": 50},
                }
            ],
            "objects": [
                {
                    "id": "c",
                    "shape": {"type": "circle", "radius": 5},
                    "start": {"x": 10, "y": 10},
                    "goal": {"x": 90, "y": 90},
                    "x-colour": "red",
                },
                {
                    "id": 2,
                    "shape": {"type": "ellipse", "width": 20, "height": 6},
                    "start": {"x": 20, "y": 80, "theta": 30},
                    "goal": {"x": 80, "y": 20},
                },
                {
                    "id": 3,
                    "shape": {"type": "polygon", "points": [[0, 0], [0, 10], [10, 0]]},
                    "start": {"x": 30, "y": 30},
                    "goal": {"x": 70, "y": 70},
                },
            ],
        }
    )
    assert [type(o.shape) for o in sc.objects] == [Circle, Ellipse, Polygon]
    assert sc.clearance == 1 and sc.home is not None
    assert sc.index == {"c": 0, 2: 1, 3: 2}


def test_ids_int_and_str_are_distinct() -> None:
    sc = scene_of([rect(1, 5, 5, (10, 10), (10, 30)), rect("1", 5, 5, (50, 50), (50, 80))])
    assert sc.index[1] == 0 and sc.index["1"] == 1


@pytest.mark.parametrize(
    "shape",
    [
        Rectangle(width=10, height=4),
        Circle(radius=3),
        Ellipse(width=8, height=2),
        Polygon(points=((0, 0), (6, 0), (6, 2), (0, 2))),
    ],
)
def test_body_bounds_and_area(shape) -> None:
    body = Body(shape)
    assert body.area == pytest.approx(shape_area(shape), rel=1e-12)  # true area, not the polygon's
    poly_area = shapely.Polygon(body.coords).area
    assert poly_area >= shape_area(shape) - 1e-9  # the polygon contains the true shape
    assert poly_area == pytest.approx(shape_area(shape), rel=2e-3)
    poses = np.array([[5.0, 7.0, 0.0], [5.0, 7.0, 37.0], [-3.0, 2.0, 90.0]])
    for pose, b in zip(poses, body.bounds(poses), strict=True):
        fp = body.footprint(Pose(x=pose[0], y=pose[1], theta=pose[2]))
        fx0, fy0, fx1, fy1 = fp.bounds
        # the polygon contains the true shape, so its box contains the exact analytic one;
        # they agree to < 0.2 %
        assert b[0] >= fx0 - 1e-9 and b[1] >= fy0 - 1e-9
        assert b[2] <= fx1 + 1e-9 and b[3] <= fy1 + 1e-9
        assert (b[2] - b[0]) == pytest.approx(fx1 - fx0, rel=2e-3)


def test_rotation_is_counter_clockwise_degrees() -> None:
    body = Body(Rectangle(width=10, height=2))
    out = body.outline(0, 0, 90)
    # width along local x becomes vertical after +90 degrees
    assert np.ptp(out[:, 0]) == pytest.approx(2) and np.ptp(out[:, 1]) == pytest.approx(10)


def test_touching_is_allowed_overlap_is_not() -> None:
    touching = scene_of([rect(1, 10, 10, (10, 10), (30, 30)), rect(2, 10, 10, (20, 10), (40, 30))])
    assert touching.n == 2
    with pytest.raises(InputError, match=r"objects\[1\]\.start: overlaps objects\[0\]"):
        scene_of([rect(1, 10, 10, (10, 10), (30, 30)), rect(2, 10, 10, (19, 10), (50, 30))])


def test_clearance_is_enforced() -> None:
    objs = [rect(1, 10, 10, (10, 10), (30, 30)), rect(2, 10, 10, (21, 10), (50, 30))]
    assert scene_of(objs, clearance=1).n == 2
    with pytest.raises(InputError, match="closer than the clearance"):
        scene_of(objs, clearance=1.5)


def test_obstacle_overlap_rejected() -> None:
    with pytest.raises(InputError, match=r"objects\[0\]\.goal: overlaps obstacles\[0\]"):
        scene_of(
            [rect(1, 10, 10, (10, 10), (50, 50))],
            obstacles=[{"shape": {"type": "circle", "radius": 5}, "pose": {"x": 52, "y": 50}}],
        )


def test_rotated_footprint_outside_workspace() -> None:
    # a 40 x 2 stick at x = 15 fits unrotated and pokes out when turned to 0 degrees near the wall
    assert scene_of([rect(1, 2, 40, (15, 50, 0), (50, 50))]).n == 1
    with pytest.raises(InputError, match=r"objects\[0\]\.start: footprint lies outside"):
        scene_of([rect(1, 2, 40, (15, 50, 90), (50, 50))])


def test_pose_same_wraps_angles() -> None:
    assert Pose(x=1, y=2, theta=359.9995).same(Pose(x=1, y=2, theta=-0.0001))
    assert not Pose(x=1, y=2, theta=10).same(Pose(x=1, y=2, theta=10.01))
    assert not Pose(x=1, y=2.002, theta=0).same(Pose(x=1, y=2))


def test_density_of_discs() -> None:
    r = 10.0
    sc = Scene.from_dict(
        {
            "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
            "objects": [
                {
                    "id": 1,
                    "shape": {"type": "circle", "radius": r},
                    "start": {"x": 50, "y": 50},
                    "goal": {"x": 50, "y": 50},
                }
            ],
        }
    )
    assert sc.density == pytest.approx(math.pi * r * r / 1e4)
    assert not sc.misplaced.any()


def test_bundled_example_matches_shared_copy() -> None:
    from rearrange import example_scene

    assert example_scene() == Scene.load(DATA / "paper-fig1.json")
