"""The validator attacked: mutated valid plans checked by ``rearrange.validate`` and by an
independent brute-force checker (tests/validator_attack.py, plain shapely): the same verdict and
the same failing step wherever the reference is decisive. Rectangles and polygons exactly;
circles outside the package's polygon approximation; ellipses are not compared (their placement
rule is being made exact). benchmarks/validator_attack.py runs 100,000 mutations."""

from __future__ import annotations

import copy
from collections import Counter
from typing import Any

import numpy as np
import pytest

import validator_attack as V

BASE = V.base_plans(6, seed=3)


def test_base_plans_are_valid_for_both() -> None:
    assert {p["scene"]["objects"][0]["shape"]["type"] for p in BASE} == {
        "rectangle", "polygon", "circle"}
    for p in BASE:
        assert V.validator_verdict(p)[0]
        assert V.check(p) == V.Verdict(True, None, "")


def _agree(plan: dict[str, Any]) -> tuple[bool, V.Verdict, tuple[bool, int | None, str]]:
    ref = V.check(plan)
    got = V.validator_verdict(plan)
    return (not ref.decided) or (ref.valid == got[0] and ref.step == got[1]), ref, got


@pytest.mark.parametrize("offset, valid", [(360.0001, True), (-360.0001, True), (720.0, True),
                                           (0.0009, True), (360.002, False), (0.0011, False),
                                           (-359.9995, True), (180.0, False)])
def test_heading_off_by_turns(offset: float, valid: bool) -> None:
    """A pick heading off by whole turns plus a little: within 1e-3 degrees mod 360 or not."""
    for p in BASE:
        if p["scene"]["objects"][0]["shape"]["type"] == "circle" or not p["actions"]:
            continue  # a circle's pick heading still has to match: kept for the random slice
        m = copy.deepcopy(p)
        m["actions"][0]["pick"]["theta"] += offset
        ok, ref, got = _agree(m)
        assert ok, (ref, got)
        assert got[0] is valid
        if not valid:
            assert got[1] == 1


@pytest.mark.parametrize("delta, valid", [(0.999e-3, True), (1.001e-3, False)])
def test_pick_nudged_at_the_tolerance(delta: float, valid: bool) -> None:
    for p in BASE:
        for k in range(len(p["actions"])):
            m = copy.deepcopy(p)
            m["actions"][k]["pick"]["x"] += delta
            ok, ref, got = _agree(m)
            assert ok, (k, ref, got)
            assert got[0] is valid
            assert got[1] == (None if valid else k + 1)


def test_dropped_step_names_the_right_step() -> None:
    for p in BASE:
        for k in range(len(p["actions"])):
            m = copy.deepcopy(p)
            del m["actions"][k]
            ok, ref, got = _agree(m)
            assert ok, (k, ref, got)
            assert not got[0]


def test_random_mutations_agree() -> None:
    """800 seeded mutations: 0 disagreements; most cases decisive; every kind of mutation and
    both verdicts occur."""
    rng = np.random.default_rng(20261218)
    kinds: Counter[str] = Counter()
    verdicts: Counter[bool] = Counter()
    undecided = 0
    bad = []
    for i in range(800):
        kind, m = V.mutate(BASE[i % len(BASE)], rng)
        ok, ref, got = _agree(m)
        if not ref.decided:
            undecided += 1
            continue
        kinds[kind] += 1
        verdicts[ref.valid] += 1
        if not ok:
            bad.append((kind, ref, got))
    assert bad == []
    assert undecided < 100
    assert len(kinds) >= 9
    assert verdicts[True] > 50 and verdicts[False] > 300
