"""Every planner on variant scenes: every plan checked by the extended validator; the known
answers of hand-made scenes; bounds never above a plan (docs/variants.md)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from vscenes import box, disc, identical_swap, region, scene, tight_swap, tray

from rearrange import Scene, lower_bounds, plan, validate
from rearrange.planners import PLANNERS
from rearrange.planners.labelled import REGION_SUPPORT
from rearrange.result import Result, Status

FAST = {"time_limit": 3.0, "iterations": 30}
#: exact with a short seed run (its optimality does not depend on the seed).
EXACT = {"seed_iterations": 5, "seed_time": 0.5, "grid": 5, "samples": 8}


def run(sc: Scene, name: str) -> Result:
    return plan(sc, planner=name, params=EXACT if name == "exact" else None, **FAST)


def valid(r: Result) -> None:
    assert r.solved, r.message
    assert r.plan is not None
    v = validate(r.plan)
    assert v.valid, v.reason


@pytest.mark.parametrize("name", list(PLANNERS))
def test_identical_swap_needs_no_action(name: str) -> None:
    r = plan(identical_swap(), planner=name, **FAST)
    valid(r)
    assert r.plan is not None and len(r.plan.actions) == 0
    assert r.status is Status.OPTIMAL


def shifted_row(cls: str | None) -> Scene:
    """Three discs in a row, each goal one place to the right: labelled a chain of three
    moves; interchangeable, one move (the last goal is filled by the first disc)."""
    return scene([disc(k, 9, (20 + 20 * k, 50), (40 + 20 * k, 50), cls) for k in range(3)])


@pytest.mark.parametrize("name", ["dependency", "exact", "greedy"])
def test_interchangeable_row_needs_one_move(name: str) -> None:
    r = run(shifted_row("bolt"), name)
    valid(r)
    assert r.plan is not None and len(r.plan.actions) == 1
    assert lower_bounds(shifted_row("bolt")).action_bound == 1
    labelled = run(shifted_row(None), name)
    valid(labelled)
    assert labelled.plan is not None and len(labelled.plan.actions) == 3


@pytest.mark.parametrize("name", list(PLANNERS))
def test_every_planner_is_valid_or_says_why_on_class_and_no_goal(name: str) -> None:
    sc = scene([disc(1, 8, (20, 20), (50, 50), "a"), disc(2, 8, (50, 50), (80, 50), "a"),
                disc(3, 8, (80, 50), (20, 20), "a"), box(4, 14, 14, (50, 80), None),
                box(5, 14, 14, (20, 50), (50, 80))])
    r = run(sc, name)
    if r.solved:
        valid(r)
        b = lower_bounds(sc)
        assert r.plan is not None and b.action_bound <= len(r.plan.actions)
        assert b.direct_path <= validate(r.plan).metrics.loaded_path + 1e-9
    else:
        assert r.status is Status.NO_PLAN and r.message


@pytest.mark.parametrize("name", list(PLANNERS))
def test_a_tray_makes_an_impossible_swap_solvable(name: str) -> None:
    bare = plan(tight_swap(), planner=name, time_limit=1.0, iterations=30)
    assert not bare.solved
    with_tray = plan(tight_swap(buffer_zones=[tray()]), planner=name, **FAST)
    if name in REGION_SUPPORT and name != "clear-then-place":
        valid(with_tray)
        assert with_tray.plan is not None and len(with_tray.plan.actions) == 3
        assert with_tray.plan.targets() == ["buffer", "goal", "goal"]
    elif name not in REGION_SUPPORT:
        assert with_tray.status is Status.UNSUPPORTED
        assert "buffer-zones" in with_tray.message
    else:
        # The paper's trivial solution clears both blockers first: the tray holds one.
        assert with_tray.status is Status.NO_PLAN


def keep_out_swap(**extra: Any) -> Scene:
    return scene([box("a", 20, 20, (30, 50), (70, 50)), box("b", 20, 20, (70, 50), (30, 50))],
                 **extra)


@pytest.mark.parametrize("name", ["dependency", "greedy"])
def test_keep_out_forces_a_longer_detour(name: str) -> None:
    free = plan(keep_out_swap(), planner=name, **FAST)
    valid(free)
    kept = plan(keep_out_swap(keep_out=[region(100, 72, 50, 64)]), planner=name, **FAST)
    valid(kept)
    assert free.plan is not None and kept.plan is not None
    m_free, m_kept = validate(free.plan).metrics, validate(kept.plan).metrics
    assert m_kept.actions == m_free.actions == 3
    assert m_kept.path_length > m_free.path_length + 20
    # The buffer lies below the region (y <= 28 - 10).
    buf = [a.place for a, t in zip(kept.plan.actions, kept.plan.targets(), strict=True)
           if t == "buffer"]
    assert len(buf) == 1 and buf[0].y <= 18 + 1e-6


@pytest.mark.parametrize("name", ["dependency", "exact", "greedy", "clear-then-place"])
def test_an_object_without_goal_is_moved_only_when_it_blocks(name: str) -> None:
    sc = scene([box("g", 14, 14, (50, 50), None), box("a", 14, 14, (20, 50), (50, 50)),
                box("h", 14, 14, (80, 80), None)])
    r = run(sc, name)
    valid(r)
    assert r.plan is not None
    assert [a.object for a in r.plan.actions] == ["g", "a"]
    assert lower_bounds(sc).action_bound == 2


def test_buffers_only_in_a_zone_far_away() -> None:
    sc = scene([box("a", 10, 10, (30, 50), (70, 50)), box("b", 10, 10, (70, 50), (30, 50))],
               buffer_zones=[region(30, 30, 150, 50)], buffers_in_workspace=False)
    r = plan(sc, planner="dependency", **FAST)
    valid(r)
    assert r.plan is not None
    buf = [a.place for a, t in zip(r.plan.actions, r.plan.targets(), strict=True)
           if t == "buffer"]
    assert len(buf) == 1 and buf[0].x >= 135 - 1e-6


def random_class_scene(rng: np.random.Generator, n: int, classes: int) -> Scene:
    """``n`` equal discs at random non-overlapping starts and goals, ``classes`` classes."""
    r, size = 8.0, 60.0
    def spots() -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        while len(out) < n:
            p = tuple(rng.uniform(r, size - r, size=2))
            if all(np.hypot(p[0] - q[0], p[1] - q[1]) >= 2 * r + 1e-6 for q in out):
                out.append((float(p[0]), float(p[1])))
        return out
    s, g = spots(), spots()
    return scene([disc(k, r, s[k], g[k], f"c{k % classes}") for k in range(n)], w=size,
                 h=size)


@pytest.mark.parametrize("seed", range(4))
def test_bounds_never_above_exact_on_small_class_scenes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sc = random_class_scene(rng, 3 + seed % 2, 1 + seed % 2)
    b = lower_bounds(sc)
    r = plan(sc, planner="exact", time_limit=20.0, params=EXACT)
    valid(r)
    assert r.plan is not None
    m = validate(r.plan).metrics
    assert b.action_bound <= m.actions
    assert b.direct_path <= m.loaded_path + 1e-9
    dep = plan(sc, planner="dependency", **FAST)
    valid(dep)
    assert dep.plan is not None and len(dep.plan.actions) >= b.action_bound


def test_the_anytime_stream_carries_plans_of_the_variant_scene() -> None:
    sc = scene([disc(k, 9, (20 + 20 * k, 50), (40 + 20 * k, 50), "bolt") for k in range(3)]
               + [box("g", 14, 14, (50, 80), None)])
    stream: list[Any] = []
    r = plan(sc, planner="dependency", time_limit=3.0, iterations=20, on_plan=stream.append)
    valid(r)
    assert stream and all(p.scene == sc and validate(p).valid for p in stream)
    assert r.plan is not None and stream[-1].actions == r.plan.actions
