"""The validator attacked: mutated valid plans checked by ``rearrange.validate`` and by an
independent checker (tests/validator_attack.py, plain shapely and math): the same verdict and the
same failing step wherever the reference is decisive. The reference is exact for polygons, discs
(lens area, disc-polygon area by Green's theorem) and an ellipse against a polygon (affine map to
the unit disc); an ellipse against a curve is bracketed by polygons of up to 16,384 vertices; the
undecided band is round-off only (1e-9 relative). benchmarks/validator_attack.py runs 100,000
mutations."""

from __future__ import annotations

import copy
from collections import Counter
from typing import Any

import numpy as np
import pytest

import validator_attack as V

BASE = V.base_plans(8, seed=3)


def test_base_plans_are_valid_for_both() -> None:
    kinds = {o["shape"]["type"] for p in BASE for o in p["scene"]["objects"]}
    assert kinds == {"rectangle", "polygon", "circle", "ellipse"}
    assert any(p["scene"].get("clearance", 0) > 0 for p in BASE)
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


@pytest.mark.slow
def test_random_mutations_agree() -> None:
    """350 seeded mutations: 0 disagreements; nearly every case decisive; every kind of mutation
    and both verdicts occur."""
    rng = np.random.default_rng(20261218)
    kinds: Counter[str] = Counter()
    verdicts: Counter[bool] = Counter()
    undecided = 0
    bad = []
    for i in range(350):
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
    assert undecided < 18
    assert len(kinds) >= 10
    assert verdicts[True] > 20 and verdicts[False] > 140


def test_touching_placements_agree() -> None:
    """Places pushed onto a neighbour by factors of the area tolerance (or of the clearance)
    around 1: 0 disagreements, nearly all decided, and the touched step both refused and
    allowed (the later steps may fail for other reasons)."""
    rng = np.random.default_rng(5)
    at_touch: Counter[str] = Counter()
    undecided = 0
    for p in BASE:
        for _ in range(8):
            m = copy.deepcopy(p)
            if not m["actions"]:
                continue
            k = int(rng.integers(len(m["actions"])))
            V.touch(m, k, rng)
            ok, ref, got = _agree(m)
            assert ok, (ref, got)
            if not ref.decided:
                undecided += 1
            elif ref.step == k + 1 and ref.reason.startswith("collides"):
                at_touch["refused"] += 1
            elif ref.step is None or ref.step > k + 1:
                at_touch["allowed"] += 1
    assert undecided <= 8
    assert at_touch["refused"] >= 10 and at_touch["allowed"] >= 10, at_touch


def test_reference_areas_within_fine_polygons() -> None:
    """The reference's own exact formulas lie between shapely areas of 16,384-gons inscribed in
    and circumscribing the discs (a check of the reference, independent of the package)."""
    from shapely.geometry import Polygon

    rng = np.random.default_rng(11)
    n = 1 << 14
    disc = {"type": "circle", "radius": 1.0}
    inner = Polygon(V.curve_ring(disc, {"x": 0.0, "y": 0.0}, n, False))
    outer = Polygon(V.curve_ring(disc, {"x": 0.0, "y": 0.0}, n, True))
    checked = 0
    for _ in range(40):
        m = int(rng.integers(3, 8))
        t = np.sort(rng.uniform(0, 2 * np.pi, m))
        ring = np.column_stack([np.cos(t), np.sin(t)]) * rng.uniform(0.3, 2.5, (m, 1))
        ring += rng.uniform(-1.5, 1.5, 2)
        poly = Polygon(ring)
        if not poly.is_valid:
            continue
        area = V.disc_polygon_area(1.0, ring if rng.random() < 0.5 else ring[::-1])
        lo, hi = poly.intersection(inner).area, poly.intersection(outer).area
        assert lo - 1e-12 <= area <= hi + 1e-12
        checked += 1
    assert checked >= 20
    for d in np.linspace(0.0, 2.2, 23):
        other = {"x": float(d), "y": 0.0}
        lo = inner.intersection(Polygon(V.curve_ring({"type": "circle", "radius": 1.2}, other, n,
                                                     False))).area
        hi = outer.intersection(Polygon(V.curve_ring({"type": "circle", "radius": 1.2}, other, n,
                                                     True))).area
        assert lo - 1e-12 <= V.lens_area(float(d), 1.0, 1.2) <= hi + 1e-12
