"""Registries (planners, import formats, bench suites, paper experiments) feed the CLI's help."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rearrange.experiments.paper import EXPERIMENTS
from rearrange.experiments.suites import FOLDER_SUITES, SUITES, suite
from rearrange.formats import FORMATS
from rearrange.planners import PLANNERS

EXE = str(Path(sys.executable).with_name("rearrange"))


def _help(*command: str) -> str:
    out = subprocess.run([EXE, *command, "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return "".join(out.stdout.split())  # help wraps lines, also at hyphens


@pytest.mark.parametrize(("command", "names"), [
    (("plan",), list(PLANNERS)),
    (("bench",), [*PLANNERS, *SUITES, *FOLDER_SUITES]),
    (("experiment",), list(EXPERIMENTS)),
    (("convert",), [f.instance for f in FORMATS.values()]),
])
def test_help_lists_every_registered_name(command: tuple[str, ...], names: list[str]) -> None:
    text = _help(*command)
    for name in names:
        assert "".join(name.split()) in text, f"{name!r} missing from {command} --help"


def test_every_named_suite_builds_its_instances() -> None:
    for name in SUITES:
        insts = suite(name, runs=1)
        assert insts and len({i.name for i in insts}) == len(insts)


def test_every_format_has_its_converter() -> None:
    for f in FORMATS.values():
        assert callable(__import__(f.module, fromlist=["convert"]).convert)


def test_every_experiment_has_a_runner_and_default_runs() -> None:
    for e in EXPERIMENTS.values():
        assert callable(e.run) and e.runs >= 1
