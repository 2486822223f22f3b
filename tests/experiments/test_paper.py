"""The paper's experiments: files, CSV rows, valid plans, determinism, resume, the command line.

Sizes are tiny (1-3 runs, a few GA iterations, a 2 x 2 corner of the P(c) x P(m) grid) so that the
file stays fast; what is checked is what the full-size runs rely on.
"""

from __future__ import annotations

import csv
import itertools
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rearrange.api
from rearrange import Plan, Scene, validate
from rearrange.experiments import paper
from rearrange.experiments.runner import RESULTS
from rearrange.plans import Action

PNG = b"\x89PNG\r\n\x1a\n"


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def records(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / RESULTS).read_text().splitlines() if line]


def is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == PNG and path.stat().st_size > 5000


def without(table: list[dict[str, str]], *columns: str) -> list[dict[str, str]]:
    """Rows minus the named columns (run times differ between runs)."""
    return [{k: v for k, v in r.items() if k not in columns} for r in table]


def plan_of_table(table: list[dict[str, str]], scene: Scene) -> Plan:
    """Rebuild a plan from a Table 4-style CSV: proves the table alone is a runnable plan."""
    ids = {str(o.id): o.id for o in scene.objects}

    def pose(r: dict[str, str], n: str) -> dict[str, float]:
        return {"x": float(r[f"x{n}"]), "y": float(r[f"y{n}"]), "theta": float(r[f"theta{n}"])}

    actions = tuple(Action(object=ids[r["ID"]], pick=pose(r, "1"), place=pose(r, "2"))
                    for r in table)
    return Plan(scene=scene, actions=actions)


