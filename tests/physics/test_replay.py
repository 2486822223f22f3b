"""Physics replay (extra ``physics``): valid plans replay; physically wrong ones fail for the
right reason at the right step. CI installs the extra, so nothing here is skipped there."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ON_CI = bool(os.environ.get("CI"))
if not ON_CI:  # CI installs the physics extra (.ci/run): there a missing mujoco or mink fails
    pytest.importorskip("mujoco")

from conftest import DATA, rect, scene_of  # noqa: E402
from rearrange import Action, Plan, Pose, Scene, plan, validate  # noqa: E402
from rearrange.generate import generate  # noqa: E402
from rearrange.physics import simulate  # noqa: E402
from rearrange.physics.model import convex_pieces  # noqa: E402
from rearrange.planners import PLANNERS  # noqa: E402

EXE = str(Path(sys.executable).parent / "rearrange")


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=300)


def _valid_plan(sc: Scene, moves: list[tuple[Any, tuple[float, float, float]]]) -> Plan:
    """A plan from (object id, place pose) moves, picked wherever each object is; validated."""
    where = {o.id: o.start for o in sc.objects}
    actions = []
    for oid, (x, y, t) in moves:
        place = Pose(x=x, y=y, theta=t)
        actions.append(Action(object=oid, pick=where[oid], place=place))
        where[oid] = place
    p = Plan(scene=sc, actions=tuple(actions))
    v = validate(p)
    assert v.valid, v.reason
    return p


def _goal_of(sc: Scene, oid: Any) -> tuple[float, float, float]:
    g = sc.objects[sc.index[oid]].goal
    return (g.x, g.y, g.theta)


def _assert_ok(p: Plan, **kw: Any) -> None:
    rep = simulate(p, **kw)
    assert rep.ok, str(rep.failure)
    tol_units = 0.002 / 0.001  # the default position tolerance, 2 mm, in scene units (mm, px)
    d = rep.to_dict()
    assert d["max_final_error"] <= tol_units
    assert d["max_disturbance"]["value"] <= tol_units
    assert rep.actions_done == len(p.actions)


@pytest.mark.parametrize("name", list(PLANNERS))
def test_every_planner_on_the_bundled_scene_replays(name: str) -> None:
    sc = Scene.load(DATA / "paper-fig1.json")
    # Iteration caps keep the plans the same under load; constructive needs ~70 to reach the goal.
    res = plan(sc, planner=name, seed=0, time_limit=30.0,
               iterations=100 if name == "constructive" else 20)
    assert res.plan is not None, res.message
    assert validate(res.plan).valid
    _assert_ok(res.plan)


# Every shape and every planner at least once (all pairs would cost CI minutes).
SHAPE_PLANNER = [("rectangle", "greedy"), ("circle", "clear-then-place"),
                 ("ellipse", "constructive"), ("polygon", "ga"), ("mixed", "dependency"),
                 ("circle", "exact")]


def test_the_shape_planner_pairs_cover_every_planner() -> None:
    assert {p for _, p in SHAPE_PLANNER} == set(PLANNERS)


@pytest.mark.parametrize(("shape", "name"), SHAPE_PLANNER)
def test_generated_scenes_of_every_shape_replay(shape: str, name: str) -> None:
    sc = generate(4, 0.25, shape=shape, seed=3, width=300.0, height=300.0)
    res = plan(sc, planner=name, seed=0, time_limit=30.0,
               iterations=100 if name == "constructive" else 20)
    assert res.plan is not None and validate(res.plan).valid
    _assert_ok(res.plan)


def test_gantry_replays_the_bundled_plan() -> None:
    _assert_ok(Plan.load(DATA / "paper-table4-plan.json"), robot="gantry")


L_SHAPE = [(-10, -10), (40, -10), (40, 10), (10, 10), (10, 40), (-10, 40)]
U_SHAPE = [(-40, -40), (40, -40), (40, 40), (20, 40), (20, -15), (-20, -15), (-20, 40),
           (-40, 40)]


def _pose(x: float, y: float, t: float = 0.0) -> dict[str, float]:
    return {"x": x, "y": y, "theta": t}


def test_convex_pieces_cover_a_non_convex_polygon() -> None:
    from shapely.geometry import Polygon as P

    for pts in (L_SHAPE, U_SHAPE):
        pieces = [P(q) for q in convex_pieces(P(pts))]
        assert len(pieces) >= 2
        assert all(abs(q.convex_hull.area - q.area) < 1e-9 for q in pieces)
        assert sum(q.area for q in pieces) == pytest.approx(P(pts).area)


def test_non_convex_polygon_replays() -> None:
    obj = {"id": "L", "shape": {"type": "polygon", "points": L_SHAPE},
           "start": _pose(60, 60, 0), "goal": _pose(200, 180, 90)}
    sc = Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": 300, "ymax": 300},
                          "units": "mm", "objects": [obj]})
    _assert_ok(_valid_plan(sc, [("L", _goal_of(sc, "L"))]))


def test_cup_off_the_object_misses() -> None:
    # The U's origin (where the plan grasps it) lies in its notch: no top face under the cup.
    obj = {"id": "U", "shape": {"type": "polygon", "points": U_SHAPE},
           "start": _pose(80, 80), "goal": _pose(200, 200)}
    sc = Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": 300, "ymax": 300},
                          "units": "mm", "objects": [obj]})
    rep = simulate(_valid_plan(sc, [("U", _goal_of(sc, "U"))]))
    assert rep.failure is not None
    assert (rep.failure.kind, rep.failure.step, rep.failure.stage) == ("missed", 1, "grasp")


def test_buffer_outside_the_arms_reach_is_unreachable() -> None:
    sc = scene_of([rect("a", 20, 20, (100, 150), (200, 150)),
                   rect("b", 20, 20, (200, 150), (100, 150))], size=300.0, units="mm")
    p = _valid_plan(sc, [("a", (280, 280, 0)), ("b", _goal_of(sc, "b")),
                         ("a", _goal_of(sc, "a"))])
    assert p.targets() == ["buffer", "goal", "goal"]
    _assert_ok(p)  # the arm fitted to the workspace reaches the corner
    # An arm of 0.3 m reach in front of the table reaches starts and goals, not the corner.
    rep = simulate(p, reach=0.3)
    assert rep.failure is not None
    assert (rep.failure.kind, rep.failure.step, rep.failure.stage) == (
        "unreachable", 1, "transfer")
    assert "out of the scara's reach" in rep.failure.message


def _tall_between() -> Scene:
    return scene_of([rect("a", 20, 20, (50, 150), (250, 150)),
                     rect("T", 40, 40, (150, 150), (150, 150))], size=300.0, units="mm")


def test_transfer_below_a_taller_object_collides() -> None:
    sc = _tall_between()
    p = _valid_plan(sc, [("a", _goal_of(sc, "a"))])
    heights = {"a": 0.02, "T": 0.08}
    _assert_ok(p, heights=heights)  # the default travel height clears T
    rep = simulate(p, heights=heights, travel=0.05)
    assert rep.failure is not None
    assert (rep.failure.kind, rep.failure.step, rep.failure.stage) == ("collision", 1, "transfer")
    assert "hit object 'T'" in rep.failure.message


def test_empty_tool_below_a_taller_neighbour_knocks_it() -> None:
    from rearrange.export import DEFAULT_APPROACH, Frame, waypoints

    sc = scene_of([rect("a", 20, 20, (50, 100), (50, 200)),
                   rect("b", 20, 20, (250, 100), (250, 200)),
                   rect("T", 40, 40, (150, 150), (150, 150))], size=300.0, units="mm")
    p = _valid_plan(sc, [("a", _goal_of(sc, "a")), ("b", _goal_of(sc, "b"))])
    tall = {"a": 0.02, "b": 0.02, "T": 0.1}
    # The export lifts the empty move from a's place to b's pick over the 0.1 m tall T.
    _assert_ok(p, heights=tall)
    # Waypoints made with T's height understated (0.02 m, say a wrong heights file): the empty
    # tool moves at b's approach height (0.05 m), straight through T.
    low = waypoints(p, Frame(scale=0.001), {"a": 0.02, "b": 0.02, "T": 0.02})
    assert low.actions[1].stage("approach").pose[2] == pytest.approx(0.02 + DEFAULT_APPROACH)
    rep = simulate(p, heights=tall, waypoints=low)
    assert rep.failure is not None
    assert (rep.failure.kind, rep.failure.step, rep.failure.stage) == ("knocked", 2, "approach")
    assert "object 'T'" in rep.failure.message


def test_cli_simulate_report_and_gif(tmp_path: Path) -> None:
    sc = scene_of([rect("a", 20, 20, (60, 60), (200, 200, 30))], size=300.0, units="mm")
    _valid_plan(sc, [("a", _goal_of(sc, "a"))]).save(tmp_path / "p.json")
    r = run("simulate", str(tmp_path / "p.json"), "--report", str(tmp_path / "r.json"),
            "--video", str(tmp_path / "v.gif"))
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["ok"] and rep["actions_done"] == 1
    assert rep["objects"][0]["id"] == "a" and rep["objects"][0]["position_error"] < 2.0
    from PIL import Image

    with Image.open(tmp_path / "v.gif") as im:
        assert im.n_frames > 5
        assert im.size[0] == 2 * im.size[1] * 4 // 3  # top-down and oblique side by side


def test_cli_simulate_failure_exit_1_and_bad_input(tmp_path: Path) -> None:
    sc = _tall_between()
    _valid_plan(sc, [("a", _goal_of(sc, "a"))]).save(tmp_path / "p.json")
    (tmp_path / "h.json").write_text(json.dumps({"a": 0.02, "T": 0.08}))
    r = run("simulate", str(tmp_path / "p.json"), "--heights", str(tmp_path / "h.json"),
            "--travel", "0.05", "--report", str(tmp_path / "r.json"))
    assert r.returncode == 1
    assert "step 1 (transfer): collision" in r.stderr
    assert json.loads((tmp_path / "r.json").read_text())["failure"]["kind"] == "collision"
    # Bad input, in process (the console script's path is covered above): one line, exit 2.
    from typer.testing import CliRunner

    from rearrange.cli import app

    for extra, needle in ((["--robot", str(tmp_path / "arm.xml"), "--site", "tcp"], "arm.xml"),
                          (["--robot", str(DATA / "arm5.xml"), "--site", "nope"], "--site"),
                          (["--robot", str(DATA / "arm5.xml")], "--site"),
                          (["--site", "tcp"], "--site"),
                          (["--robot", "puma"], "--robot"),
                          (["--video", str(tmp_path / "v.avi")], "--video"),
                          (["--vmax", "-1"], "--vmax")):
        r = CliRunner().invoke(app, ["simulate", str(tmp_path / "p.json"), *extra])
        assert r.exit_code == 2, (extra, r.stderr)
        assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_users_mjcf_arm_by_differential_ik(tmp_path: Path) -> None:
    if not ON_CI:
        pytest.importorskip("mink")
    sc = scene_of([rect("a", 20, 20, (60, 60), (200, 200, 30)),
                   rect("b", 30, 10, (220, 80, 45), (90, 210, -60))], size=300.0, units="mm")
    p = _valid_plan(sc, [("a", _goal_of(sc, "a")), ("b", _goal_of(sc, "b"))])
    rep = simulate(p, robot=str(DATA / "arm5.xml"), site="tcp")
    assert rep.ok, str(rep.failure)
    assert rep.robot == "user arm" and max(o["position_error"] for o in rep.objects) < 2.0
    # The same arm standing 1.5 m away cannot reach the first pick.
    far = simulate(p, robot=str(DATA / "arm5.xml"), site="tcp", base=(0.15, -1.5, 0.0, 1.5708))
    assert far.failure is not None
    assert (far.failure.kind, far.failure.step, far.failure.stage) == (
        "unreachable", 1, "approach")
    p.save(tmp_path / "p.json")
    r = run("simulate", str(tmp_path / "p.json"), "--robot", str(DATA / "arm5.xml"), "--site",
            "tcp", "--base", "0.15,-0.09,0,90")
    assert r.returncode == 0, r.stderr


def test_obstacles_are_fixed_and_as_tall_as_the_tallest_object() -> None:
    sc = scene_of([rect("a", 20, 20, (50, 150), (250, 150))], size=300.0, units="mm",
                  obstacles=[{"shape": {"type": "circle", "radius": 30},
                              "pose": {"x": 150, "y": 150}}])
    p = _valid_plan(sc, [("a", _goal_of(sc, "a"))])
    _assert_ok(p, heights={"a": 0.03})
    rep = simulate(p, heights={"a": 0.03}, travel=0.04)  # a's bottom 1 cm below the top
    assert rep.failure is not None
    assert (rep.failure.kind, rep.failure.step, rep.failure.stage) == ("collision", 1, "transfer")
    assert "obstacle0" in rep.failure.message


def test_a_tray_beside_the_table_is_carried_and_reached() -> None:
    from rearrange.physics.replay import work_area

    sc = Scene.load(Path(__file__).resolve().parents[2] / "docs" / "variants" / "tray-swap.json")
    x0, y0, x1, y1 = work_area(sc, 0.01)  # the workspace 0..20 x 0..10, the tray 24..36 x -1..11
    assert (x0, y0, x1, y1) == pytest.approx((0.0, -0.01, 0.36, 0.11))
    res = plan(sc, planner="dependency", seed=0, time_limit=None, iterations=5)
    assert res.plan is not None and validate(res.plan).valid
    assert any(a.place.x > sc.workspace.xmax for a in res.plan.actions)  # parked in the tray
    _assert_ok(res.plan, robot="gantry", scale=0.01)


def test_class_plans_end_where_the_plan_leaves_each_object() -> None:
    from rearrange.generate import with_variants

    sc = with_variants(generate(4, 0.25, shape="circle", seed=3, width=300.0, height=300.0),
                       classes=1)
    res = plan(sc, planner="dependency", seed=0, time_limit=None, iterations=5)
    assert res.plan is not None and validate(res.plan).valid and res.plan.actions
    # Some object ends on a goal of its class that is not its own labelled goal.
    assert any(a.place.as_tuple() != sc.objects[sc.index[a.object]].goal.as_tuple()
               for a in res.plan.actions)
    _assert_ok(res.plan)


def test_a_placed_object_off_its_place_pose_has_slipped() -> None:
    from rearrange.physics import Tolerances

    sc = scene_of([rect("a", 20, 20, (60, 60), (200, 200, 30))], size=300.0, units="mm")
    p = _valid_plan(sc, [("a", _goal_of(sc, "a"))])
    rep = simulate(p)
    assert rep.ok, str(rep.failure)
    err = rep.objects[0]["position_error"]  # units (mm): how far the set-down object rests
    assert 0 < err < 2.0
    # A settle tolerance below what the physics gives: the same replay fails as `slipped`
    # after the first action's retract, before any final check.
    tight = simulate(p, tol=Tolerances(position=0.5 * err * 0.001))
    assert tight.failure is not None
    assert (tight.failure.kind, tight.failure.step, tight.failure.stage) == (
        "slipped", 1, "retract")
    assert tight.actions_done == 0


def test_a_neighbour_pushed_within_the_knock_tolerance_fails_the_final_check() -> None:
    from rearrange.physics import Tolerances

    sc = scene_of([rect("a", 20, 20, (50, 100), (50, 200)),
                   rect("b", 20, 20, (250, 100), (250, 200)),
                   rect("T", 20, 20, (150, 160), (150, 160))], size=300.0, units="mm")
    p = _valid_plan(sc, [("a", _goal_of(sc, "a")), ("b", _goal_of(sc, "b"))])
    # Waypoints made with T as low as the others: the empty tool, at b's approach height
    # (0.05 m), grazes T (0.052 m) and shoves it aside. With the knock check switched off (a
    # tolerance of 1 m), the final check catches it.
    from rearrange.export import Frame, waypoints

    low = waypoints(p, Frame(scale=0.001), 0.02)
    heights = {"a": 0.02, "b": 0.02, "T": 0.052}
    rep = simulate(p, heights=heights, waypoints=low,
                   tol=Tolerances(disturbance=1.0, disturbance_heading=180))
    assert rep.failure is not None
    assert (rep.failure.kind, rep.failure.step, rep.failure.stage) == (
        "final pose error", None, "final")
    assert "object 'T'" in rep.failure.message and rep.actions_done == 2
    t = next(o for o in rep.to_dict()["objects"] if o["id"] == "T")
    assert t["position_error"] > 2.0


@pytest.mark.slow  # two runs of the console script
def test_cli_without_offscreen_gl_is_one_line_exit_2(tmp_path: Path) -> None:
    sc = scene_of([rect("a", 20, 20, (60, 60), (200, 200, 30))], size=300.0, units="mm")
    _valid_plan(sc, [("a", _goal_of(sc, "a"))]).save(tmp_path / "p.json")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    for gl, extra, needle in (("glx", ["--video", str(tmp_path / "v.mp4")], "--video: needs "
                                                                             "offscreen OpenGL"),
                              ("nope", [], "MUJOCO_GL: invalid value")):
        r = subprocess.run([EXE, "simulate", str(tmp_path / "p.json"), *extra],
                           capture_output=True, text=True, timeout=120,
                           env={**env, "MUJOCO_GL": gl})
        assert r.returncode == 2, r.stderr
        assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]  # no video, no temporary
