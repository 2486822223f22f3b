"""The extended validity rules (contract, "A valid plan" with the variants): hand-made plans
with known answers and the failing step and rule of each negative case."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from vscenes import box, disc, identical_swap, region, scene, tight_swap, tray

from rearrange import Plan, Scene, validate
from rearrange.geometry import Body, Circle, Ellipse, Polygon, Rectangle, pose_array
from rearrange.placement import contained, curve_coords
from rearrange.simulate import Reason

EXE = str(Path(sys.executable).parent / "rearrange")


def plan_of(sc: Scene, moves: list[tuple[Any, tuple[float, float]]]) -> Plan:
    """A plan from ``(object id, (x, y))`` moves, picks following the moves."""
    cur = {o.id: o.start.as_tuple() for o in sc.objects}
    acts = []
    for oid, (x, y) in moves:
        p = cur[oid]
        acts.append({"object": oid, "pick": {"x": p[0], "y": p[1], "theta": p[2]},
                     "place": {"x": x, "y": y, "theta": 0.0}})
        cur[oid] = (x, y, 0.0)
    return Plan.from_dict({"scene": sc.to_dict(), "actions": acts})


def test_identical_objects_swapped_need_no_action() -> None:
    sc = identical_swap()
    assert validate(plan_of(sc, [])).valid
    labelled = Scene.from_dict({**sc.to_dict(), "objects": [
        {k: v for k, v in o.items() if k != "class"} for o in sc.to_dict()["objects"]]})
    v = validate(plan_of(labelled, []))
    assert not v.valid and v.kind is Reason.NOT_AT_GOAL


def test_a_class_goal_is_any_goal_of_the_class() -> None:
    sc = scene([disc(1, 5, (10, 10), (50, 50), "bolt"), disc(2, 5, (30, 10), (70, 50), "bolt")])
    p = plan_of(sc, [(1, (70, 50)), (2, (50, 50))])
    assert validate(p).valid
    assert p.targets() == ["goal", "goal"]
    assert validate(p).metrics.buffer_moves == 0
    half = plan_of(sc, [(1, (70, 50))])
    v = validate(half)
    assert not v.valid and v.kind is Reason.NOT_AT_GOAL and v.step is None
    assert "class 'bolt'" in v.reason and "(x=50, y=50" in v.reason


def test_a_tray_holds_a_buffer_outside_the_workspace() -> None:
    moves = [("a", (30.0, 5.0)), ("b", (5.0, 5.0)), ("a", (15.0, 5.0))]
    assert validate(plan_of(tight_swap(buffer_zones=[tray()]), moves)).valid
    v = validate(plan_of(tight_swap(), moves))
    assert (v.step, v.kind) == (1, Reason.OUTSIDE_WORKSPACE)
    # Half in the tray, half beside it: not entirely inside one zone.
    v = validate(plan_of(tight_swap(buffer_zones=[tray()]), [("a", (25.0, 5.0)), *moves[1:]]))
    assert (v.step, v.kind) == (1, Reason.OUTSIDE_BUFFER_REGION)
    assert "workspace or one buffer zone" in v.reason


def test_buffers_only_in_zones() -> None:
    sc = scene([box("a", 10, 10, (20, 20), (60, 60))], buffer_zones=[region(20, 20, 130, 50)],
               buffers_in_workspace=False)
    v = validate(plan_of(sc, [("a", (40, 40)), ("a", (60, 60))]))
    assert (v.step, v.kind) == (1, Reason.OUTSIDE_BUFFER_REGION)
    assert "buffers_in_workspace is false" in v.reason
    assert validate(plan_of(sc, [("a", (130, 50)), ("a", (60, 60))])).valid
    # A goal placement is not a buffer placement: the goal in the workspace is fine.
    assert validate(plan_of(sc, [("a", (60, 60))])).valid


def test_keep_out_refuses_buffers_not_goals() -> None:
    sc = scene([box("a", 10, 10, (20, 20), (50, 50))], keep_out=[region(30, 30, 50, 50)])
    assert validate(plan_of(sc, [("a", (50, 50))])).valid
    v = validate(plan_of(sc, [("a", (40, 50)), ("a", (50, 50))]))
    assert (v.step, v.kind) == (1, Reason.HITS_KEEP_OUT)
    assert "keep_out[0]" in v.reason
    # Touching the region's edge is no overlap.
    assert validate(plan_of(sc, [("a", (30, 50)), ("a", (50, 50))])).valid


def test_an_object_without_goal_ends_anywhere_and_obeys_every_rule() -> None:
    sc = scene([box("g", 10, 10, (50, 50), None), box("a", 10, 10, (20, 50), (50, 50))],
               keep_out=[region(20, 20, 50, 20)])
    assert validate(plan_of(sc, [("g", (80, 80)), ("a", (50, 50))])).valid
    v = validate(plan_of(sc, [("g", (50, 25)), ("a", (50, 50))]))
    assert (v.step, v.kind) == (1, Reason.HITS_KEEP_OUT)
    v = validate(plan_of(sc, [("a", (50, 50))]))
    assert (v.step, v.kind) == (1, Reason.HITS_OBJECT)
    # Its start is no goal: moving it back there is a buffer placement.
    p = plan_of(sc, [("g", (80, 80)), ("g", (50, 50))])
    assert p.targets() == ["buffer", "buffer"]
    v = validate(p)
    assert not v.valid and v.kind is Reason.NOT_AT_GOAL and "object 'a'" in v.reason


@pytest.mark.slow
def test_validate_cli_names_the_step_and_rule(tmp_path: Path) -> None:
    sc = scene([box("a", 10, 10, (20, 20), (50, 50))], keep_out=[region(30, 30, 50, 50)])
    path = tmp_path / "p.json"
    plan_of(sc, [("a", (40, 50)), ("a", (50, 50))]).save(path)
    r = subprocess.run([EXE, "validate", str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    assert "step 1" in r.stdout + r.stderr and "keep_out[0]" in r.stdout + r.stderr


def _reference_inside(body: Body, pose: tuple[float, float, float], zone: Body,
                      zpose: tuple[float, float, float]) -> float:
    """Area of ``body`` outside ``zone``, on 16384-gons (an independent reference)."""
    def poly(b: Body, p: tuple[float, float, float]) -> shapely.Polygon:
        sh = b.shape
        if isinstance(sh, Circle | Ellipse):
            a, c = ((sh.radius, sh.radius) if isinstance(sh, Circle)
                    else (sh.width / 2, sh.height / 2))
            xy = curve_coords(a, c, 16384, outer=False)
        else:
            xy = b.coords
        t = math.radians(p[2])
        rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        return shapely.Polygon(xy @ rot.T + np.asarray(p[:2]))
    a = poly(body, pose)
    return float(a.difference(poly(zone, zpose)).area / a.area)


SHAPES = [Circle(radius=3), Ellipse(width=8, height=4), Rectangle(width=6, height=3),
          Polygon(points=((0, 0), (5, 0), (0, 4)))]
ZONES = [Circle(radius=10), Ellipse(width=24, height=14), Rectangle(width=20, height=12)]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.type)
@pytest.mark.parametrize("zone", ZONES, ids=lambda s: s.type)
def test_containment_agrees_with_a_fine_reference(shape: Any, zone: Any) -> None:
    body, zb = Body(shape), Body(zone)
    zpose = (50.0, 50.0, 20.0)
    rng = np.random.default_rng(3)
    decided = 0
    for _ in range(60):
        p = (50 + rng.uniform(-9, 9), 50 + rng.uniform(-7, 7), rng.uniform(0, 360))
        ref = _reference_inside(body, p, zb, zpose)
        got = bool(contained(body.prints(pose_array_of(p)), zb.prints(pose_array_of(zpose)))[0])
        if ref > 2e-6:
            assert not got, (p, ref)
            decided += 1
        elif ref == 0.0 and _margin(body, p, zb, zpose) > 1e-3:
            assert got, (p, ref)
            decided += 1
    assert decided > 20


def pose_array_of(p: tuple[float, float, float]) -> np.ndarray:
    from rearrange.geometry import Pose
    return pose_array([Pose(x=p[0], y=p[1], theta=p[2])])


def _margin(body: Body, p: tuple[float, float, float], zone: Body,
            zp: tuple[float, float, float]) -> float:
    """Distance of ``body``'s circumscribed polygon to the outside of ``zone``'s inscribed one."""
    from rearrange.geometry import Pose
    outer = body.footprint(Pose(x=p[0], y=p[1], theta=p[2]))
    sh = zone.shape
    if isinstance(sh, Circle | Ellipse):
        a, c = (sh.radius, sh.radius) if isinstance(sh, Circle) else (sh.width / 2, sh.height / 2)
        xy = curve_coords(a, c, 4096, outer=False)
        t = math.radians(zp[2])
        rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        inner = shapely.Polygon(xy @ rot.T + np.asarray(zp[:2]))
    else:
        inner = zone.footprint(Pose(x=zp[0], y=zp[1], theta=zp[2]))
    if not inner.contains(outer):
        return 0.0
    return float(inner.exterior.distance(outer))
