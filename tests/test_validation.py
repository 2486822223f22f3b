"""Simulation and validation: the paper's Table 4 plan and corrupted plans."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

import rearrange
from conftest import DATA
from rearrange import Plan, Scene, validate
from rearrange.geometry import Layout
from rearrange.simulate import Reason, simulate


def _table4() -> dict[str, Any]:
    return json.loads((DATA / "paper-table4-plan.json").read_text())


def test_table4_is_valid(table4: Plan) -> None:
    v = validate(table4)
    assert v.valid, v.reason
    assert round(v.metrics.path_length, 2) == 1806.63
    assert round(v.metrics.loaded_path, 2) == 758.52
    assert round(v.metrics.empty_path, 2) == 1048.11
    assert v.metrics.actions == 12
    assert v.metrics.buffer_moves == 5
    assert table4.targets().count("buffer") == 5


def test_table4_round_trip(tmp_path, table4: Plan) -> None:
    path = tmp_path / "p.json"
    table4.save(path)
    data = json.loads(path.read_text())
    assert data["metrics"]["actions"] == 12
    assert [a["to"] for a in data["actions"]][:3] == ["buffer", "goal", "buffer"]
    again = Plan.load(path)
    assert again.actions == table4.actions and again.scene == table4.scene


def test_home_adds_legs(table4: Plan) -> None:
    home = table4.scene.replace(home={"x": 0, "y": 0})
    v = validate(table4, home)
    first, last = table4.actions[0].pick, table4.actions[-1].place
    extra = (first.x**2 + first.y**2) ** 0.5 + (last.x**2 + last.y**2) ** 0.5
    assert v.metrics.path_length == pytest.approx(1806.6309910708899 + extra)


@pytest.mark.parametrize(
    "corrupt, step, words, kind",
    [
        (lambda d: d["actions"][6]["pick"].update(theta=23), 7, "not at the pick pose",
         Reason.NOT_AT_PICK),
        (lambda d: d["actions"][0]["pick"].update(x=185), 1, "not at the pick pose",
         Reason.NOT_AT_PICK),
        (lambda d: d["actions"][4]["place"].update(x=210, y=186), 5, "overlaps object 2",
         Reason.HITS_OBJECT),
        (lambda d: d["actions"][0]["place"].update(x=295, y=150), 1, "outside the workspace",
         Reason.OUTSIDE_WORKSPACE),
        (lambda d: d["actions"].pop(), None, "not at its goal", Reason.NOT_AT_GOAL),
        (lambda d: d["actions"][2].update(object=99), 3, "no object with this id",
         Reason.UNKNOWN_OBJECT),
    ],
)
def test_corrupted_plans_name_the_step(corrupt, step, words, kind) -> None:
    data = _table4()
    corrupt(data)
    v = validate(Plan.from_dict(data))
    assert not v.valid
    assert v.step == step and v.kind is kind
    assert words in v.reason
    if step is not None:
        assert v.reason.startswith(f"step {step} ")


def test_obstacle_and_clearance_in_simulation(table4: Plan) -> None:
    blocked = table4.scene.replace(
        obstacles=[
            {"shape": {"type": "rectangle", "width": 10, "height": 10}, "pose": {"x": 131, "y": 85}}
        ]
    )
    v = validate(table4, blocked)
    assert not v.valid and v.step == 1 and "obstacle 0" in v.reason
    assert v.kind is Reason.HITS_OBSTACLE


def test_empty_plan_valid_only_when_done(done: Scene, swap_pair: Scene) -> None:
    assert validate(Plan(scene=done)).valid
    v = validate(Plan(scene=swap_pair))
    assert not v.valid and v.step is None


def test_simulate_stops_at_first_failure(table4: Plan) -> None:
    data = _table4()
    data["actions"][3]["place"] = copy.deepcopy(data["actions"][2]["place"])
    sim = simulate(Plan.from_dict(data).scene, Plan.from_dict(data).actions)
    assert sim.steps == 3 and sim.failure is not None and sim.failure.step == 4


def test_layout_queries_agree(example: Scene) -> None:
    lay: Layout = example.layout()
    goals = example.goals
    single = [lay.is_free(k, goals[k]) for k in range(example.n)]
    many = [bool(lay.free_mask(k, goals[k : k + 1])[0]) for k in range(example.n)]
    assert single == many
    assert lay.first_conflict(0, goals[0]) is not None  # object 1's goal is taken at the start


def test_reason_is_public() -> None:
    assert rearrange.Reason is Reason and "Reason" in rearrange.__all__
