"""The paper's raster interpretation and fitness terms (section 2.3, Eqs. 1-3), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import rect, scene_of
from rearrange import Scene
from rearrange.api import example_scene
from rearrange.geometry import Body, Polygon
from rearrange.raster import (
    G1,
    Grid,
    Raster,
    penalty,
    phi1,
    phi2,
    phi12,
    rasterize,
)


def tiny() -> Scene:
    """4 x 4 cells of side 1: a 1x1 square ``a`` and a 2x1 bar ``b``.

    Start (row 0 is y in [0, 1]):   Goal:
        row 3: . . . .              row 3: . . b b
        row 0: a b b .              row 0: . a . .
    """
    return scene_of([rect("a", 1, 1, (0.5, 0.5), (1.5, 0.5)),
                     rect("b", 2, 1, (2.0, 0.5), (3.0, 3.5))], size=4)


def test_penalty_takes_the_first_satisfied_condition() -> None:
    # Eq. 1: 4 for two different objects, 1 when exactly one side is empty, 0 when equal.
    p = np.array([1, 0, 2, 3, 0])
    k = np.array([1, 2, 0, 4, 0])
    assert penalty(p, k).tolist() == [0, 1, 1, 4, 0]


def test_grid_has_the_default_cells_along_the_longer_side() -> None:
    sc = scene_of([rect(1, 10, 10, (20, 20), (40, 20))], size=100).replace(
        workspace={"xmin": 0, "ymin": 0, "xmax": 300, "ymax": 150})
    g = Grid.for_scene(sc)
    assert (g.rows, g.cols, g.cell) == (100, 200, 1.5)
    assert Grid.for_scene(sc, cells=10).shape == (5, 10)


def test_tiny_matrices_and_phi_by_hand() -> None:
    sc = tiny()
    r = Raster(sc, cells=4)
    expect_p = np.zeros((4, 4), dtype=int)
    expect_p[0] = [1, 2, 2, 0]
    expect_k = np.zeros((4, 4), dtype=int)
    expect_k[0, 1] = 1
    expect_k[3, 2:] = 2
    assert r.matrix.tolist() == expect_p.tolist()
    assert r.goal_matrix.tolist() == expect_k.tolist()
    # Cells: (0,0) a over empty: 1; (0,1) b over a's goal: 4; (0,2) b over empty: 1;
    # (3,2), (3,3) b's empty goal: 1 each.
    assert r.phi1 == 8 == phi1(r.matrix, r.goal_matrix)
    assert r.phi2 == pytest.approx(1 + math.sqrt(10))
    assert r.phi12 == pytest.approx(1.5 * 8 + 1 + math.sqrt(10))


def test_tiny_moves_repaint_only_what_moved() -> None:
    sc = tiny()
    r = Raster(sc, cells=4)
    before = r.phi12
    d = r.delta(1, sc.goals[1])
    r.move(1, sc.goals[1])
    # b leaves (0,1) (now a's empty goal: 1) and (0,2) (0), fills its goal: Phi1 = 1 + 1.
    assert r.phi1 == 2
    assert r.phi12 == pytest.approx(G1 * 2 + 1)
    assert d == pytest.approx(r.phi12 - before)
    r.move(0, sc.goals[0])
    assert (r.phi1, r.phi2, r.phi12) == (0, 0.0, 0.0)
    assert r.matrix.tolist() == r.goal_matrix.tolist()


def test_orientation_counts_only_through_phi1() -> None:
    # A 3x1 bar at its goal position but turned by 90 degrees, on 8 x 8 unit cells: it keeps the
    # middle cell, leaves two goal cells empty and covers two empty ones.
    sc = scene_of([rect(1, 3, 1, (3.5, 3.5, 90), (3.5, 3.5, 0))], size=8)
    r = Raster(sc, cells=8)
    assert r.phi2 == 0.0
    assert r.phi1 == 4


def test_concave_polygon_cells_by_hand() -> None:
    grid = Grid(0.0, 0.0, 1.0, 4, 4)
    body = Body(Polygon(points=((0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3))))
    cells = sorted(grid.cells(body.outline(0.0, 0.0, 0.0)).tolist())
    # An L: three cells of row 0, then column 0 of rows 1 and 2.
    assert cells == [0, 1, 2, 4, 8]


def test_footprints_off_the_grid_are_clipped() -> None:
    grid = Grid(0.0, 0.0, 1.0, 4, 4)
    square = np.array([[3.0, 3.0], [5.0, 3.0], [5.0, 5.0], [3.0, 5.0]])
    assert grid.cells(square).tolist() == [15]
    assert grid.cells(square + 10).tolist() == []


def test_cell_counts_match_areas_on_the_example() -> None:
    sc = example_scene()
    r = Raster(sc)
    cell2 = r.grid.cell**2
    for k, body in enumerate(sc.bodies):
        count = int(np.count_nonzero(r.matrix == k + 1))
        # Centre sampling misses or adds at most about one cell per cell of perimeter.
        perimeter = 2 * (body.shape.width + body.shape.height)  # type: ignore[union-attr]
        assert abs(count - body.area / cell2) <= perimeter / r.grid.cell


def test_incremental_state_matches_full_recompute_on_valid_moves() -> None:
    sc = example_scene()
    r = Raster(sc)
    lay = sc.layout()
    rng = np.random.default_rng(3)
    moved = 0
    for _ in range(300):
        k = int(rng.integers(sc.n))
        pose = np.array([*rng.uniform(20, 280, 2), rng.uniform(-180, 180)])
        if lay.first_conflict(k, pose) is not None:
            continue
        before = r.phi12
        d = r.delta(k, pose)
        lay.move(k, pose)
        r.move(k, pose)
        moved += 1
        assert r.phi12 - before == pytest.approx(d, abs=1e-9)
        full = rasterize(r.grid, sc.bodies, lay.poses)
        assert np.array_equal(full, r.matrix)
        assert r.phi1 == phi1(full, r.goal_matrix)
        assert r.phi2 == pytest.approx(phi2(lay.poses, sc.goals))
        # Valid states have no shared cells, so Phi12 splits into per-object terms.
        terms = r.base + sum(r.term(j, lay.poses[j]) for j in range(sc.n))
        assert terms == pytest.approx(r.phi12)
    assert moved > 20


def test_copy_is_independent() -> None:
    sc = tiny()
    r = Raster(sc, cells=4)
    c = r.copy()
    c.move(1, sc.goals[1])
    assert r.phi1 == 8 and c.phi1 == 2
    assert r.matrix[3].tolist() == [0, 0, 0, 0]


def test_phi12_weights() -> None:
    assert phi12(2, 3) == pytest.approx(1.5 * 2 + 3)
    assert phi12(2, 3, g1=1, g2=2) == 8
    assert Raster(example_scene(), example_scene().goals).phi12 == 0.0
