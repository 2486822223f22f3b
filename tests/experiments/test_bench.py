"""``run_bench``: suites x planners into tables, resumable (the suites: test_suites.py)."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import pytest

from rearrange import InputError, Plan, validate
from rearrange.bounds.path import POINT_SLACK
from rearrange.experiments import suites
from rearrange.experiments.bench import run_bench
from rearrange.experiments.runner import read_records
from rearrange.planners import PLANNERS


def available(*names: str) -> list[str]:
    """The named planners whose modules exist yet (others are written in parallel)."""
    return [p for p in names if importlib.util.find_spec(PLANNERS[p].module) is not None]


PLANNERS_UNDER_TEST = available("greedy", "clear-then-place")


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def smoke_bench(tmp_path_factory: pytest.TempPathFactory) -> Any:
    if not PLANNERS_UNDER_TEST:
        pytest.skip("no baseline planner yet")
    out = tmp_path_factory.mktemp("bench")
    return run_bench("smoke", PLANNERS_UNDER_TEST, out, time_limit=5.0, progress=False)


def test_bench_writes_every_file(smoke_bench: Any) -> None:
    out: Path = smoke_bench.out_dir
    for name in ("results.jsonl", "scenes.jsonl", "bench.json", "instances.csv", "summary.csv",
                 "summary.md", "actions_ratio.png", "path_ratio.png"):
        assert (out / name).stat().st_size > 0, name
    for png in ("actions_ratio.png", "path_ratio.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    n_inst = len(suites.suite("smoke"))
    rows = read_csv(out / "instances.csv")
    assert len(rows) == n_inst * len(PLANNERS_UNDER_TEST) == len(smoke_bench.records)
    assert len(read_records(out / "results.jsonl")) == len(rows)
    md = (out / "summary.md").read_text()
    for p in PLANNERS_UNDER_TEST:
        assert f"| all | {p} | {n_inst}/{n_inst} |" in md
    assert smoke_bench.ok and str(smoke_bench) == md


def test_bench_numbers_are_sane(smoke_bench: Any) -> None:
    scenes = {name: sc for name, sc in suites.scenes("smoke")}
    for rec in smoke_bench.records:
        scene = scenes[rec["meta"]["instance"]]
        assert rec["solved"] and rec["valid"], rec["error"]
        assert rec["action_bound"] >= int(scene.misplaced.sum())
        assert rec["actions"] >= rec["action_bound"]
        assert rec["loaded_path"] >= rec["direct_path"] - 1e-9
        assert rec["path_length"] >= rec["loaded_path"]
        assert math.isclose(rec["actions_ratio"], rec["actions"] / rec["action_bound"])
        assert 0 <= rec["time_s"] < 5.0 + 1.0
        # Smoke scenes are small: every one has the proven path bound, below the plan's path
        # (and at most the tolerance slack of each carry below the direct path).
        slack = 2 * POINT_SLACK * rec["actions"]
        assert rec["direct_path"] - slack <= rec["path_bound"] <= rec["path_length"] + 1e-9
        assert math.isclose(rec["path_gap"], rec["path_length"] / rec["path_bound"])
    rows = read_csv(smoke_bench.out_dir / "summary.csv")
    by = {(r["cell"], r["planner"]): r for r in rows}
    for p in PLANNERS_UNDER_TEST:
        total = by[("all", p)]
        assert total["instances"] == "4" and total["solved"] == "4"
        assert float(total["success_rate"]) == 1.0 and total["invalid"] == "0"
        assert float(total["actions_ratio_mean"]) >= 1.0
        assert float(total["actions_ratio_max"]) >= float(total["actions_ratio_mean"])
        mine = [r for r in smoke_bench.records if r["planner"] == p]
        assert math.isclose(float(total["path_ratio_mean"]),
                            sum(r["path_ratio"] for r in mine) / len(mine))
        assert total["path_gap_count"] == "4" and float(total["path_gap_mean"]) >= 1.0
        # Cells by object count: two scenes of 2 objects, one of 3, the example's 7.
        assert by[("n=2", p)]["instances"] == "2" and by[("n=7", p)]["instances"] == "1"


def test_bench_resumes_without_replanning(smoke_bench: Any,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    def no_planning(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("planner called on a finished task")

    monkeypatch.setattr("rearrange.api.plan", no_planning)
    monkeypatch.setattr("rearrange.bounds.lower_bounds", no_planning)
    again = run_bench("smoke", PLANNERS_UNDER_TEST, smoke_bench.out_dir, time_limit=5.0,
                      progress=False)
    assert again.records == smoke_bench.records and again.summary == smoke_bench.summary


def test_bench_plans_validate(tmp_path: Path) -> None:
    # Every record of a bench run comes from a validated plan; check one through the plan JSON.
    if not PLANNERS_UNDER_TEST:
        pytest.skip("no baseline planner yet")
    from rearrange.experiments.runner import Task, run_task

    for name, scene in suites.scenes("smoke"):
        rec = run_task(Task(key=name, scene=scene.to_dict(), planner=PLANNERS_UNDER_TEST[0],
                            keep_plan=True))
        assert validate(Plan.from_dict(rec["plan"]), scene).valid


def test_bench_refuses_bad_input(tmp_path: Path) -> None:
    out = tmp_path / "x"
    with pytest.raises(InputError) as e:
        run_bench("nosuch", ["greedy"], out, progress=False)
    assert e.value.field == "suite" and "known: smoke" in e.value.message
    with pytest.raises(InputError) as e:
        run_bench("smoke", ["greedy", "nosuch"], out, progress=False)
    assert e.value.field == "planners" and "greedy" in e.value.message
    with pytest.raises(InputError) as e:
        run_bench("smoke", [], out, progress=False)
    assert e.value.field == "planners"
    with pytest.raises(InputError) as e:
        run_bench("smoke", ["greedy"], out, time_limit=0.0, progress=False)
    assert e.value.field == "time_limit"
    assert not out.exists()  # nothing written on bad input


def test_bench_refuses_other_settings_in_same_folder(tmp_path: Path) -> None:
    (tmp_path / "bench.json").write_text(json.dumps(
        {"suite": "smoke", "planners": ["greedy"], "runs": 10, "seed": 0, "time_limit": 2.0,
         "bound_time": 2.0}))
    with pytest.raises(InputError) as e:
        run_bench("smoke", ["greedy"], tmp_path, time_limit=3.0, progress=False)
    assert e.value.field == "out_dir" and "time_limit" in e.value.message
    assert not (tmp_path / "results.jsonl").exists()


def test_bench_through_the_console_script(tmp_path: Path) -> None:
    import shutil
    import subprocess
    import sys

    exe = shutil.which("rearrange") or str(Path(sys.executable).parent / "rearrange")
    if not Path(exe).exists() or not PLANNERS_UNDER_TEST:
        pytest.skip("console script or planners not available")
    out = tmp_path / "b"
    ok = subprocess.run([exe, "bench", "--suite", "smoke", "--planners", PLANNERS_UNDER_TEST[0],
                         "-o", str(out), "--time-limit", "5"], capture_output=True, text=True,
                        timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert f"| all | {PLANNERS_UNDER_TEST[0]} | 4/4 |" in ok.stdout
    bad = subprocess.run([exe, "bench", "--suite", "nope", "--planners", "greedy", "-o",
                          str(tmp_path / "c")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and not (tmp_path / "c").exists()
    assert bad.stderr.strip().count("\n") == 0 and "--suite" in bad.stderr
