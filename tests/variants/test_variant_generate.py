"""Generated variant scenes, through the API and the console script; plots of the variants."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rearrange import InputError, Plan, Scene, plan, validate
from rearrange.generate import generate, with_variants

EXE = str(Path(sys.executable).parent / "rearrange")


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=120)


def test_with_variants_adds_classes_tray_and_keep_out() -> None:
    base = generate(8, 0.3, "circle", seed=2, width=100, height=100)
    sc = with_variants(base, classes=3, tray=(20, 30), keep_out=[(0, 0, 20, 20)])
    assert sc.variants == {"class", "buffer-zones", "keep-out"}
    assert sorted(sc.classes) == ["c0", "c1", "c2"]
    assert sum(len(v) for v in sc.classes.values()) == 8
    zone = sc.buffer_zones[0]
    assert zone.pose.x - 10 > sc.workspace.xmax and zone.pose.y == 15
    mixed = with_variants(generate(6, 0.2, "mixed", seed=1, width=100, height=100), classes=1)
    for members in mixed.classes.values():
        assert len({mixed.objects[k].shape for k in members}) == 1


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"classes": 0}, "classes"), ({"tray": (0, 3)}, "tray"), ({"tray_only": True}, "tray_only"),
    ({"keep_out": [(5, 5, 1, 9)]}, "keep_out"), ({"keep_out": [(1, 2)]}, "keep_out")])
def test_with_variants_bad_arguments(kwargs: dict[str, object], field: str) -> None:
    base = generate(4, 0.2, "circle", seed=0, width=100, height=100)
    with pytest.raises(InputError) as err:
        with_variants(base, **kwargs)  # type: ignore[arg-type]
    assert err.value.field == field


@pytest.mark.slow
def test_generate_and_plan_through_the_cli(tmp_path: Path) -> None:
    scene_file, plan_file = tmp_path / "s.json", tmp_path / "p.json"
    r = run("generate", "-n", "8", "-d", "0.3", "--classes", "2", "--tray", "200,300",
            "--tray-only", "--keep-out", "0,0,250,250", "--seed", "4", "-o", str(scene_file))
    assert r.returncode == 0, r.stderr
    raw = json.loads(scene_file.read_text())
    assert raw["buffers_in_workspace"] is False and len(raw["keep_out"]) == 1
    assert {o["class"] for o in raw["objects"]} == {"c0", "c1"}
    # Planning through the API (the console script's plan command is tested elsewhere).
    res = plan(Scene.load(scene_file), time_limit=2.0, iterations=10)
    if res.plan is not None:
        res.plan.save(plan_file)
        assert validate(Plan.load(plan_file)).valid
        r = run("validate", str(plan_file))
        assert r.returncode == 0, r.stdout + r.stderr
    else:
        assert res.message


@pytest.mark.slow
@pytest.mark.parametrize(("flag", "value", "message"), [
    ("--tray", "1", "--tray: expected 2 comma-separated numbers"),
    ("--keep-out", "1,2,x,4", "--keep-out: expected 4 comma-separated numbers"),
    ("--classes", "0", "--classes: must be an integer >= 1")])
def test_generate_bad_variant_options(tmp_path: Path, flag: str, value: str, message: str) -> None:
    out = tmp_path / "s.json"
    r = run("generate", "-n", "4", "-d", "0.2", flag, value, "-o", str(out))
    assert r.returncode == 2 and r.stderr.strip().startswith(f"rearrange: {message}")
    assert not out.exists()


def test_plots_draw_zones_keep_out_and_classes(tmp_path: Path) -> None:
    from rearrange.plotting.scene import draw_plan, draw_scene, object_colors

    sc = with_variants(generate(6, 0.3, "circle", seed=3, width=100, height=100), classes=2,
                       tray=(30, 40), keep_out=[(0, 60, 30, 100)])
    ax = draw_scene(sc)
    gids = {c.get_gid() for c in ax.collections}
    assert {"buffer_zones", "keep_out", "starts", "goals"} <= gids
    assert ax.get_xlim()[1] > sc.buffer_zones[0].pose.x + 15
    colors = object_colors(sc)
    for members in sc.classes.values():
        assert len({colors[k] for k in members}) == 1
    r = plan(sc, planner="greedy", time_limit=3)
    if r.plan is not None:
        draw_plan(r.plan)


def test_generated_variant_scenes_plan_validly() -> None:
    for seed in range(3):
        sc = with_variants(generate(7, 0.35, "circle", seed=seed, width=100, height=100),
                           classes=1 + seed, tray=(25, 25), keep_out=[(40, 40, 60, 60)])
        for name in ("dependency", "greedy"):
            r = plan(sc, planner=name, time_limit=3, iterations=20)
            assert r.solved, r.message
            assert r.plan is not None and validate(r.plan).valid
            assert isinstance(Scene.from_dict(r.plan.scene.to_dict()), Scene)


def test_variant_suites_compare_like_with_like() -> None:
    from rearrange.experiments.suites import suite

    tray = suite("tray", runs=1)
    first = [i for i in tray if i.cell["density"] == 0.6 and i.cell["n"] == 10]
    scenes = [i.scene() for i in first]
    assert [i.cell["slots"] for i in first] == [0, 2, 5]
    assert scenes[0].variants == frozenset() and scenes[2].variants == {"buffer-zones"}
    assert all(s.objects == scenes[0].objects for s in scenes)
    r = scenes[0].objects[0].shape.radius  # type: ignore[union-attr]
    assert scenes[2].buffer_zones[0].shape.width == pytest.approx(5 * 2.2 * r)  # type: ignore[union-attr]
    unl = [i for i in suite("unlabeled", runs=1) if i.cell["n"] == 10][:3]
    made = [i.scene() for i in unl]
    assert [len(s.classes) for s in made] == [0, 1, 4]
    assert made[0].starts.tolist() == made[2].starts.tolist()
