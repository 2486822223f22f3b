"""Planner parameters: fields with ranges, checked one way; composed parts; the CLI example."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from rearrange import InputError
from rearrange.api import make_params
from rearrange.cli import PARAMS_EXAMPLE
from rearrange.params import Range, check, describe, from_dict, param, part
from rearrange.planners import PLANNERS, constructive, dependency, ga
from rearrange.planners.dependency import walk as dep_build

EXE = str(Path(sys.executable).with_name("rearrange"))


@dataclasses.dataclass(frozen=True)
class Inner:
    size: int = param(3, ge=1)
    rate: float = param(0.5, gt=0, le=1)

    def __post_init__(self) -> None:
        check(self)


@dataclasses.dataclass(frozen=True)
class Outer:
    flag: bool = param(True)
    cap: int | None = param(None, kind=int, ge=0, optional=True)
    inner: Inner = part(Inner, size=5)

    def __post_init__(self) -> None:
        check(self)


@pytest.mark.parametrize(("rng", "good", "bad"), [
    (Range(int, 1), [1, 7], [0, 2.5, True, None, "3"]),
    (Range(float, 0, 1, low_open=True), [0.5, 1, 1.0], [0, 1.5, float("nan")]),
    (Range(float, 0, 1, high_open=True), [0, 0.99], [1, -0.1]),
    (Range(bool), [True, False], [1, 0, None]),
    (Range(int, 0, optional=True), [None, 0, 4], [-1, 1.5]),
])
def test_range_accepts_exactly_its_values(rng: Range, good: list, bad: list) -> None:
    assert all(rng.accepts(v) for v in good)
    assert not any(rng.accepts(v) for v in bad)


def test_messages_name_the_field_and_the_range() -> None:
    with pytest.raises(ValueError, match=r"rate must be a number in \(0, 1\], got 0"):
        Inner(rate=0)
    with pytest.raises(ValueError, match="cap must be None or an integer >= 0, got -2"):
        Outer(cap=-2)
    with pytest.raises(ValueError, match="inner must be"):
        Outer(inner={"size": 1})  # type: ignore[arg-type]


def test_parts_keep_their_owners_defaults() -> None:
    assert Outer().inner == Inner(size=5)
    got = from_dict(Outer, {"inner": {"rate": 0.25}})
    assert got.inner == Inner(size=5, rate=0.25)
    assert describe(Outer)[2] == "inner.size = 5 (an integer >= 1)"


@pytest.mark.parametrize(("data", "field"), [
    ({"nope": 1}, "parameters.nope"),
    ({"inner": {"nope": 1}}, "parameters.inner.nope"),
    ({"inner": {"size": 0}}, "parameters.inner"),
])
def test_from_dict_names_the_path_of_a_bad_field(data: dict, field: str) -> None:
    with pytest.raises(InputError) as info:
        from_dict(Outer, data)
    assert info.value.field == field


def test_composed_not_copied() -> None:
    # ga holds a constructive Params; dependency holds the construction's BuildParams.
    names = {f.name for f in dataclasses.fields(ga.Params)}
    assert "constructive" in names and not names & {"population", "snap", "cells", "g1", "g2"}
    assert ga.Params().constructive == constructive.Params()
    names = {f.name for f in dataclasses.fields(dependency.Params)}
    assert "build" in names and not names & {"samples", "lazy", "goal_penalty", "noise"}
    assert dependency.Params().build == dep_build.BuildParams(noise=0.4)


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_planner_validates_every_field(name: str) -> None:
    cls = PLANNERS[name].params
    for f in dataclasses.fields(cls):
        assert "range" in f.metadata or "part" in f.metadata, f"{name}.{f.name}"
    # The defaults round-trip through JSON.
    assert make_params(name, json.loads(json.dumps(dataclasses.asdict(cls())))) == cls()


def test_the_help_example_works_through_the_cli(tmp_path: Path) -> None:
    planner, params = PARAMS_EXAMPLE
    help_text = subprocess.run([EXE, "plan", "--help"], capture_output=True, text=True,
                               timeout=120).stdout
    assert "".join(params.split()) in "".join(help_text.split())
    out = tmp_path / "plan.json"
    run = subprocess.run([EXE, "plan", "--planner", planner, "--params", params,
                          "--iterations", "3", "-q", "-o", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    saved = json.loads(out.read_text())
    assert saved["parameters"]["mutation"] == 0.2
    assert saved["parameters"]["constructive"]["population"] == 10
    check_run = subprocess.run([EXE, "validate", str(out)], capture_output=True, text=True,
                               timeout=120)
    assert check_run.returncode == 0, check_run.stdout


def test_a_bad_nested_parameter_is_one_line_on_stderr() -> None:
    run = subprocess.run([EXE, "plan", "--planner", "ga", "--params",
                          '{"constructive": {"cells": 0}}'], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip() == ("rearrange: parameters.constructive: cells must be an integer "
                                  ">= 1, got 0")
