"""The bad-input corpus: every class of bad scene or plan file gets exit code 2, one line naming
the file and the field, no traceback, and an existing output file left untouched."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from conftest import DATA

EXE = str(Path(sys.executable).parent / "rearrange")


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=120)


def scene() -> dict[str, Any]:
    return json.loads((DATA / "paper-fig1.json").read_text())


def plan() -> dict[str, Any]:
    return json.loads((DATA / "paper-table4-plan.json").read_text())


def _set(path: list[Any], value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        for p in path[:-1]:
            d = d[p]
        d[path[-1]] = value

    return edit


def _delete(path: list[Any]) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        for p in path[:-1]:
            d = d[p]
        del d[path[-1]]

    return edit


SCENE_CASES: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    (
        "negative width",
        _set(["objects", 3, "shape", "width"], -1),
        "objects[3].shape.width: must be > 0",
    ),
    (
        "zero radius",
        _set(["objects", 0, "shape"], {"type": "circle", "radius": 0}),
        "objects[0].shape.radius: must be > 0",
    ),
    (
        "NaN",
        _set(["objects", 2, "start", "x"], float("nan")),
        "objects[2].start.x: must be a finite",
    ),
    ("infinity", _set(["workspace", "xmax"], float("inf")), "workspace.xmax: must be a finite"),
    (
        "absurd size",
        _set(["objects", 1, "shape", "height"], 1e300),
        "objects[1].shape.height: must be <=",
    ),
    (
        "missing field",
        _delete(["objects", 4, "goal"]),
        "objects[4].goal: required field is missing",
    ),
    ("missing workspace", _delete(["workspace"]), "workspace: required field is missing"),
    ("unknown field", _set(["objects", 0, "colour"], "red"), "objects[0].colour: unknown field"),
    ("unknown top field", _set(["wrokspace"], {}), "wrokspace: unknown field"),
    (
        "unknown shape",
        _set(["objects", 0, "shape"], {"type": "hexagon"}),
        "objects[0].shape.type: unknown shape",
    ),
    (
        "string number",
        _set(["objects", 0, "start", "y"], "abc"),
        "objects[0].start.y: must be a number",
    ),
    ("duplicate id", _set(["objects", 1, "id"], 1), "objects[1].id: duplicate id 1"),
    ("bool id", _set(["objects", 1, "id"], True), "objects[1].id"),
    (
        "overlapping goals",
        _set(["objects", 3, "goal"], {"x": 198, "y": 205, "theta": 0}),
        "objects[4].goal: overlaps objects[3]",
    ),
    (
        "overlapping starts",
        _set(["objects", 1, "start"], {"x": 97, "y": 160}),
        "objects[1].start: overlaps objects[0]",
    ),
    (
        "outside workspace",
        _set(["objects", 5, "goal"], {"x": 299, "y": 100}),
        "objects[5].goal: footprint lies outside the workspace",
    ),
    ("empty workspace", _set(["workspace", "xmax"], 0), "workspace.xmax: must be > xmin"),
    (
        "self-crossing polygon",
        _set(
            ["objects", 0, "shape"],
            {"type": "polygon", "points": [[0, 0], [10, 10], [10, 0], [0, 10]]},
        ),
        "objects[0].shape.points: polygon is not simple",
    ),
    (
        "degenerate polygon",
        _set(["objects", 0, "shape"], {"type": "polygon", "points": [[0, 0], [10, 0]]}),
        "objects[0].shape.points: a polygon needs at least 3 points",
    ),
    ("negative clearance", _set(["clearance"], -1), "clearance: must be >= 0"),
    ("wrong format", _set(["format"], "rearrange-scene/2"), "format: must be 'rearrange-scene/1'"),
    ("objects not a list", _set(["objects"], 3), "objects"),
]


@pytest.mark.parametrize("name, edit, expected", SCENE_CASES, ids=[c[0] for c in SCENE_CASES])
def test_bad_scene(
    tmp_path: Path, name: str, edit: Callable[[dict[str, Any]], None], expected: str
) -> None:
    data = scene()
    edit(data)
    bad = tmp_path / "scene.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "plan.json"
    out.write_text("keep me")
    r = run("plan", str(bad), "--planner", "greedy", "-o", str(out))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"{bad}: "), lines[0]
    assert expected in lines[0]
    assert "Traceback" not in r.stderr + r.stdout
    assert out.read_text() == "keep me"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("{not json", "not valid JSON (line 1, column 2"),
        ("", "not valid JSON"),
        ("[1, 2]", "(top level)"),
    ],
)
def test_malformed_json(tmp_path: Path, text: str, expected: str) -> None:
    bad = tmp_path / "s.json"
    bad.write_text(text)
    r = run("show", str(bad), "-o", str(tmp_path / "x.png"))
    assert r.returncode == 2
    assert r.stderr.strip().startswith(str(bad)) and expected in r.stderr
    assert not (tmp_path / "x.png").exists()


PLAN_CASES = [
    (
        "bad pose",
        _set(["actions", 0, "pick", "theta"], "x"),
        "actions[0].pick.theta: must be a number",
    ),
    (
        "missing place",
        _delete(["actions", 2, "place"]),
        "actions[2].place: required field is missing",
    ),
    ("bad to", _set(["actions", 1, "to"], "shelf"), "actions[1].to: must be 'goal' or 'buffer'"),
    ("unknown key", _set(["actions", 1, "speed"], 3), "actions[1].speed: unknown field"),
    (
        "scene error",
        _set(["scene", "objects", 0, "shape", "width"], 0),
        "scene.objects[0].shape.width: must be > 0",
    ),
    ("no scene", _delete(["scene"]), "scene: required field is missing"),
]


@pytest.mark.parametrize("name, edit, expected", PLAN_CASES, ids=[c[0] for c in PLAN_CASES])
def test_bad_plan(
    tmp_path: Path, name: str, edit: Callable[[dict[str, Any]], None], expected: str
) -> None:
    data = plan()
    edit(data)
    bad = tmp_path / "plan.json"
    bad.write_text(json.dumps(data))
    r = run("validate", str(bad))
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.strip() == f"{bad}: {expected}" or r.stderr.strip().startswith(
        f"{bad}: {expected}"
    )
    assert "Traceback" not in r.stderr


def test_missing_file_and_bad_options(tmp_path: Path) -> None:
    r = run("validate", str(tmp_path / "nope.json"))
    assert r.returncode == 2 and "no such file" in r.stderr
    r = run("plan", "--time-limit", "-1")
    assert r.returncode == 2 and "--time-limit" in r.stderr
    r = run("plan", "--planner", "nope")
    assert r.returncode == 2 and "unknown planner 'nope'" in r.stderr
    r = run("plan", "--params", "{bad")
    assert r.returncode == 2 and "--params" in r.stderr
    r = run("nosuchcommand")
    assert r.returncode == 2


def test_invalid_plan_exit_1(tmp_path: Path) -> None:
    data = plan()
    data["actions"][6]["pick"]["theta"] = 23
    p = tmp_path / "p.json"
    p.write_text(json.dumps(data))
    r = run("validate", str(p))
    assert r.returncode == 1
    assert "step 7" in r.stderr and "not at the pick pose" in r.stderr


def test_validate_against_other_scene(tmp_path: Path) -> None:
    sc = scene()
    sc["objects"][0]["goal"] = {"x": 168, "y": 100, "theta": 0}
    s = tmp_path / "s.json"
    s.write_text(json.dumps(sc))
    r = run("validate", str(DATA / "paper-table4-plan.json"), "--scene", str(s))
    assert r.returncode == 1 and "object 1" in r.stderr
