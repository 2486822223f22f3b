"""Property test: any generated variant scene -> every fast planner's plan is valid by the
extended rules, or the planner says honestly why not; the bounds are never above a plan."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rearrange import InputError, lower_bounds, plan, validate
from rearrange.generate import generate, with_variants
from rearrange.result import Status


@pytest.mark.slow
@settings(max_examples=4, deadline=None)
@given(n=st.integers(2, 6), density=st.sampled_from([0.2, 0.35, 0.5]),
       shape=st.sampled_from(["circle", "rectangle", "mixed"]), seed=st.integers(0, 10_000),
       classes=st.sampled_from([None, 1, 2]), tray=st.booleans(), tray_only=st.booleans(),
       keep=st.booleans())
def test_generated_variant_scenes(n: int, density: float, shape: str, seed: int,
                                  classes: int | None, tray: bool, tray_only: bool,
                                  keep: bool) -> None:
    try:
        base = generate(n, density, shape=shape, seed=seed, width=100, height=100)
    except InputError:
        return
    sc = with_variants(base, classes=classes, tray=(40, 40) if tray else None,
                       tray_only=tray and tray_only,
                       keep_out=[(0, 0, 30, 100)] if keep else [])
    bounds = lower_bounds(sc, time_limit=1.0)
    for name in ("greedy", "clear-then-place", "dependency"):
        r = plan(sc, planner=name, time_limit=1.5, iterations=5)
        if r.plan is None:
            assert r.status in (Status.NO_PLAN, Status.UNSUPPORTED) and r.message
            continue
        v = validate(r.plan)
        assert v.valid, f"{name}: {v.reason}"
        assert bounds.action_bound <= v.metrics.actions
        assert bounds.direct_path <= v.metrics.loaded_path + 1e-6
