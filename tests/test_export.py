"""Waypoint export (rearrange-waypoints/1): stages, heights, frame, cycle time, CSV = JSON."""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import DATA, rect, scene_of
from rearrange import Action, Plan, Pose, plan, validate
from rearrange.export import STAGES, Frame, trapezoid_time, waypoints

EXE = str(Path(sys.executable).parent / "rearrange")


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=120)


def _hand_plan() -> Plan:
    """Object a (20 x 10) moves from (10, 20, 0) to (50, 60, 90); b stays at (80, 80)."""
    sc = scene_of(
        [rect("a", 20, 10, (10, 20, 0), (50, 60, 90)), rect("b", 10, 10, (80, 80), (80, 80))],
        units="mm",
    )
    p = Plan(scene=sc, actions=(Action(object="a", pick=sc.objects[0].start,
                                       place=sc.objects[0].goal),))
    assert validate(p).valid
    return p


def test_trapezoid_time() -> None:
    # 1 m at 0.5 m/s, 2 m/s^2: 0.25 s up, 1.75 s cruise, 0.25 s down.
    assert trapezoid_time(1.0, 0.5, 2.0) == pytest.approx(2.25)
    # 0.05 m never reaches 0.5 m/s: triangle, 2 sqrt(d / a).
    assert trapezoid_time(0.05, 0.5, 2.0) == pytest.approx(2 * math.sqrt(0.025))
    assert trapezoid_time(0.0, 0.5, 2.0) == 0.0


def test_hand_computed_example() -> None:
    frame = Frame(scale=0.001, origin=(0.1, -0.2, 0.5), yaw=90.0)
    wp = waypoints(_hand_plan(), frame, {"a": 0.03, "b": 0.05}, approach=0.05)
    (a,) = wp.actions
    assert [s.name for s in a.stages] == list(STAGES)
    assert [s.gripper for s in a.stages] == [
        "open", "open", "closed", "closed", "closed", "closed", "open", "open"]
    # (10, 20) turned by 90 deg, scaled to metres, moved: (0.1 - 0.020, -0.2 + 0.010).
    pick, place = (0.08, -0.19), (0.04, -0.15)
    top, up = 0.5 + 0.03, 0.5 + 0.03 + 0.05
    travel = 0.5 + 0.05 + 0.03 + 0.02  # tallest (b) + carried (a) + margin
    expected = [
        (*pick, up, math.pi / 2), (*pick, top, math.pi / 2), (*pick, top, math.pi / 2),
        (*pick, travel, math.pi / 2), (*place, travel, math.pi), (*place, top, math.pi),
        (*place, top, math.pi), (*place, up, math.pi),
    ]
    for s, e in zip(a.stages, expected, strict=True):
        assert s.pose == pytest.approx(e, abs=1e-12), s.name
    tri = lambda d: 2 * math.sqrt(d / 2.0)  # noqa: E731  (all moves here are short: triangles)
    times = [0.0, tri(0.05), 0.2, tri(0.07), tri(math.hypot(0.04, 0.04)), tri(0.07), 0.2,
             tri(0.05)]
    assert [s.time_s for s in a.stages] == pytest.approx(times)
    assert wp.cycle_time_s == pytest.approx(sum(times))
    assert a.travel_z == pytest.approx(travel)


def _two_moves_past(t_xy: tuple[float, float]) -> Plan:
    """a and b move up by 100 mm; T (40 x 40) stands at ``t_xy`` and never moves."""
    sc = scene_of([rect("a", 20, 20, (50, 100), (50, 200)),
                   rect("b", 20, 20, (250, 100), (250, 200)),
                   rect("T", 40, 40, t_xy, t_xy)], size=300.0, units="mm")
    acts = tuple(Action(object=o.id, pick=o.start, place=o.goal) for o in sc.objects[:2])
    p = Plan(scene=sc, actions=acts)
    assert validate(p).valid
    return p


def test_empty_moves_pass_over_taller_objects() -> None:
    heights = {"a": 0.02, "b": 0.02, "T": 0.1}
    # T (0.1 m) beside the line from a's place (50, 200) to b's pick (250, 100): both ends of
    # that empty move are raised to the approach height above T; the others stay low.
    wp = waypoints(_two_moves_past((150, 150)), Frame(scale=0.001), heights, approach=0.03)
    first, second = wp.actions
    assert first.stage("approach").pose[2] == pytest.approx(0.05)
    assert first.stage("retract").pose[2] == pytest.approx(0.13)
    assert second.stage("approach").pose[2] == pytest.approx(0.13)
    assert second.stage("retract").pose[2] == pytest.approx(0.05)
    # T far from that line (its circumscribed disc 28 mm, 20 mm of tool clearance): not raised.
    far = waypoints(_two_moves_past((150, 40)), Frame(scale=0.001), heights, approach=0.03)
    assert [a.stage(s).pose[2] for a in far.actions for s in ("approach", "retract")] == (
        pytest.approx([0.05] * 4))
    # Moves stay straight lines between their poses: a line between two poses both at
    # >= 0.13 m is above T's top (0.1 m) all along.
    assert min(first.stage("retract").pose[2], second.stage("approach").pose[2]) >= 0.1 + 0.03


