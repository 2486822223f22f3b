"""Animations (GIF, MP4), SVG figures and the viewer page's data: library and CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conftest import DATA, check, rect, scene_of
from rearrange import Plan, Scene, api, plan_metrics, validate
from rearrange.plotting import object_colors
from rearrange.plotting.animation import (
    CARRY_FRAMES,
    HOLD_FRAMES,
    TRAVEL_FRAMES,
    Animator,
    animate,
    schedule,
)
from rearrange.viewer import html_page, plan_data

EXE = str(Path(sys.executable).parent / "rearrange")


@pytest.fixture
def homed() -> Plan:
    """Two squares swapping places, the tool parked at a home: 3 actions, one to a buffer."""
    scene = scene_of([rect("a", 20, 20, (30, 50), (70, 50)), rect("b", 20, 20, (70, 50), (30, 50))],
                     home={"x": 5.0, "y": 95.0})
    result = api.plan(scene, "clear-then-place", 0, time_limit=5.0)
    check(result)
    assert result.plan is not None
    return result.plan


def _expected_frames(plan: Plan) -> int:
    home = plan.scene.home
    tool = None if home is None else (home.x, home.y)
    n = 2
    for a in plan.actions:
        if tool is not None and math.dist(tool, (a.pick.x, a.pick.y)) > 0:
            n += TRAVEL_FRAMES
        n += CARRY_FRAMES
        tool = (a.place.x, a.place.y)
    return n


def test_schedule(table4: Plan, homed: Plan) -> None:
    for plan in (table4, homed):
        frames = schedule(plan)
        assert len(frames) == _expected_frames(plan)
        assert frames[0].phase == "start" and frames[-1].phase == "end"
        assert frames[-1].step == len(plan.actions)
        carry = [f for f in frames if f.phase == "carry"]
        assert len(carry) == CARRY_FRAMES * len(plan.actions)
        assert [f.step for f in carry] == sorted(f.step for f in carry)
    # No home: the tool starts at the first pick, so the first action has no travel frames.
    assert table4.scene.home is None
    assert schedule(table4)[1].phase == "carry"
    assert schedule(homed)[1].phase == "travel"
    with pytest.raises(ValueError):
        schedule(homed, travel=0)


def _centre_of_colour(frame: np.ndarray, rgb: tuple[float, ...]) -> tuple[float, float, int]:
    target = np.array([round(255 * v) for v in rgb[:3]])
    hit = np.abs(frame.astype(int) - target).max(axis=2) <= 2
    rows, cols = np.nonzero(hit)
    return float(cols.mean()) if len(cols) else math.nan, float(rows.mean()) if len(rows) else \
        math.nan, int(hit.sum())


def test_carried_object_is_halfway_in_the_middle_frame(table4: Plan) -> None:
    anim = Animator(table4, width=480)
    colors = object_colors(table4.scene)
    for step in (1, 4):
        a = table4.actions[step - 1]
        k = table4.scene.index[a.object]
        carry = [f for f in anim.frames if f.step == step and f.phase == "carry"]
        mid = next(f for f in carry if f.fraction == pytest.approx(0.5))
        frame = anim.render(mid)
        assert frame.shape == (anim.size[1], anim.size[0], 3) and frame.dtype == np.uint8
        # The carried object is the one drawn opaque in its own colour: its pixels are centred
        # half-way between pick and place (a rectangle's centroid is its pose).
        cx, cy, count = _centre_of_colour(frame, colors[k])
        assert count > 50
        ex, ey = anim.pixel((a.pick.x + a.place.x) / 2, (a.pick.y + a.place.y) / 2)
        assert math.hypot(cx - ex, cy - ey) < 4.0, (cx, cy, ex, ey)
        # At the end of the carry it is at the place.
        cx, cy, _ = _centre_of_colour(anim.render(carry[-1]), colors[k])
        px, py = anim.pixel(a.place.x, a.place.y)
        assert math.hypot(cx - px, cy - py) < 4.0


def test_gif_frames(homed: Plan, tmp_path: Path) -> None:
    out = tmp_path / "plan.gif"
    n = animate(homed, out)
    assert n == _expected_frames(homed)
    with Image.open(out) as im:
        assert im.n_frames == n
        frames, durations = [], []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
            frames.append(np.asarray(im.convert("RGB")).astype(int))
    # Every frame shows something new (the tool, the object or the running path length moved).
    for i in range(1, len(frames)):
        assert np.abs(frames[i] - frames[i - 1]).sum() > 0, i
    assert durations[0] == durations[-1] == 100 * HOLD_FRAMES
    assert sum(durations) == 100 * (n - 2 + 2 * HOLD_FRAMES)
    assert frames[0].shape[1] % 16 == 0 and frames[0].shape[0] % 16 == 0


def test_mp4_frames(homed: Plan, tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v2 as imageio

    out = tmp_path / "plan.mp4"
    n = animate(homed, out)
    assert n == _expected_frames(homed) - 2 + 2 * HOLD_FRAMES
    with imageio.get_reader(out) as reader:
        assert reader.count_frames() == n
        first = reader.get_data(0).astype(int)
        mid = reader.get_data(HOLD_FRAMES + 4).astype(int)
        last = reader.get_data(n - 1).astype(int)
    assert first.shape[1] % 16 == 0
    assert np.abs(first - mid).mean() > 0.05 and np.abs(first - last).mean() > 0.05
    assert not list(tmp_path.glob(".plan.mp4.*"))  # no temporary file left behind


def test_svg_figure(table4: Plan, example: Scene, tmp_path: Path) -> None:
    from rearrange.plotting import render

    out = tmp_path / "plan.svg"
    render(table4, out)
    root = ET.parse(out).getroot()
    assert root.tag.endswith("svg")
    ids = {e.get("id") for e in root.iter()}
    assert {f"action-{k}" for k in range(1, len(table4.actions) + 1)} <= ids
    # Text stays text: every object id can be found (and searched for) in the file.
    texts = {"".join(e.itertext()).strip() for e in root.iter() if e.tag.endswith("text")}
    assert {str(o.id) for o in table4.scene.objects} <= texts
    again = tmp_path / "again.svg"
    render(table4, again)
    assert again.read_bytes() == out.read_bytes()  # the same plan, the same file
    render(example, tmp_path / "scene.svg")
    assert ET.parse(tmp_path / "scene.svg").getroot().tag.endswith("svg")


def test_page_data(table4: Plan, homed: Plan) -> None:
    for plan in (table4, homed):
        d = plan_data(plan)
        assert validate(plan).valid
        assert len(d["actions"]) == len(plan.actions) and len(d["path"]) == len(plan.actions) + 1
        assert d["path"][-1] == pytest.approx(plan_metrics(plan).path_length, abs=1e-3)
        assert [a["to"] for a in d["actions"]] == plan.targets()
        assert all(a["invalid"] is None for a in d["actions"])
        assert [o["id"] for o in d["objects"]] == [o.id for o in plan.scene.objects]


def test_page_is_self_contained_and_escapes_names(tmp_path: Path) -> None:
    evil = "</script><script>alert(1)</script>"
    scene = scene_of([rect(1, 10, 10, (10, 10), (80, 80))], name=evil)
    page = html_page(scene)
    assert "alert(1)</script>" not in page
    # The SVG namespace is a name, not a place anything is loaded from.
    low = page.lower().replace("http://www.w3.org/2000/svg", "")
    for ref in ("<script src", "<link", "http://", "https://", "@import", "url(http"):
        assert ref not in low
    data = page.split('<script type="application/json" id="plan-data">')[1].split("</script>")[0]
    assert json.loads(data)["name"] == evil


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=300)


def test_show_every_format(homed: Plan, tmp_path: Path) -> None:
    plan = tmp_path / "plan.json"
    homed.save(plan)
    # (SVG goes the PNG's way through the CLI; the library test above covers it.)
    heads = {".gif": b"GIF8", ".html": b"<!DOC"}
    for suffix, head in heads.items():
        out = tmp_path / f"p{suffix}"
        r = run("show", str(plan), "-o", str(out))
        assert r.returncode == 0, r.stderr
        assert out.read_bytes()[:5].startswith(head)
    pytest.importorskip("imageio_ffmpeg")
    r = run("show", str(plan), "-o", str(tmp_path / "p.mp4"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p.mp4").read_bytes()[4:8] == b"ftyp"


def test_show_refuses_what_it_cannot_do(tmp_path: Path) -> None:
    scene = str(DATA / "paper-fig1.json")
    r = run("show", scene, "-o", str(tmp_path / "s.gif"))
    assert r.returncode == 2 and "needs a plan" in r.stderr and "Traceback" not in r.stderr
    r = run("show", scene, "-o", str(tmp_path / "s.avi"))
    assert r.returncode == 2 and "--output" in r.stderr
    assert not list(tmp_path.iterdir())