class Calls:
    """Stands in for rearrange.api.plan: counts calls and fails, so a resumed run must not call."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        self.n += 1
        raise AssertionError("planner called on a resumed run")


# ---- module-scoped runs (each experiment once, shared by the tests that read its files) ------
@pytest.fixture(scope="module")
def conv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("convergence")
    paper.convergence(out, runs=2, iterations=4, seed=3, progress=False, grid=(0.1, 0.9))
    return out


@pytest.fixture(scope="module")
def comp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("compare")
    paper.compare(out, runs=3, iterations=4, seed=1, progress=False,
                  planners=("constructive", "ga", "greedy"))
    return out


# ---- constructive ----------------------------------------------------------------------------
def test_constructive_files_rows_and_valid_table(tmp_path: Path, example: Scene) -> None:
    summary = paper.run_experiment("constructive", tmp_path, runs=2, seed=0, progress=False)
    assert summary == tmp_path / paper.SUMMARY
    for name in ("fig4.png", "fig5.png"):
        assert is_png(tmp_path / name)
    recs = records(tmp_path)
    assert len(recs) == 2 and all(r["solved"] and r["valid"] for r in recs)
    first = next(r for r in recs if r["seed"] == 0)
    # Fig. 4: one row per iteration of the first run (its first entry is iteration 1), ten traces.
    fig4 = rows(tmp_path / "fig4.csv")
    assert len(fig4) == len(first["stats"]) and len(fig4[0]) == 1 + paper.FIG4_SOLUTIONS
    # Every trace starts at the start state's Phi12 (the paper: "identical values") and ends at 0.
    traces = [[float(r[c]) for r in fig4 if r[c]] for c in list(fig4[0])[1:]]
    assert len({t[0] for t in traces}) == 1 and all(t[-1] == 0.0 for t in traces)
    # Fig. 5: one bar per finished solution, each a valid plan whose path the CSV reports.
    pop = [Plan.model_validate(p) for p in first["info"]["population"]]
    fig5 = rows(tmp_path / "fig5.csv")
    assert len(fig5) == len(pop) == first["info"]["finished"]
    for r, p in zip(fig5, pop, strict=True):
        check = validate(p)
        assert check.valid and r["valid"] == "True"
        assert float(r["path_length"]) == pytest.approx(check.metrics.path_length)
        assert int(r["steps"]) == len(p.actions)
    # Table 4: the returned plan's steps; the table alone replays as a valid plan.
    table = rows(tmp_path / "table4.csv")
    assert list(table[0]) == list(paper.INSTRUCTION_COLUMNS)
    assert len(table) == first["actions"]
    rebuilt = validate(plan_of_table(table, example))
    assert rebuilt.valid and rebuilt.metrics.path_length == pytest.approx(first["path_length"])
    text = summary.read_text()
    steps = [int(r["steps"]) for r in fig5]
    assert "paper: 11-18" in text and "| t | ID | x1 |" in text
    assert len(rows(tmp_path / "runs.csv")) == 2
    assert str(min(steps)) in text


# ---- convergence -----------------------------------------------------------------------------
def test_convergence_files_and_rows(conv: Path) -> None:
    for name in ("fig6.png", "fig7.png", paper.SUMMARY):
        assert (conv / name).exists()
    assert is_png(conv / "fig6.png") and is_png(conv / "fig7.png")
    recs = records(conv)
    assert len(recs) == 2 * 2 * 2
    assert {(r["meta"]["pc"], r["meta"]["pm"]) for r in recs} == {
        (0.1, 0.1), (0.1, 0.9), (0.9, 0.1), (0.9, 0.9)}
    # The runner validated every plan against the scene; none is invalid.
    assert all(r["solved"] and r["valid"] and r["status"] != "invalid" for r in recs)
    assert all(r["params"]["crossover"] == r["meta"]["pc"] for r in recs)
    assert all(r["iterations_done"] <= 4 for r in recs)
    fig7 = rows(conv / "fig7.csv")
    assert len(fig7) == 4
    for row in fig7:
        cell = [r["path_length"] for r in recs
                if (r["meta"]["pc"], r["meta"]["pm"]) == (float(row["pc"]), float(row["pm"]))]
        assert float(row["mean_path"]) == pytest.approx(np.mean(cell))
        assert int(row["solved"]) == 2
    fig6 = rows(conv / "fig6.csv")
    # Fig. 6 is the P(c) = 0.1 row: one curve per P(m); the initial population plus 4 iterations.
    assert list(fig6[0]) == ["iteration", "P(m)=0.1", "P(m)=0.9"]
    assert len(fig6) == 5
    for col in ("P(m)=0.1", "P(m)=0.9"):
        curve = [float(r[col]) for r in fig6]
        assert all(b <= a + 1e-9 for a, b in itertools.pairwise(curve))
        finals = [r["stats"][-1]["best"] for r in recs
                  if r["meta"]["pc"] == 0.1 and f"P(m)={r['meta']['pm']:g}" == col]
        assert curve[-1] == pytest.approx(np.mean(finals))
    assert len(rows(conv / "runs.csv")) == 8


def test_convergence_resume_makes_no_planner_calls(
    conv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    again = tmp_path / "again"
    shutil.copytree(conv, again)
    calls = Calls()
    monkeypatch.setattr(rearrange.api, "plan", calls)
    paper.convergence(again, runs=2, iterations=4, seed=3, progress=False, grid=(0.1, 0.9))
    assert calls.n == 0
    assert (again / "fig7.csv").read_text() == (conv / "fig7.csv").read_text()
    assert len(records(again)) == 8


def test_convergence_is_deterministic_for_a_seed(conv: Path, tmp_path: Path) -> None:
    # A fresh folder, so every run is planned again (the runner's own tests show that a process
    # pool or Dask gives the same records as inline). One run per cell with the same base seed is
    # the first run of each cell of the fixture: the same seed, so the same results.
    paper.convergence(tmp_path, runs=1, iterations=4, seed=3, progress=False, grid=(0.1, 0.9))
    fresh = without(rows(tmp_path / "runs.csv"), "time_s")
    assert len(fresh) == 4
    assert fresh == [r for r in without(rows(conv / "runs.csv"), "time_s") if r["seed"] == "3"]


# ---- compare ---------------------------------------------------------------------------------
def test_compare_files_scenes_and_improvement(comp: Path, example: Scene) -> None:
    assert is_png(comp / "fig9.png")
    fig9 = rows(comp / "fig9.csv")
    assert len(fig9) == 3 * 3
    assert {r["planner"] for r in fig9} == {"constructive", "ga", "greedy"}
    scenes = [Scene.load(p) for p in sorted((comp / "scenes").glob("*.json"))]
    assert len(scenes) == 3
    # Run 0 is the example itself; the others move only the starts, inside the workspace.
    assert np.array_equal(scenes[0].starts, example.starts)
    for sc in scenes:
        assert np.array_equal(sc.goals, example.goals)
        assert [o.shape for o in sc.objects] == [o.shape for o in example.objects]
    assert not np.allclose(scenes[1].starts, example.starts)
    assert not np.allclose(scenes[1].starts, scenes[2].starts)
    # Same seed for every planner of a run.
    for run in range(3):
        assert len({r["seed"] for r in fig9 if r["run"] == str(run)}) == 1
    assert all(r["solved"] and r["valid"] for r in records(comp))
    by = {(r["run"], r["planner"]): float(r["path_length"]) for r in fig9}
    imp = [(by[(str(k), "greedy")] - by[(str(k), "ga")]) / by[(str(k), "greedy")]
           for k in range(3)]
    for r in fig9:
        if r["planner"] == "ga":
            assert float(r["improvement_vs_greedy"]) == pytest.approx(imp[int(r["run"])])
    assert f"{100 * np.mean(imp):+.1f} %" in (comp / paper.SUMMARY).read_text()


def test_compare_scenes_are_seeded(comp: Path) -> None:
    saved = [Scene.load(p) for p in sorted((comp / "scenes").glob("*.json"))]
    assert paper.compare_scenes(3, seed=1) == saved
    assert paper.compare_scenes(3, seed=2)[1] != saved[1]


def test_compare_resume_makes_no_planner_calls(
    comp: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    again = tmp_path / "again"
    shutil.copytree(comp, again)
    calls = Calls()
    monkeypatch.setattr(rearrange.api, "plan", calls)
    paper.compare(again, runs=3, iterations=4, seed=1, progress=False,
                  planners=("constructive", "ga", "greedy"))
    assert calls.n == 0
    assert without(rows(again / "fig9.csv"), "time_s") == without(rows(comp / "fig9.csv"),
                                                                  "time_s")


def test_random_start_is_well_formed_and_seeded(example: Scene) -> None:
    a = paper.random_start(example, np.random.default_rng(5))
    b = paper.random_start(example, np.random.default_rng(5))
    c = paper.random_start(example, np.random.default_rng(6))
    assert np.array_equal(a.starts, b.starts) and not np.array_equal(a.starts, c.starts)
    # Scene.from_dict checked it; the plain rules agree: inside, nothing overlaps at the start.
    again = Scene.from_dict(a.to_dict())
    assert np.array_equal(again.starts, a.starts)
    lay = a.layout()
    assert all(lay.is_free(k, a.starts[k]) for k in range(a.n))


def test_compare_planners_lists_the_papers_and_the_default() -> None:
    from rearrange import planners

    names = paper.compare_planners()
    assert names[:3] == ["constructive", "ga", "greedy"]
    assert planners.DEFAULT_PLANNER in names and len(names) == len(set(names))
    assert all(n in planners.PLANNERS for n in names if n != planners.DEFAULT_PLANNER)


def test_instructions_read_like_table_4(table4: Plan) -> None:
    rows4 = paper.instructions(table4)
    assert len(rows4) == 12
    assert rows4[0] == (1, 6, 184, 144, 23, 131, 85, 44)
    # The paper prints theta1 = 93 here (object 5's start heading); the pick pose is where the
    # object is, and step 6 left it at the buffer with -92.
    assert rows4[-1] == (12, 5, 203, 249, -92, 198, 205, -92)


def test_unknown_experiment_and_bad_runs_are_input_errors(tmp_path: Path) -> None:
    from rearrange.errors import InputError

    with pytest.raises(InputError, match="unknown experiment") as info:
        paper.run_experiment("fig10", tmp_path)
    assert info.value.field == "experiment"  # the CLI names it NAME
    with pytest.raises(InputError, match="must be >= 1") as info:
        paper.run_experiment("best", tmp_path, runs=0)
    assert info.value.field == "runs"  # the CLI names it --runs
    assert list(tmp_path.iterdir()) == []  # refused before anything is written


# ---- best, through the command line ----------------------------------------------------------
def test_cli_best_plan_is_the_shortest_valid_one(tmp_path: Path, example: Scene) -> None:
    exe = Path(sys.executable).with_name("rearrange")
    out = tmp_path / "best"
    proc = subprocess.run([str(exe), "experiment", "best", "-o", str(out), "--runs", "2",
                           "--iterations", "3", "--seed", "4"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == (out / paper.SUMMARY).read_text().strip()
    assert "Best GA plan" in proc.stdout and "| t | ID |" in proc.stdout
    runs = rows(out / "runs.csv")
    assert [r["seed"] for r in runs] == ["4", "5"]
    plan = Plan.load(out / "best_plan.json")
    check = validate(plan, example)
    assert check.valid
    assert check.metrics.path_length == pytest.approx(min(float(r["path_length"]) for r in runs))
    assert plan.planner == "ga" and plan.seed in (4, 5)
    table = rows(out / "table.csv")
    assert len(table) == len(plan.actions)
    assert validate(plan_of_table(table, example)).valid
    assert is_png(out / "fig8.png") and is_png(out / "fig8_steps.png")
    bad = subprocess.run([str(exe), "experiment", "nope", "-o", str(out)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown experiment" in bad.stderr
