"""``rearrange perceive``: scenes from top-down images drawn by the project's own renderer."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rearrange import plan, validate
from rearrange.errors import InputError
from rearrange.perceive import Conditions, perceive, render_pair
from rearrange.perceive.accuracy import accuracy
from rearrange.perceive.render import TABLE
from rearrange.scene import Scene

EXE = str(Path(sys.executable).parent / "rearrange")
SIZE = 360  # px: small images keep every test to a few seconds
MODERATE = Conditions(
    noise=4.0, blur=0.8, light=0.3, shadow=0.35, texture=6.0, shading=0.06, jpeg=85
)


def scene(
    objects: list[tuple[dict[str, Any], tuple[float, ...], tuple[float, ...]]],
    workspace: tuple[float, float, float, float] = (0, 0, 300, 300),
) -> Scene:
    return Scene.from_dict(
        {
            "workspace": dict(zip(("xmin", "ymin", "xmax", "ymax"), workspace, strict=True)),
            "objects": [
                {
                    "id": k + 1,
                    "shape": sh,
                    "start": dict(zip("xy", s[:2], strict=True), theta=s[2]),
                    "goal": dict(zip("xy", g[:2], strict=True), theta=g[2]),
                }
                for k, (sh, s, g) in enumerate(objects)
            ],
        }
    )


RECT = {"type": "rectangle", "width": 60, "height": 30}
CIRCLE = {"type": "circle", "radius": 22}
ELLIPSE = {"type": "ellipse", "width": 64, "height": 34}
POLY = {"type": "polygon", "points": [[-30, -18], [28, -22], [34, 10], [-4, 26], [-26, 14]]}

KIND_SCENES = {
    "rectangle": scene(
        [
            (RECT, (70, 80, 20), (220, 230, -35)),
            (RECT, (200, 90, 100), (80, 210, 5)),
            (RECT, (150, 220, -60), (200, 120, 170)),
        ]
    ),
    "circle": scene(
        [
            (CIRCLE, (60, 60, 0), (240, 240, 0)),
            (CIRCLE, (160, 160, 0), (60, 240, 0)),
            (CIRCLE, (240, 70, 0), (150, 80, 0)),
        ]
    ),
    "ellipse": scene(
        [
            (ELLIPSE, (70, 80, 30), (220, 230, -60)),
            (ELLIPSE, (210, 90, 80), (80, 210, 10)),
            (ELLIPSE, (150, 220, -20), (200, 110, 135)),
        ]
    ),
    "polygon": scene(
        [
            (POLY, (70, 80, 30), (220, 230, -150)),
            (POLY, (210, 90, 200), (80, 210, 10)),
            (POLY, (150, 220, -80), (190, 110, 95)),
        ]
    ),
}


def check(
    perceived: Scene,
    true: Scene,
    pos_tol: float = 0.005,
    head_tol: float = 2.0,
    iou_min: float = 0.95,
) -> None:
    acc = accuracy(perceived, true)
    assert acc.found == acc.matched == acc.true_objects == perceived.n
    assert acc.kind_right == acc.true_objects
    width = true.workspace.width
    assert max(acc.position_errors) < pos_tol * width
    assert not acc.heading_errors or max(acc.heading_errors) < head_tol
    assert min(acc.ious) > iou_min


def run(sc: Scene, conditions: Conditions | str = "clean", seed: int = 0, **kw: Any) -> Any:
    a, b = render_pair(sc, conditions, seed=seed, size=SIZE, **kw)
    ws = sc.workspace
    return perceive(np.asarray(a), np.asarray(b), workspace=(ws.xmin, ws.ymin, ws.xmax, ws.ymax))


@pytest.mark.parametrize("kind", sorted(KIND_SCENES))
def test_round_trip_clean(kind: str) -> None:
    res = run(KIND_SCENES[kind])
    check(res.scene, KIND_SCENES[kind])
    assert res.warnings == ()


@pytest.mark.parametrize("kind", sorted(KIND_SCENES))
def test_round_trip_noise_blur_jpeg_shadows(kind: str) -> None:
    res = run(KIND_SCENES[kind], MODERATE, seed=3)
    check(res.scene, KIND_SCENES[kind], iou_min=0.93)


def test_shape_is_one_for_both_views_and_conventions_hold() -> None:
    res = run(KIND_SCENES["rectangle"], MODERATE, seed=1)
    for o in res.scene.objects:
        assert o.shape.type == "rectangle"
        assert o.shape.width >= o.shape.height  # width is the long side
        assert -90 < o.start.theta <= 90 and -90 < o.goal.theta <= 90
    circles = run(KIND_SCENES["circle"]).scene
    assert all(o.start.theta == 0 == o.goal.theta for o in circles.objects)


def test_ids_follow_reading_order_of_the_start_image() -> None:
    res = run(KIND_SCENES["circle"])
    ys = [(-o.start.y, o.start.x) for o in res.scene.objects]
    assert ys == sorted(ys)
    assert [o.id for o in res.scene.objects] == [1, 2, 3]


def test_touching_objects_are_separated() -> None:
    # Two rectangles side by side (shared edge) and two circles that touch at a point.
    sc = scene(
        [
            ({"type": "rectangle", "width": 60, "height": 40}, (100, 150, 0), (80, 60, 30)),
            ({"type": "rectangle", "width": 60, "height": 40}, (160, 150, 0), (220, 220, 0)),
            ({"type": "circle", "radius": 25}, (100, 235, 0), (200, 70, 0)),
            ({"type": "circle", "radius": 25}, (150, 235, 0), (70, 230, 0)),
        ]
    )
    res = run(sc, MODERATE, seed=2)
    check(res.scene, sc, iou_min=0.9)


def test_same_colour_touching_objects_split_at_their_neck() -> None:
    # Same colour, different sizes (identical objects could not be told apart between images).
    sc = scene(
        [
            (CIRCLE, (100, 150, 0), (80, 60, 0)),
            ({"type": "circle", "radius": 16}, (138, 150, 0), (220, 220, 0)),
        ]
    )
    same = {1: (60.0, 90.0, 200.0), 2: (60.0, 90.0, 200.0)}
    res = run(sc, "clean", colours=same)
    assert res.scene.n == 2
    check(res.scene, sc, iou_min=0.9)


def test_object_of_nearly_the_table_colour_is_found() -> None:
    close = (TABLE[0] + 18, TABLE[1] + 20, TABLE[2] + 2)  # about 27 levels from the table
    sc = KIND_SCENES["rectangle"]
    cols = {1: close, 2: (40.0, 120.0, 60.0), 3: (150.0, 40.0, 40.0)}
    cond = Conditions(noise=2.0, blur=0.6, light=0.2, texture=3.0, jpeg=90)
    res = run(sc, cond, seed=4, colours=cols)
    check(res.scene, sc, iou_min=0.9)


@pytest.mark.parametrize("kind", ["rectangle", "circle"])
def test_dark_object_of_the_table_hue_is_not_taken_for_a_shadow(kind: str) -> None:
    # The table's own hue at 58 % of its brightness: inside the shadow segment, so only the
    # second pass (a dark region its shadow shift does not explain) finds it, under shadows.
    dark = (TABLE[0] * 0.58, TABLE[1] * 0.58, TABLE[2] * 0.58)
    sc = KIND_SCENES[kind]
    cols = {1: dark, 2: (40.0, 120.0, 60.0), 3: (150.0, 40.0, 40.0)}
    res = run(sc, MODERATE, seed=2, colours=cols)
    assert not res.warnings
    # Outlined at its sharp edge, not at its own shadow's soft rim: the targets of the others.
    check(res.scene, sc)


def test_near_touching_objects_keep_their_own_outlines() -> None:
    # A gap of about one pixel between two ellipses of different colours: each outline is
    # unmixed from the other's colour, neither reaches across the gap.
    el = {"type": "ellipse", "width": 90, "height": 76}
    sc = scene([(el, (100, 150, 90), (80, 80, 20)), (el | {"width": 92}, (177, 150, 90),
                                                        (215, 215, 60))])
    cols = {1: (40.0, 110.0, 50.0), 2: (90.0, 130.0, 230.0)}
    res = run(sc, MODERATE, seed=5, colours=cols)
    # The gap's pixels taken for either object put a centre 0.18 units off and the IoU at 0.994.
    check(res.scene, sc, pos_tol=0.0004, head_tol=1.0, iou_min=0.996)


def test_touching_objects_of_two_colours_split_without_an_edge_seed() -> None:
    # Two long rectangles of near hues touching along a side (an L): the colour split finds
    # both even where the edge between them is too weak for the seeds.
    bar = {"type": "rectangle", "width": 150, "height": 46}
    sc = scene([(bar, (110, 120, 0), (90, 60, 0)), (bar, (162, 218.6, 90), (200, 200, 30))])
    cols = {1: (60.0, 110.0, 200.0), 2: (95.0, 60.0, 160.0)}
    res = run(sc, MODERATE, seed=6, colours=cols)
    assert res.scene.n == 2
    check(res.scene, sc, iou_min=0.93)


def test_shadows_alone_add_no_region() -> None:
    from rearrange.perceive.segment import segment

    sc = KIND_SCENES["polygon"]
    strong = Conditions(noise=4.0, blur=0.8, light=0.3, shadow=0.55, texture=6.0, jpeg=85)
    for im in render_pair(sc, strong, seed=1, size=SIZE):
        assert len(segment(np.asarray(im)).regions) == sc.n


def test_workspace_maps_left_edge_to_xmin_and_top_row_to_ymax() -> None:
    ws = (-0.4, 0.2, 0.2, 0.8)  # metres, off the origin
    s = 0.6 / 300
    sc = scene(
        [
            (
                {"type": "rectangle", "width": 60 * s, "height": 30 * s},
                (-0.3, 0.7, 10),
                (0.1, 0.3, 0),
            ),
            ({"type": "circle", "radius": 20 * s}, (0.1, 0.3, 0), (-0.3, 0.7, 0)),
        ],
        workspace=ws,
    )
    res = run(sc, "clean")
    check(res.scene, sc)
    top = res.scene.objects[0]  # near the top-left corner of the start image: y large, x small
    assert top.shape.type == "rectangle"
    assert abs(top.start.x + 0.3) < 0.003 and abs(top.start.y - 0.7) < 0.003
    # Without a workspace the scene is in pixels, y up from the bottom row.
    a, b = render_pair(sc, "clean", size=SIZE)
    px = perceive(np.asarray(a), np.asarray(b)).scene
    assert px.units == "px" and px.workspace.xmax == SIZE and px.workspace.ymax == SIZE
    first = px.objects[0]
    assert abs(first.start.x - 0.1 / 0.6 * SIZE) < 1.0
    assert abs(first.start.y - (0.7 - 0.2) / 0.6 * SIZE) < 1.0
    # A calibration in units per pixel scales the whole scene.
    cal = perceive(np.asarray(a), np.asarray(b), scale=s * 300 / SIZE, units="m").scene
    assert cal.units == "m" and math.isclose(cal.workspace.xmax, 0.6)


def test_perceived_scene_plans_and_the_plan_validates() -> None:
    # A cycle of goals (each goal is the next object's start): the plan needs a buffer move.
    sc = scene(
        [
            (RECT, (70, 80, 20), (150, 150, 60)),
            (CIRCLE, (150, 150, 0), (230, 230, 0)),
            (ELLIPSE, (230, 230, 45), (70, 230, 0)),
            (POLY, (70, 230, 0), (70, 80, 30)),
        ]
    )
    res = run(sc, MODERATE, seed=5)
    result = plan(res.scene, seed=0, time_limit=None, iterations=5)
    assert result.plan is not None
    assert validate(result.plan).valid


def test_unmatched_object_is_left_out_with_a_warning() -> None:
    sc = KIND_SCENES["circle"]
    a, _ = render_pair(sc, "clean", size=SIZE)
    two = Scene.from_dict({**sc.to_dict(), "objects": sc.to_dict()["objects"][:2]})
    _, b = render_pair(two, "clean", size=SIZE)
    res = perceive(np.asarray(a), np.asarray(b), workspace=(0, 0, 300, 300))
    assert res.scene.n == 2
    assert len(res.warnings) == 1 and "no match in the goal image" in res.warnings[0]


def test_renderer_is_seeded() -> None:
    a1, b1 = render_pair(KIND_SCENES["polygon"], MODERATE, seed=7, size=120)
    a2, b2 = render_pair(KIND_SCENES["polygon"], MODERATE, seed=7, size=120)
    a3, _ = render_pair(KIND_SCENES["polygon"], MODERATE, seed=8, size=120)
    assert np.array_equal(np.asarray(a1), np.asarray(a2))
    assert np.array_equal(np.asarray(b1), np.asarray(b2))
    assert not np.array_equal(np.asarray(a1), np.asarray(a3))


def test_sizes_that_differ_are_bad_input() -> None:
    a, _ = render_pair(KIND_SCENES["circle"], size=SIZE)
    _, b = render_pair(KIND_SCENES["circle"], size=SIZE // 2)
    with pytest.raises(InputError, match="differs from the start image"):
        perceive(np.asarray(a), np.asarray(b))


# ---- through the console script -------------------------------------------------------------


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, "perceive", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def images(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("img")
    a, b = render_pair(KIND_SCENES["ellipse"], MODERATE, seed=1, size=SIZE)
    a.save(d / "start.png")
    b.save(d / "goal.jpg", quality=90)
    return d / "start.png", d / "goal.jpg"


def test_cli_writes_a_scene_that_plan_accepts(images: tuple[Path, Path], tmp_path: Path) -> None:
    out = tmp_path / "scene.json"
    r = cli(
        str(images[0]),
        str(images[1]),
        "-o",
        str(out),
        "--workspace",
        "0,0,300,300",
        "--units",
        "mm",
    )
    assert r.returncode == 0, r.stderr
    assert "3 objects (3 ellipse)" in r.stdout
    doc = json.loads(out.read_text())
    assert doc["format"] == "rearrange-scene/1" and doc["units"] == "mm"
    check(Scene.from_dict(doc), KIND_SCENES["ellipse"], iou_min=0.93)
    p = subprocess.run(
        [EXE, "plan", str(out), "-o", str(tmp_path / "plan.json"), "--iterations", "5",
         "--time-limit", "60"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    v = subprocess.run(
        [EXE, "validate", str(tmp_path / "plan.json")], capture_output=True, text=True, timeout=120
    )
    assert v.returncode == 0 and v.stdout.startswith("valid")


def _bad(code: int, stderr: str, *words: str) -> None:
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for w in words:
        assert w in lines[0]


def test_cli_bad_image_exits_2_with_one_line(images: tuple[Path, Path], tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    r = cli(str(tmp_path / "missing.png"), str(images[1]), "-o", str(out))
    _bad(r.returncode, r.stderr, "missing.png", "no such file")
    assert not out.exists()


def test_cli_bad_inputs_exit_2_with_one_line(images: tuple[Path, Path], tmp_path: Path) -> None:
    # In-process (the console script costs an interpreter start per case).
    from PIL import Image
    from typer.testing import CliRunner

    from rearrange.cli import app

    runner = CliRunner()

    def call(*args: str) -> tuple[int, str]:
        res = runner.invoke(app, ["perceive", *args])
        return res.exit_code, res.stderr

    out = tmp_path / "s.json"
    start, goal = str(images[0]), str(images[1])
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    _bad(*call(start, str(text), "-o", str(out)), "notes.png", "not an image")
    small = tmp_path / "small.png"
    Image.open(images[0]).resize((SIZE // 2, SIZE // 2)).save(small)
    _bad(*call(start, str(small), "-o", str(out)), "small.png", "differs")
    blank = tmp_path / "blank.png"
    Image.new("RGB", (SIZE // 2, SIZE // 2), (178, 152, 118)).save(blank)
    _bad(*call(str(blank), str(blank), "-o", str(out)), "blank.png", "no objects found")
    _bad(*call(start, goal, "-o", str(out), "--workspace", "0,0,1"), "--workspace")
    _bad(*call(start, goal, "-o", str(out), "--workspace", "5,0,1,1"), "--workspace")
    _bad(*call(start, goal, "-o", str(out), "--scale", "-1"), "--scale")
    _bad(*call(start, goal, "-o", str(tmp_path / "scene.txt")), "--output")
    assert not out.exists()
