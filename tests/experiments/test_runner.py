"""The sweep runner: executors agree, resuming skips finished tasks, broken files are survived."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rearrange import Plan, Scene, validate
from rearrange.bounds import lower_bounds
from rearrange.experiments.runner import (
    Task,
    failed_run,
    jsonable,
    read_records,
    run_local_cluster,
    run_task,
    run_tasks,
)
from rearrange.plans import Action
from rearrange.result import Result, Status

#: Fields that depend on the clock, not on the seed.
TIMING = ("time_s", "stats", "info")


def deterministic(rec: dict[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in rec.items() if k not in TIMING}
    if "plan" in out:
        metrics = {k: v for k, v in out["plan"]["metrics"].items() if k != "planning_time_s"}
        out["plan"] = {**out["plan"], "metrics": metrics}
    return out


@pytest.fixture
def scenes(swap_pair: Scene, trivial: Scene, cycle3: Scene, done: Scene,
           example: Scene) -> dict[str, Scene]:
    return {"swap": swap_pair, "trivial": trivial, "cycle3": cycle3, "done": done,
            "example": example}


@pytest.fixture
def tasks(scenes: dict[str, Scene]) -> list[Task]:
    return [Task(key=f"{name}/s{seed}", scene=sc.to_dict(), planner="greedy", seed=seed,
                 time_limit=5.0, meta={"scene": name}, keep_plan=True)
            for name, sc in scenes.items() for seed in (0, 1)]


def check_record(rec: dict[str, Any], scene: Scene) -> None:
    """A solved record carries a plan that validates and metrics that match it."""
    assert rec["solved"] and rec["valid"] and rec["status"] in ("feasible", "optimal")
    plan = Plan.from_dict(rec["plan"])
    check = validate(plan, scene)
    assert check.valid, check.reason
    assert rec["actions"] == check.metrics.actions == len(plan.actions)
    assert rec["buffer_moves"] == check.metrics.buffer_moves
    assert math.isclose(rec["path_length"], check.metrics.path_length)
    b = lower_bounds(scene, time_limit=1.0)
    assert rec["action_bound"] == b.action_bound
    assert math.isclose(rec["direct_path"], b.direct_path)
    # Lower bounds hold for every valid plan.
    assert rec["actions"] >= rec["action_bound"]
    assert rec["loaded_path"] >= rec["direct_path"] - 1e-9


def test_inline_run_validates_every_plan(tmp_path: Path, tasks: list[Task],
                                         scenes: dict[str, Scene]) -> None:
    recs = run_tasks(tasks, tmp_path, progress=False)
    assert [r["key"] for r in recs] == [t.key for t in tasks]
    for rec in recs:
        check_record(rec, scenes[rec["meta"]["scene"]])
    done = next(r for r in recs if r["meta"]["scene"] == "done")
    assert done["actions"] == 0 and done["actions_ratio"] == 1.0
    # The file holds exactly the returned records, one line each.
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert [json.loads(line) for line in lines] == recs


def test_process_pool_and_dask_match_inline(tmp_path: Path, tasks: list[Task]) -> None:
    pytest.importorskip("distributed")
    inline = run_tasks(tasks, tmp_path / "inline", progress=False)
    pool = run_tasks(tasks, tmp_path / "pool", workers=2, progress=False)
    with run_local_cluster(n_workers=2, processes=True) as address:
        assert address.startswith("tcp://127.0.0.1:")
        dask = run_tasks(tasks, tmp_path / "dask", scheduler=address, progress=False)
    for a, b, c in zip(inline, pool, dask, strict=True):
        assert deterministic(a) == deterministic(b) == deterministic(c)
    assert [r["key"] for r in dask] == [t.key for t in tasks]
    assert len(read_records(tmp_path / "dask" / "results.jsonl")) == len(tasks)


class Counting:
    """A task function that counts its calls and can fail at a chosen call (an interrupt)."""

    def __init__(self, fail_at: int | None = None, error: type[BaseException] = KeyboardInterrupt):
        self.calls: list[str] = []
        self.fail_at = fail_at
        self.error = error

    def __call__(self, task: Task) -> dict[str, Any]:
        if self.fail_at is not None and len(self.calls) == self.fail_at:
            raise self.error("stopped")
        self.calls.append(task.key)
        return {"key": "ignored: the runner uses the task's key", "value": task.seed * 10,
                "tuple": (1, 2), "nan": float("nan")}


def toy_tasks(n: int) -> list[Task]:
    scene = {"workspace": {"xmin": 0, "ymin": 0, "xmax": 1, "ymax": 1}, "objects": []}
    return [Task(key=f"t{k}", scene=scene, planner="none", seed=k) for k in range(n)]


def test_resume_skips_finished_tasks(tmp_path: Path) -> None:
    tasks = toy_tasks(6)
    first = Counting()
    run_tasks(tasks[:2], tmp_path, fn=first, progress=False)
    assert first.calls == ["t0", "t1"]
    # An interrupt after two more tasks: those two are recorded, nothing else.
    broken = Counting(fail_at=2)
    with pytest.raises(KeyboardInterrupt):
        run_tasks(tasks, tmp_path, fn=broken, progress=False)
    assert broken.calls == ["t2", "t3"]
    assert sorted(read_records(tmp_path / "results.jsonl")) == ["t0", "t1", "t2", "t3"]
    again = Counting()
    recs = run_tasks(tasks, tmp_path, fn=again, progress=False)
    assert again.calls == ["t4", "t5"]
    assert [r["key"] for r in recs] == [t.key for t in tasks]
    # Records are stored as JSON: the task's key, tuples as lists, NaN as null.
    assert [r["value"] for r in recs] == [10 * k for k in range(6)]
    assert recs[0]["tuple"] == [1, 2] and recs[0]["nan"] is None
    nothing = Counting()
    assert run_tasks(tasks, tmp_path, fn=nothing, progress=False) == recs
    assert nothing.calls == []


def test_truncated_last_line_is_ignored(tmp_path: Path) -> None:
    tasks = toy_tasks(4)
    run_tasks(tasks[:2], tmp_path, fn=Counting(), progress=False)
    path = tmp_path / "results.jsonl"
    whole = path.read_bytes()
    path.write_bytes(whole + b'{"key": "t2", "val')  # killed in the middle of a write
    assert sorted(read_records(path)) == ["t0", "t1"]
    count = Counting()
    recs = run_tasks(tasks, tmp_path, fn=count, progress=False)
    assert count.calls == ["t2", "t3"]
    lines = path.read_bytes().splitlines()
    assert len(lines) == 4 and [json.loads(x)["key"] for x in lines] == ["t0", "t1", "t2", "t3"]
    assert [r["key"] for r in recs] == ["t0", "t1", "t2", "t3"]


def test_complete_last_line_without_newline_is_kept(tmp_path: Path) -> None:
    tasks = toy_tasks(4)
    run_tasks(tasks[:2], tmp_path, fn=Counting(), progress=False)
    path = tmp_path / "results.jsonl"
    path.write_bytes(path.read_bytes().rstrip(b"\n") + b"\n\nnot json\n"
                     + path.read_bytes().splitlines()[0].replace(b'"t0"', b'"t2"'))
    count = Counting()
    recs = run_tasks(tasks, tmp_path, fn=count, progress=False)
    assert count.calls == ["t3"]  # t2's line is complete, only its newline was missing
    assert [r["key"] for r in recs] == ["t0", "t1", "t2", "t3"]
    assert [r["value"] for r in recs] == [0, 10, 0, 30]
    assert path.read_bytes().endswith(b"\n")
    assert sorted(read_records(path)) == ["t0", "t1", "t2", "t3"]


def test_duplicate_keys_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="t0"):
        run_tasks(toy_tasks(2) + toy_tasks(1), tmp_path, fn=Counting(), progress=False)


def test_fn_error_stops_the_run_but_keeps_finished(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError):
        run_tasks(toy_tasks(3), tmp_path, fn=Counting(fail_at=1, error=RuntimeError),
                  progress=False)
    assert list(read_records(tmp_path / "results.jsonl")) == ["t0"]


def test_invalid_plan_is_never_solved(monkeypatch: pytest.MonkeyPatch, swap_pair: Scene) -> None:
    # A "planner" that claims success with a plan setting "a" down on top of "b".
    a, b = swap_pair.objects
    bad = Plan(scene=swap_pair, actions=(Action(object=a.id, pick=a.start, place=b.start),))

    def fake_plan(scene: Scene, **kwargs: Any) -> Result:
        return Result(Status.FEASIBLE, bad, cost=1.0, info={"geometry": object(), "n": 2})

    monkeypatch.setattr("rearrange.api.plan", fake_plan)
    rec = run_task(Task(key="bad", scene=swap_pair.to_dict(), planner="greedy"))
    # The planner's word stays; the validator's verdict is recorded beside it.
    assert rec["status"] == "feasible" and not rec["solved"] and rec["valid"] is False
    assert failed_run(rec)
    assert "step 1" in rec["error"] and rec["actions"] is None
    assert rec["info"] == {"n": 2}  # what JSON cannot hold is left out
    json.dumps(rec, allow_nan=False)


def test_planner_exception_becomes_error_record(monkeypatch: pytest.MonkeyPatch,
                                                trivial: Scene) -> None:
    def broken(scene: Scene, **kwargs: Any) -> Result:
        raise ZeroDivisionError("boom")

    monkeypatch.setattr("rearrange.api.plan", broken)
    rec = run_task(Task(key="x", scene=trivial.to_dict(), planner="greedy", bound_time=None))
    assert rec["status"] == "internal error" and rec["error"] == "ZeroDivisionError: boom"
    assert rec["valid"] is None and failed_run(rec)
    assert not rec["solved"] and rec["action_bound"] is None
    assert math.isclose(rec["direct_path"], 2 * math.hypot(70, 70))


def test_no_plan_is_recorded_as_unsolved(monkeypatch: pytest.MonkeyPatch, trivial: Scene) -> None:
    monkeypatch.setattr("rearrange.api.plan", lambda scene, **kw: Result(
        Status.NO_PLAN, None, message="out of time", stats=[{"best": math.inf}]))
    rec = run_task(Task(key="x", scene=trivial.to_dict(), planner="greedy",
                        bounds={"action_bound": 2, "direct_path": 1.5}))
    assert rec["status"] == "no plan found" and not rec["solved"]
    assert rec["message"] == "out of time"
    assert rec["action_bound"] == 2 and rec["direct_path"] == 1.5
    assert rec["stats"] == [{"best": None}]
    assert rec["valid"] is None and not failed_run(rec)


@pytest.mark.parametrize(("old", "new"), [
    ({"status": "invalid", "valid": False}, {"status": "feasible", "valid": False}),
    ({"status": "error", "valid": False}, {"status": "internal error", "valid": None}),
    ({"status": "timeout", "valid": False}, {"status": "no plan found", "valid": None}),
    ({"status": "proven infeasible", "valid": False}, {"status": "infeasible", "valid": None}),
    ({"status": "optimal", "valid": True}, {"status": "optimal", "valid": True}),
])
def test_old_records_read_in_todays_words(tmp_path: Path, old: dict[str, Any],
                                          new: dict[str, Any]) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps({"key": "k", **old}) + "\n")
    assert read_records(path)["k"] == {"key": "k", **new}


def test_jsonable() -> None:
    data = {"a": np.float64(1.5), "b": np.arange(3), "c": {3, 1, 2}, "d": (math.inf,),
            "e": Status.OPTIMAL, 7: np.int64(4), "f": len, ("t",): 1}
    assert jsonable(data) == {"a": 1.5, "b": [0, 1, 2], "c": [1, 2, 3], "d": [None],
                              "e": "optimal", "7": 4}


def test_runs_far_past_the_time_limit_are_flagged(monkeypatch: pytest.MonkeyPatch,
                                                  trivial: Scene) -> None:
    def slow(scene: Scene, **kwargs: Any) -> Result:
        return Result(Status.NO_PLAN, None, runtime=(kwargs["time_limit"] or 1.0) * 3)

    monkeypatch.setattr("rearrange.api.plan", slow)
    assert run_task(Task(key="x", scene=trivial.to_dict(), planner="greedy", time_limit=2.0,
                         bound_time=None))["over_time"]
    rec = run_task(Task(key="x", scene=trivial.to_dict(), planner="greedy", time_limit=None,
                        iterations=5, bound_time=None))
    assert rec["status"] == "no plan found" and not rec["over_time"]


def test_unreachable_scheduler_is_bad_input() -> None:
    pytest.importorskip("distributed")
    from rearrange import InputError
    from rearrange.experiments.runner import check_scheduler

    with pytest.raises(InputError) as e:
        check_scheduler("tcp://127.0.0.1:1", timeout=0.5)
    assert e.value.field == "scheduler" and "127.0.0.1:1" in e.value.message