def test_explicit_travel_and_default_height() -> None:
    wp = waypoints(_hand_plan(), Frame(), 0.04, travel=0.3)
    a = wp.actions[0]
    assert a.stage("lift").pose[2] == pytest.approx(0.3)
    assert a.stage("grasp").pose[2] == pytest.approx(0.04)
    assert wp.heights == {"a": 0.04, "b": 0.04}


def test_grasp_and_release_follow_the_plan_under_the_frame(tmp_path: Path) -> None:
    p = plan(Plan.load(DATA / "paper-table4-plan.json").scene, planner="greedy", seed=0).plan
    assert p is not None and validate(p).valid
    frame = Frame(scale=0.002, origin=(0.3, 0.1, 0.05), yaw=-30.0)
    wp = waypoints(p, frame)
    assert len(wp.actions) == len(p.actions)
    for act, a in zip(p.actions, wp.actions, strict=True):
        for pose, stage in ((act.pick, a.stage("grasp")), (act.place, a.stage("release"))):
            x, y = frame.point(pose.x, pose.y)
            assert stage.pose[:2] == pytest.approx((x, y), abs=1e-12)
            dyaw = math.remainder(stage.pose[3] - math.radians(pose.theta - 30.0), 2 * math.pi)
            assert abs(dyaw) < 1e-9
        # The yaw turns by the object's own turn: the grasp stays fixed on the object.
        turn = a.stage("release").pose[3] - a.stage("grasp").pose[3]
        assert abs(turn) <= math.pi + 1e-12


def test_csv_and_json_agree(tmp_path: Path) -> None:
    p = Plan.load(DATA / "paper-table4-plan.json")
    wp = waypoints(p)
    wp.save(tmp_path / "w.json")
    wp.save(tmp_path / "w.csv")
    doc = json.loads((tmp_path / "w.json").read_text())
    rows = list(csv.DictReader(io.StringIO((tmp_path / "w.csv").read_text())))
    flat = [(a["step"], str(a["object"]), s) for a in doc["actions"] for s in a["stages"]]
    assert len(rows) == len(flat) == 8 * len(p.actions)
    for row, (step, obj, s) in zip(rows, flat, strict=True):
        assert int(row["step"]) == step and row["object"] == obj and row["stage"] == s["stage"]
        assert [float(row[k]) for k in ("x", "y", "z", "yaw")] == s["pose"]
        assert row["gripper"] == s["gripper"] and float(row["time_s"]) == s["time_s"]
    assert doc["format"] == "rearrange-waypoints/1"
    assert doc["cycle_time_s"] == pytest.approx(
        sum(a["time_s"] for a in doc["actions"]) + doc["return_s"], abs=1e-5)


def test_cli_export_heights_from_scene_and_file(tmp_path: Path) -> None:
    p = _hand_plan().to_dict()
    p["scene"]["objects"][0]["x-height"] = 30  # scene units (mm here)
    (tmp_path / "p.json").write_text(json.dumps(p))
    r = run("export", str(tmp_path / "p.json"), "-o", str(tmp_path / "w.json"), "--height",
            "0.01")
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "w.json").read_text())
    assert doc["heights"] == {"a": pytest.approx(0.03), "b": 0.01}
    (tmp_path / "h.json").write_text(json.dumps({"b": 0.07}))
    r = run("export", str(tmp_path / "p.json"), "-o", str(tmp_path / "w.csv"), "--heights",
            str(tmp_path / "h.json"), "--origin", "0.5,0,0.1", "--yaw", "90")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO((tmp_path / "w.csv").read_text())))
    lift = next(r for r in rows if r["stage"] == "lift")
    assert float(lift["z"]) == pytest.approx(0.1 + 0.07 + 0.03 + 0.02)


