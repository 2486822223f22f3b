"""Footprint fits and accuracy measures on synthetic outlines (no images)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from rearrange.geometry import Rectangle
from rearrange.perceive.accuracy import accuracy
from rearrange.perceive.fit import _sample, fit_rectangle
from rearrange.perceive.render import world_outline
from rearrange.scene import Scene


def _outline(shape: Rectangle, x: float, y: float, t: float, rng: np.random.Generator
             ) -> np.ndarray:
    ring = shapely.segmentize(shapely.Polygon(world_outline(shape, x, y, t)), 1.0)
    pts = np.asarray(ring.exterior.coords)[:-1]  # a point a unit, like a traced image edge
    return pts + rng.normal(0.0, 0.15, size=pts.shape)


@pytest.mark.parametrize("goal_theta", [17.0, 46.0, 133.0])
def test_near_square_rectangle_keeps_its_long_side_in_both_views(goal_theta: float) -> None:
    # Sides 3 % apart: which side the minimum rectangle lists first is up to noise in each view;
    # the joint fit must not average the two into a square turned half-way.
    rng = np.random.default_rng(int(goal_theta))
    sh = Rectangle(type="rectangle", width=113.6, height=110.0)
    views = (_outline(sh, 100, 100, 0.0, rng), _outline(sh, 300, 200, goal_theta, rng))
    f = fit_rectangle(views, px=2.0)
    assert abs(f.shape["width"] - 113.6) < 1.0 and abs(f.shape["height"] - 110.0) < 1.0
    for pose, want in zip(f.poses, (0.0, goal_theta), strict=True):
        d = (pose[2] - want) % 180.0
        assert min(d, 180.0 - d) < 1.0


def test_near_square_rectangle_traced_from_an_image_is_not_made_a_square() -> None:
    # Real outlines where the old fit, started from the minimum rectangles, settled on a square
    # between the two views' headings (a 90 degree heading error).
    data = json.loads((Path(__file__).parent / "data" / "near_square_views.json").read_text())
    views = (_sample(np.asarray(data["start"])), _sample(np.asarray(data["goal"])))
    f = fit_rectangle(views, px=2.0)
    truth = data["truth"]
    assert abs(f.shape["width"] - truth["width"]) < 1.0
    assert abs(f.shape["height"] - truth["height"]) < 1.0
    for pose, want in zip(f.poses, (truth["start_theta"], truth["goal_theta"]), strict=True):
        d = (pose[2] - want) % 180.0
        assert min(d, 180.0 - d) < 1.0


def test_polygon_seen_as_a_rectangle_has_no_half_turn_heading_error() -> None:
    poly = {"type": "polygon", "points": [[-98, -33], [-96, 31], [80, 34], [113, -29]]}
    rect = {"type": "rectangle", "width": 200, "height": 64}

    def one(shape: dict, goal_theta: float) -> Scene:
        return Scene.from_dict({
            "workspace": {"xmin": 0, "ymin": 0, "xmax": 1000, "ymax": 1000},
            "objects": [{"id": 1, "shape": shape, "start": {"x": 300, "y": 300, "theta": 0},
                         "goal": {"x": 600, "y": 600, "theta": goal_theta}}],
        })

    true = one(poly, 30.0)
    # The same rectangle footprint, its goal heading written half a turn round.
    a = accuracy(one(rect, 30.0), true)
    b = accuracy(one(rect, 210.0), true)
    assert a.heading_errors == pytest.approx(b.heading_errors, abs=1e-6)
    assert max(b.heading_errors) < 2.0
