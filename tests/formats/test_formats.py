"""Importers of foreign formats: TRLB pairs, heteTORO instances, the paper's tables."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from rearrange import InputError, Scene, example_scene, plan, validate
from rearrange.formats import convert

FORMATS = Path(__file__).parent.parent / "data" / "formats"


def poses(scene: Scene, which: str) -> list[tuple[float, float, float]]:
    return [getattr(o, which).as_tuple() for o in scene.objects]


def write(tmp: Path, name: str, content: Any) -> Path:
    path = tmp / name
    path.write_text(content if isinstance(content, str) else json.dumps(content), encoding="utf-8")
    return path


def error_of(paths: list[Path], **kwargs: Any) -> str:
    with pytest.raises(InputError) as info:
        convert(paths, **kwargs)
    return str(info.value)


# ---- TRLB ---------------------------------------------------------------------------------------


def test_trlb_discs_exact() -> None:
    sc = convert([FORMATS / "trlb_disc_start.json", FORMATS / "trlb_disc_goal.json"])
    assert sc.name == "trlb_disc_start-to-trlb_disc_goal"
    assert (sc.workspace.xmin, sc.workspace.ymin, sc.workspace.xmax, sc.workspace.ymax) == (
        0,
        0,
        200,
        100,
    )
    assert sc.ids == (0, 1, 2)
    assert all(o.shape.type == "circle" and o.shape.radius == 10 for o in sc.objects)
    assert poses(sc, "start") == [(20, 20, 0), (50.5, 30.25, 0), (180, 80, 0)]
    assert poses(sc, "goal") == [(30, 70, 0), (100, 50, 0), (160.125, 20, 0)]


def test_trlb_sticks_radians_to_degrees() -> None:
    sc = convert(
        [FORMATS / "trlb_stick_start.json", FORMATS / "trlb_stick_goal.json"], name="sticks"
    )
    assert sc.name == "sticks"
    assert all(
        o.shape.type == "rectangle" and (o.shape.width, o.shape.height) == (40, 10)
        for o in sc.objects
    )
    assert poses(sc, "start") == [(25, 25, 0), (70, 50, 90.0)]
    assert poses(sc, "goal") == [(50, 80, 180.0), (30, 50, math.degrees(0.25))]
    # Length lies along the heading: the stick turned by 90 degrees is 10 wide and 40 tall.
    xmin, ymin, xmax, ymax = sc.start_footprints[1].bounds
    assert xmax - xmin == pytest.approx(10) and ymax - ymin == pytest.approx(40)


def test_trlb_shape_inferred_from_size_keys(tmp_path: Path) -> None:
    base = {"Workspace_Width": 100, "Workspace_Height": 100}
    a = write(tmp_path, "a.json", {**base, "Object_Radius": 5, "point_list": [[10, 10]]})
    b = write(tmp_path, "b.json", {**base, "Object_Radius": 5, "point_list": [[90, 90]]})
    sc = convert([a, b])
    assert sc.objects[0].shape.type == "circle" and poses(sc, "goal") == [(90, 90, 0)]


# ---- heteTORO -----------------------------------------------------------------------------------


def test_hetetoro_exact() -> None:
    sc = convert([FORMATS / "hetetoro.json"])
    assert sc.name == "hetetoro"
    assert (sc.workspace.xmax, sc.workspace.ymax) == (300, 200)
    assert sc.ids == (0, 1, 2)
    shapes = [(o.shape.type, o.shape.width, o.shape.height) for o in sc.objects]
    assert shapes == [("rectangle", 60, 20), ("ellipse", 40, 20), ("ellipse", 30, 30)]
    assert poses(sc, "start") == [(50, 50, 0), (150, 100, 45.0), (250, 40, 0)]
    assert poses(sc, "goal") == [(250, 150, 90.0), (60, 150, 0), (150.5, 60.25, math.degrees(3.0))]
    # "disc" is an ellipse with its length along the heading: at 45 degrees its box is square.
    xmin, ymin, xmax, ymax = sc.start_footprints[1].bounds
    assert xmax - xmin == pytest.approx(ymax - ymin, rel=1e-6)
    assert xmax - xmin == pytest.approx(2 * math.sqrt((20**2 + 10**2) / 2), rel=1e-3)


# ---- the paper's tables -------------------------------------------------------------------------


def same_objects(a: Scene, b: Scene) -> None:
    assert a.ids == b.ids
    assert [o.shape for o in a.objects] == [o.shape for o in b.objects]
    assert poses(a, "start") == poses(b, "start")
    assert poses(a, "goal") == poses(b, "goal")
    assert a.workspace == b.workspace


def test_paper_tables_two_files_rebuild_the_example() -> None:
    sc = convert([FORMATS / "paper_table2.txt", FORMATS / "paper_table3.txt"])
    same_objects(sc, example_scene())
    assert sc.name == "paper_table2-paper_table3"
    # Degrees are kept as printed (Table 2 row 3: theta0 = -80; Table 3 row 5 is object 4).
    assert sc.objects[2].start.theta == -80 and sc.objects[3].goal.as_tuple() == (75, 168, -89)


@pytest.mark.parametrize("files", [["paper_tables.txt"], ["paper_table2.md", "paper_table3.txt"]])
def test_paper_tables_wide_file_and_markdown(files: list[str]) -> None:
    same_objects(convert([FORMATS / f for f in files]), example_scene())


def test_table_exported_by_a_spreadsheet(tmp_path: Path) -> None:
    # Byte-order mark, CRLF line ends, commas, a comment: what a spreadsheet's CSV looks like.
    text = (FORMATS / "paper_tables.txt").read_text().replace("  ", ",").replace("\n", "\r\n")
    path = tmp_path / "tables.csv"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    same_objects(convert([path]), example_scene())


def test_tables_take_shapes_and_workspace_from_a_scene(tmp_path: Path) -> None:
    shapes = Scene.from_dict(
        {
            "workspace": {"xmin": -50, "ymin": 0, "xmax": 50, "ymax": 40},
            "clearance": 1,
            "units": "mm",
            "objects": [
                {
                    "id": "cup",
                    "shape": {"type": "circle", "radius": 4},
                    "start": {"x": 0, "y": 5},
                    "goal": {"x": 0, "y": 5},
                },
                {
                    "id": 7,
                    "shape": {"type": "rectangle", "width": 10, "height": 6},
                    "start": {"x": 20, "y": 20},
                    "goal": {"x": 20, "y": 20},
                },
            ],
        }
    )
    table = write(tmp_path, "t.txt", "7, -30, 10, 15, 30, 30, 0\ncup, 10, 10, 0, -40, 30, 0\n")
    sc = convert([table], shapes=shapes)
    assert sc.ids == (7, "cup")
    assert sc.objects[1].shape == shapes.objects[0].shape
    assert poses(sc, "start") == [(-30, 10, 15), (10, 10, 0)]
    assert poses(sc, "goal") == [(30, 30, 0), (-40, 30, 0)]
    assert (sc.workspace, sc.clearance, sc.units) == (shapes.workspace, 1, "mm")


def test_unknown_id_asks_for_shapes(tmp_path: Path) -> None:
    table = write(tmp_path, "t.txt", "1 96 161 -4 168 164 0\n9 50 50 0 60 60 0\n")
    msg = error_of([table])
    assert msg.startswith(f"{table}: line 2: ID 9 has no shape in the bundled example")


# ---- converted scenes are usable ----------------------------------------------------------------


@pytest.mark.parametrize(
    "files",
    [
        ["trlb_disc_start.json", "trlb_disc_goal.json"],
        ["trlb_stick_start.json", "trlb_stick_goal.json"],
        ["hetetoro.json"],
    ],
)
def test_converted_scenes_round_trip_and_plan(files: list[str], tmp_path: Path) -> None:
    sc = convert([FORMATS / f for f in files])
    sc.save(tmp_path / "scene.json")
    assert Scene.load(tmp_path / "scene.json") == sc
    result = plan(sc, planner="greedy", seed=0, time_limit=5.0)
    assert result.plan is not None
    assert validate(result.plan).valid


def test_native_scene_passes_through(tmp_path: Path) -> None:
    example_scene().save(tmp_path / "ex.json")
    sc = convert([tmp_path / "ex.json"], name="renamed")
    assert sc.name == "renamed"
    same_objects(sc, example_scene())


# ---- bad files ----------------------------------------------------------------------------------

DISC = {
    "Object_Radius": 10,
    "Object_Shape": "disc",
    "Workspace_Width": 100,
    "Workspace_Height": 100,
    "point_list": [[20, 20], [60, 60]],
}
STICK = {
    "Object_Length": 40,
    "Object_Width": 10,
    "Object_Shape": "cuboid",
    "Workspace_Width": 100,
    "Workspace_Height": 100,
    "point_list": [[30, 30, 0], [60, 70, 0]],
}
HETE_OBJ = {
    "Object_Shape": "cuboid",
    "Object_Length": 20,
    "Object_Width": 10,
    "initial_pose": [20, 20, 0],
    "goal_pose": [70, 70, 0],
}


def hete(**changes: Any) -> dict[str, Any]:
    return {
        "Workspace_Width": 100,
        "Workspace_Height": 100,
        "object_list": [{**HETE_OBJ, **changes}],
    }


@pytest.mark.parametrize(
    ("start", "goal", "bad", "expected"),
    [
        (
            {**DISC, "point_list": [[20, 20], ["a", 2]]},
            DISC,
            "start",
            "point_list[1]: expected [x, y] numbers",
        ),
        (
            DISC,
            {**DISC, "point_list": [[20, 20, 0.5], [60, 60]]},
            "goal",
            "point_list[0]: expected [x, y] numbers",
        ),
        (DISC, {**DISC, "point_list": [[20, 20]]}, "goal", "point_list: has 1 objects but"),
        (DISC, {**DISC, "Object_Radius": 11}, "goal", "Object_Radius: is 11 but"),
        (DISC, {**DISC, "Workspace_Width": 120}, "goal", "Workspace_Width: is 120 but"),
        (DISC, STICK, "goal", "Object_Shape: holds sticks but"),
        ({**DISC, "Object_Raduis": 10}, DISC, "start", "Object_Raduis: unknown field"),
        (
            {**DISC, "number_of_objects": 3},
            DISC,
            "start",
            "number_of_objects: is 3 but point_list has 2",
        ),
        ({**DISC, "Object_Radius": -1}, DISC, "start", "Object_Radius: must be > 0"),
        (
            {**DISC, "Object_Shape": "sphere"},
            DISC,
            "start",
            "Object_Shape: must be 'disc' or 'cuboid'",
        ),
        (
            DISC,
            {**DISC, "point_list": [[20, 20], [35, 20]]},
            "goal",
            "point_list[1]: overlaps objects[0]",
        ),
        (
            {**DISC, "point_list": [[5, 20], [60, 60]]},
            DISC,
            "start",
            "point_list[0]: footprint lies outside the workspace",
        ),
        (
            {**STICK, "point_list": [[30, 30], [60, 70, 0]]},
            STICK,
            "start",
            "point_list[0]: expected [x, y, theta] numbers",
        ),
        (
            {**DISC, "Workspace_Height": float("nan")},
            DISC,
            "start",
            "Workspace_Height: must be a finite",
        ),
        (
            {**DISC, "Workspace_Width": 2e9, "point_list": [[20, 20], [60, 60]]},
            {**DISC, "Workspace_Width": 2e9},
            "start",
            "Workspace_Width: must be <= 1e+09",
        ),
    ],
)
def test_bad_trlb_pairs(tmp_path: Path, start: Any, goal: Any, bad: str, expected: str) -> None:
    paths = [write(tmp_path, "start.json", start), write(tmp_path, "goal.json", goal)]
    culprit = paths[0] if bad == "start" else paths[1]
    assert error_of(paths).startswith(f"{culprit}: {expected}")


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (
            hete(Object_Shape="tetris_T"),
            'object_list[0].Object_Shape: "tetris_T" cannot be imported',
        ),
        (hete(goal_pose=[70, 70]), "object_list[0].goal_pose: expected [x, y, theta] numbers"),
        (hete(Object_Length=0), "object_list[0].Object_Length: must be > 0"),
        (hete(Object_Width="wide"), "object_list[0].Object_Width: must be a finite number"),
        (
            hete(initial_pose=[3, 20, 0]),
            "object_list[0].initial_pose: footprint lies outside the workspace",
        ),
        (hete(colour="red"), "object_list[0].colour: unknown field"),
        ({**hete(), "number_of_objects": 2}, "number_of_objects: is 2 but object_list has 1"),
        (
            {
                **hete(),
                "object_list": [
                    HETE_OBJ,
                    {**HETE_OBJ, "initial_pose": [70, 20, 0], "goal_pose": [75, 72, 0.1]},
                ],
            },
            "object_list[1].goal_pose: overlaps objects[0]",
        ),
        (
            {k: v for k, v in hete().items() if k != "Workspace_Height"},
            "Workspace_Height: required field",
        ),
        ({**hete(), "object_list": [[1, 2]]}, "object_list[0]: must be an object"),
    ],
)
def test_bad_hetetoro(tmp_path: Path, data: Any, expected: str) -> None:
    path = write(tmp_path, "inst.json", data)
    assert error_of([path]).startswith(f"{path}: {expected}")


TABLE2 = (FORMATS / "paper_table2.txt").read_text()


@pytest.mark.parametrize(
    ("start", "goal", "bad", "expected"),
    [
        (TABLE2 + "8 1 2 x\n", None, "start", "line 9: expected numbers after the ID, got 'x'"),
        ("1 96 abc -4\n", None, "start", "line 1: expected numbers after the ID, got 'abc'"),
        ("ID x y theta\n7\n", None, "start", "line 2: expected numbers after the ID, got none"),
        (TABLE2 + "1 96 161 -4\n", None, "start", "line 9: ID 1 appears twice (also line 2)"),
        ("1 2 3 4 5\n", None, "start", "line 1: expected 'ID x y theta' (4 columns)"),
        (
            "1 2 3 4\n2 2 3 4 5 6 7\n",
            None,
            "start",
            "line 2: has 7 columns but the rows above have 4",
        ),
        (TABLE2, "1 168 164 0\n", "goal", "ID 2 is missing"),
        ("1 96 161 -4\n", "1 168 164 0\n2 229 164 0\n", "goal", "line 2: ID 2 is not in"),
        (TABLE2, "", "goal", "is empty"),
        ("ID x y theta\n", "1 168 164 0\n", "start", "no rows of 'ID x y theta' found"),
        (
            "1 96 161 -4\n2 97 161 -4\n",
            "1 168 164 0\n2 229 164 0\n",
            "start",
            "line 2: overlaps objects[0]",
        ),
        (
            "1 96 161 -4 168 164 0\n2 210 186 22 168 170 0\n",
            None,
            "start",
            "line 2: overlaps objects[0]",
        ),
        ("1 96 161 -4\n", None, "start", "holds only one pose per object"),
        ("1 96 161 -4 1 1 1\n", "1 168 164 0\n", "start", "has start and goal columns already"),
    ],
)
def test_bad_tables(tmp_path: Path, start: str, goal: str | None, bad: str, expected: str) -> None:
    paths = [write(tmp_path, "start.txt", start)]
    if goal is not None:
        paths.append(write(tmp_path, "goal.txt", goal))
    culprit = paths[0] if bad == "start" else paths[1]
    assert error_of(paths).startswith(f"{culprit}: {expected}")


def test_bad_file_sets(tmp_path: Path) -> None:
    disc = write(tmp_path, "d.json", DISC)
    table = write(tmp_path, "t.txt", "1 96 161 -4\n")
    assert error_of([disc]).startswith(f"{disc}: point_list: a TRLB arrangement is one half")
    assert error_of([disc, table]).startswith(f"{table}: is a table of poses, but {disc} is a TRLB")
    assert error_of([disc, disc, disc]).startswith("3 files given")
    assert error_of([]).startswith("no input files")
    inst = write(tmp_path, "h.json", hete())
    assert error_of([inst, inst]).startswith(f"{inst}: a heteTORO instance is a whole instance")
    assert error_of([tmp_path / "missing.json"]) == f"{tmp_path / 'missing.json'}: no such file"
    broken = write(tmp_path, "broken.json", '{"point_list": [')
    assert error_of([broken]).startswith(f"{broken}: not valid JSON (line 1")
    other = write(tmp_path, "other.json", {"points": []})
    assert error_of([other]).startswith(f"{other}: (top level): unknown format")
