"""The contract's outcome vocabulary: the same word from every planner for the same event."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import rect, scene_of
from rearrange import Scene, plan
from rearrange.planners import PLANNERS, exact
from rearrange.planners.common import solved
from rearrange.result import Status

EXE = str(Path(sys.executable).with_name("rearrange"))


def _too_many() -> Scene:
    # One object more than the exact planner's bit sets hold, all at their goals.
    n = exact.MAX_OBJECTS + 1
    return scene_of([rect(k, 1, 1, (2 * (k % 40) + 1, 2 * (k // 40) + 1),
                          (2 * (k % 40) + 1, 2 * (k // 40) + 1)) for k in range(n)])


def test_words_are_the_contracts() -> None:
    assert [s.value for s in Status] == ["optimal", "feasible", "infeasible", "no plan found",
                                         "unsupported", "internal error"]
    assert [s for s in Status if s.solved] == [Status.OPTIMAL, Status.FEASIBLE]


@pytest.mark.parametrize(("old", "new"), [("timeout", Status.NO_PLAN),
                                          ("proven infeasible", Status.INFEASIBLE),
                                          ("error", Status.ERROR),
                                          ("feasible", Status.FEASIBLE)])
def test_old_words_are_read(old: str, new: Status) -> None:
    assert Status.parse(old) is new


@pytest.mark.parametrize("planner", sorted(PLANNERS))
def test_stopped_before_any_plan_is_no_plan_found(planner: str) -> None:
    # One event (the budget ends before a plan exists), one word from every planner.
    scene = scene_of([rect(1, 20, 20, (20, 50), (50, 50)), rect(2, 20, 20, (50, 50), (80, 50)),
                      rect(3, 20, 20, (80, 50), (20, 50))])
    res = plan(scene, planner=planner, seed=0, time_limit=None, iterations=0)
    assert res.status in (Status.NO_PLAN, Status.FEASIBLE, Status.OPTIMAL), res.message
    if res.plan is None:
        assert res.status is Status.NO_PLAN


def test_too_large_for_exact_is_unsupported() -> None:
    res = plan(_too_many(), planner="exact", seed=0, time_limit=5.0)
    assert res.status is Status.UNSUPPORTED and res.plan is None
    assert f"at most {exact.MAX_OBJECTS} objects" in res.message


def test_an_invalid_plan_built_by_a_planner_is_an_internal_error(swap_pair: Scene) -> None:
    # "a" set down on "b": the simulator refuses it, so the planner reports its own bug.
    res = solved(swap_pair, [(0, swap_pair.starts[1])], "test")
    assert res.status is Status.ERROR and res.plan is None
    assert res.message.startswith("internal error")
    assert np.isinf(res.cost)


def test_cli_prints_the_outcome_word_and_exits_1(tmp_path: Path) -> None:
    path = tmp_path / "many.json"
    _too_many().save(path)
    run = subprocess.run([EXE, "plan", str(path), "--planner", "exact", "-t", "5"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1
    assert run.stderr.startswith("rearrange: unsupported (exact): exact: at most ")
    assert len(run.stderr.strip().splitlines()) == 1