def test_heights_from_the_scene_file_a_plan_came_from(tmp_path: Path) -> None:
    # `rearrange plan` does not keep x- keys, so the scene file itself can give the heights.
    p = _hand_plan()
    p.save(tmp_path / "p.json")
    sc = p.scene.to_dict()
    sc["objects"][1]["x-height"] = 45  # mm
    (tmp_path / "s.json").write_text(json.dumps(sc))
    r = run("export", str(tmp_path / "p.json"), "-o", str(tmp_path / "w.json"), "--heights",
            str(tmp_path / "s.json"))
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "w.json").read_text())
    assert doc["heights"] == {"a": 0.02, "b": pytest.approx(0.045)}


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--origin", "1,2"], "--origin"),
        (["--vmax", "0"], "--vmax"),
        (["--scale", "-1"], "--scale"),
        (["--height", "0.1", "--heights", "h.json"], "--height"),
        (["--heights", "h.json"], "h.json: zz"),
    ],
)
def test_cli_export_bad_input(tmp_path: Path, extra: list[str], needle: str) -> None:
    _hand_plan().save(tmp_path / "p.json")
    (tmp_path / "h.json").write_text(json.dumps({"zz": 0.1}))
    extra = [str(tmp_path / e) if e == "h.json" else e for e in extra]
    r = run("export", str(tmp_path / "p.json"), "-o", str(tmp_path / "w.json"), *extra)
    assert r.returncode == 2
    assert needle.replace("h.json", str(tmp_path / "h.json")) in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "w.json").exists()


def test_cli_export_bad_suffix_and_missing_plan(tmp_path: Path) -> None:
    r = run("export", str(tmp_path / "nope.json"), "-o", str(tmp_path / "w.json"))
    assert r.returncode == 2 and "no such file" in r.stderr
    _hand_plan().save(tmp_path / "p.json")
    r = run("export", str(tmp_path / "p.json"), "-o", str(tmp_path / "w.txt"))
    assert r.returncode == 2 and "--output" in r.stderr


def test_plan_cycle_time_flag() -> None:
    r = run("plan", "-p", "greedy", "-q", "--cycle-time")
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("cycle_time_s:"))
    assert float(line.split()[1]) > 0


def test_frame_bad_values() -> None:
    from rearrange.errors import InputError

    with pytest.raises(InputError):
        Frame(scale=0.0)
    with pytest.raises(InputError):
        waypoints(_hand_plan(), Frame(), {"nope": 0.1})
    assert Frame.for_units("m").scale == 1.0
    assert Frame.for_units("px").scale == 0.001
    assert Pose(x=0, y=0).theta == 0.0


def test_cli_export_vmax_and_amax_set_the_cycle_time(tmp_path: Path) -> None:
    _hand_plan().save(tmp_path / "p.json")
    times = []
    for vmax, amax in (("0.5", "2"), ("0.05", "0.1")):
        r = run("export", str(tmp_path / "p.json"), "-o", str(tmp_path / "w.json"), "--vmax",
                vmax, "--amax", amax)
        assert r.returncode == 0, r.stderr
        doc = json.loads((tmp_path / "w.json").read_text())
        assert doc["limits"] == {"vmax": float(vmax), "amax": float(amax), "grip_time": 0.2}
        times.append(doc["cycle_time_s"])
    # The 0.03 m descend: a triangle at 2 m/s^2; a trapezoid at 0.05 m/s and 0.1 m/s^2.
    wp = waypoints(_hand_plan(), vmax=0.05, amax=0.1)
    assert wp.actions[0].stages[1].time_s == pytest.approx(0.03 / 0.05 + 0.05 / 0.1)
    assert times[0] == pytest.approx(waypoints(_hand_plan()).cycle_time_s, abs=1e-6)
    assert times[1] == pytest.approx(wp.cycle_time_s, abs=1e-6) and times[1] > times[0]


def test_tool_path_figure() -> None:
    from rearrange.plotting.scene import object_colors
    from rearrange.plotting.toolpath import draw_tool_path

    p = _hand_plan()
    wp = waypoints(p)
    ax = draw_tool_path(p, wp)
    lines = ax.get_lines()
    n, stages = len(p.scene.objects), 8 * len(wp.actions)
    # Start and goal outline of every object, then one segment per stage but the first (the
    # scene has no home: the path starts at the first approach).
    assert len(lines) == 2 * n + stages - 1
    segs = lines[2 * n:]
    a = object_colors(p.scene)[0]
    carrying = [s for s in segs if s.get_linewidth() == 2.0]
    assert len(carrying) == 3  # lift, transfer, descend to place
    assert all(tuple(s.get_color()) == tuple(a) for s in carrying)
    lift = carrying[0].get_data_3d()
    assert lift[2].tolist() == pytest.approx([wp.actions[0].stages[2].pose[2],
                                              wp.actions[0].travel_z])
