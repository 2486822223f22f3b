"""End-to-end through the installed console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import DATA
from rearrange import InputError

EXE = str(Path(sys.executable).parent / "rearrange")


def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=timeout)


def test_help_for_every_command() -> None:
    for cmd in (
        "plan",
        "validate",
        "generate",
        "convert",
        "show",
        "planners",
        "experiment",
        "bench",
    ):
        r = run(cmd, "--help")
        assert r.returncode == 0, (cmd, r.stderr)
        assert "Usage" in r.stdout


def test_planners_lists_one_per_line() -> None:
    from rearrange.planners import DEFAULT_PLANNER, PLANNERS

    r = run("planners")
    lines = r.stdout.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines] == list(PLANNERS)
    assert any(ln.startswith(DEFAULT_PLANNER) and "(default)" in ln for ln in lines)


def test_plan_bundled_example_and_validate(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    png = tmp_path / "plan.png"
    r = run("plan", "--seed", "1", "--time-limit", "3", "-o", str(out), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert "path_length:" in r.stdout and "goal" in r.stdout
    data = json.loads(out.read_text())
    # The bounds next to the plan: the example needs 8 actions, and its path bound is proven.
    assert "action_bound: 8" in r.stdout
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("path_bound: "))
    assert 0 < float(line.split()[1]) <= data["metrics"]["path_length"]
    assert data["format"] == "rearrange-plan/1" and data["seed"] == 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    v = run("validate", str(out))
    assert v.returncode == 0, v.stderr
    assert f"path_length: {data['metrics']['path_length']:.2f}" in v.stdout
    assert f"actions: {data['metrics']['actions']}" in v.stdout


@pytest.mark.parametrize("planner", ["greedy", "clear-then-place"])
def test_same_seed_same_plan(tmp_path: Path, planner: str) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for p in (a, b):
        r = run("plan", str(DATA / "paper-fig1.json"), "-p", planner, "--seed", "4", "-o", str(p))
        assert r.returncode == 0, r.stderr
    assert json.loads(a.read_text())["actions"] == json.loads(b.read_text())["actions"]


def test_generate_show_and_plan(tmp_path: Path) -> None:
    scene = tmp_path / "s.json"
    r = run(
        "generate",
        "--objects",
        "6",
        "--density",
        "0.2",
        "--shape",
        "mixed",
        "--seed",
        "3",
        "-o",
        str(scene),
    )
    assert r.returncode == 0, r.stderr
    assert len(json.loads(scene.read_text())["objects"]) == 6
    png = tmp_path / "s.png"
    assert run("show", str(scene), "-o", str(png)).returncode == 0
    assert png.stat().st_size > 1000
    r = run("plan", str(scene), "-p", "greedy", "-q")
    assert r.returncode == 0 and "actions:" in r.stdout
    r = run("generate", "--objects", "5", "--density", "0.99", "-o", str(tmp_path / "x.json"))
    assert r.returncode == 2 and "--density" in r.stderr
    assert not (tmp_path / "x.json").exists()


def test_show_plan(tmp_path: Path) -> None:
    png = tmp_path / "p.png"
    r = run("show", str(DATA / "paper-table4-plan.json"), "-o", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_no_plan_exits_1(tmp_path: Path) -> None:
    # Two squares swapping places in a workspace with no room for a buffer.
    scene = {
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 40, "ymax": 20},
        "objects": [
            {
                "id": 1,
                "shape": {"type": "rectangle", "width": 20, "height": 20},
                "start": {"x": 10, "y": 10},
                "goal": {"x": 30, "y": 10},
            },
            {
                "id": 2,
                "shape": {"type": "rectangle", "width": 20, "height": 20},
                "start": {"x": 30, "y": 10},
                "goal": {"x": 10, "y": 10},
            },
        ],
    }
    p = tmp_path / "tight.json"
    p.write_text(json.dumps(scene))
    out = tmp_path / "plan.json"
    r = run("plan", str(p), "-p", "greedy", "-t", "2", "-o", str(out))
    assert r.returncode == 1
    assert "no plan" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize(("args", "line"), [
    (("--objects", "0", "--density", "0.3"),
     "rearrange: --objects: must be a whole number in [1, 100000], got 0"),
    (("--objects", "5", "--density", "1.5"), "rearrange: --density: 1.5 would need footprints"),
    (("--objects", "5", "--density", "0.3", "--shape", "star"), "rearrange: --shape: unknown"),
    (("--objects", "5", "--density", "0.3", "--width", "-1"), "rearrange: --width: must be"),
])
def test_generate_checks_are_the_generators_named_by_option(tmp_path: Path, args: tuple,
                                                             line: str) -> None:
    # One set of rules (the library's); the CLI only renames the field to its option.
    out = tmp_path / "x.json"
    r = run("generate", *args, "-o", str(out))
    assert r.returncode == 2 and r.stderr.startswith(line), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
    from rearrange.generate import generate

    kw = dict(zip(args[::2], args[1::2], strict=True))
    with pytest.raises(InputError) as info:
        generate(int(kw["--objects"]), float(kw["--density"]), kw.get("--shape", "circle"),
                 width=float(kw.get("--width", 1000)))
    assert f"--{info.value.field}" == line.split(": ")[1] or info.value.field == "n"


def test_plan_writes_the_certificate_of_an_infeasible_scene(tmp_path: Path) -> None:
    from rearrange import Scene
    from rearrange.bounds.reach import check_certificate

    scene = tmp_path / "jam.json"
    disc = {"type": "circle", "radius": 1}
    scene.write_text(json.dumps({
        "format": "rearrange-scene/1",
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 4, "ymax": 2},
        "objects": [{"id": 1, "shape": disc, "start": {"x": 1, "y": 1}, "goal": {"x": 3, "y": 1}},
                    {"id": 2, "shape": disc, "start": {"x": 3, "y": 1}, "goal": {"x": 1, "y": 1}}],
    }))
    cert = tmp_path / "cert.json"
    r = run("plan", str(scene), "--planner", "dependency", "--time-limit", "3",
            "--certificate", str(cert))
    assert r.returncode == 1
    assert "infeasible (dependency): proven by reachable regions" in r.stderr
    doc = json.loads(cert.read_text())
    assert doc["format"] == "rearrange-certificate/1" and doc["unreachable"] == [1, 2]
    check = check_certificate(Scene.load(scene), doc)
    assert check.closed and check.infeasible, check.reason
    bad = run("plan", str(scene), "--certificate", str(tmp_path / "cert.txt"))
    assert bad.returncode == 2 and "--certificate" in bad.stderr
