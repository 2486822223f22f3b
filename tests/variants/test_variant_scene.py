"""Variant scenes (contract, "Optional problem variants"): model, well-formedness, round trip."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from vscenes import box, disc, region, scene, tray

from rearrange import InputError, Scene

EXE = str(Path(sys.executable).parent / "rearrange")


def full() -> dict[str, Any]:
    """Every variant at once."""
    return {"workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
            "objects": [disc(1, 5, (10, 10), (50, 50), "bolt"),
                        disc(2, 5, (30, 10), (70, 50), "bolt"),
                        box(3, 10, 10, (80, 80), None),
                        box(4, 10, 10, (20, 80), (20, 60))],
            "buffer_zones": [region(20, 20, 120, 50)],
            "buffers_in_workspace": False,
            "keep_out": [region(10, 10, 50, 50)]}


def test_old_files_mean_what_they_meant(example: Scene) -> None:
    assert example.variants == frozenset()
    assert example.rules.regions is None
    assert "buffer_zones" not in example.to_dict()
    assert all(o.class_ is None and o.goal is not None for o in example.objects)
    assert example.to_dict() == Scene.from_dict(example.to_dict()).to_dict()


def test_every_variant_round_trips(tmp_path: Path) -> None:
    sc = Scene.from_dict(full())
    assert sc.variants == {"class", "no-goal", "buffer-zones", "keep-out"}
    assert sc.classes == {"bolt": (0, 1)}
    # Both bolts may fill both bolt goals; the box without a goal fills none.
    assert sc.is_goal_pose(0, (70, 50, 0)) and sc.is_goal_pose(1, (50, 50, 0))
    assert not sc.is_goal_pose(2, (80, 80, 0))
    assert not sc.misplaced[2]
    path = tmp_path / "s.json"
    sc.save(path)
    raw = json.loads(path.read_text())
    assert raw["objects"][0]["class"] == "bolt" and raw["objects"][2]["goal"] is None
    assert raw["buffers_in_workspace"] is False
    again = Scene.load(path)
    assert again == sc and again.variants == sc.variants


def test_start_and_goal_may_lie_in_keep_out_and_zones_outside_the_workspace() -> None:
    sc = scene([box(1, 10, 10, (50, 50), (20, 20))],
               keep_out=[region(30, 30, 50, 50), region(10, 10, 20, 20)],
               buffer_zones=[region(50, 50, 200, 200)])
    assert sc.variants == {"keep-out", "buffer-zones"}


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["objects"][1].update(shape={"type": "circle", "radius": 6}),
     "objects[1].shape: differs from objects[0] of the same class 'bolt'"),
    (lambda d: d.update(obstacles=[region(10, 10, 120, 50)]),
     "buffer_zones[0]: overlaps obstacles[0]"),
    (lambda d: d["objects"][0].pop("goal"), "objects[0].goal: "),
    (lambda d: d["objects"][0].update({"class": ""}), "objects[0].class: "),
    (lambda d: d["objects"][0].update({"class": 3}), "objects[0].class: "),
    (lambda d: d.update(buffers_in_workspace="no"), "buffers_in_workspace: "),
    (lambda d: d["keep_out"][0]["shape"].update(width=0), "keep_out[0].shape.width: must be > 0"),
    (lambda d: d["objects"][3].update(goal={"x": 120, "y": 50, "theta": 0}),
     "objects[3].goal: footprint lies outside the workspace"),
    (lambda d: d["objects"][3].update(goal={"x": 50, "y": 50, "theta": 0}),
     "objects[3].goal: overlaps objects[0]"),
])
def test_bad_variant_input_names_the_field(edit: Any, message: str) -> None:
    d = full()
    edit(d)
    with pytest.raises(InputError) as err:
        Scene.from_dict(d, "s.json")
    assert str(err.value).startswith("s.json: " + message), str(err.value)


def test_a_goal_free_start_may_overlap_nothing() -> None:
    d = full()
    d["objects"][2]["start"] = {"x": 30, "y": 12, "theta": 0}
    with pytest.raises(InputError, match=r"objects\[2\]\.start: overlaps objects\[1\]"):
        Scene.from_dict(d)


@pytest.mark.slow
def test_bad_variant_file_through_the_cli(tmp_path: Path) -> None:
    d = full()
    d["objects"][1]["shape"] = {"type": "circle", "radius": 6}
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    out = tmp_path / "plan.json"
    out.write_text("keep")
    r = subprocess.run([EXE, "plan", str(p), "-o", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"{p}: objects[1].shape: differs from objects[0] of the same class 'bolt' "
        "(objects of a class are interchangeable: one shape)"]
    assert out.read_text() == "keep"


def test_tray_fixture_is_well_formed() -> None:
    from vscenes import tight_swap
    assert tight_swap(buffer_zones=[tray()]).variants == {"buffer-zones"}
