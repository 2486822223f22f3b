"""The dependency planner's improvement operators (operators.py): reorder, relocate, collapse,
perturb and merge visits keep plans valid and never make them worse."""

from __future__ import annotations

import numpy as np
import pytest
from dependency_support import valid, walked_scene

from rearrange import Scene
from rearrange.planners.dependency.instance import Instance
from rearrange.planners.dependency.operators import (
    collapse,
    merge_visits,
    perturb,
    relocate,
    reorder,
    sample_around,
)
from rearrange.planners.dependency.schedule import cost_key


@pytest.fixture
def walked() -> tuple[Scene, Instance, list]:
    return walked_scene()


def test_reorder_relocate_collapse_keep_plans_valid_and_never_worse(walked) -> None:
    scene, inst, moves = walked
    rng = np.random.default_rng(1)
    before = cost_key(inst, moves)
    for step in (lambda m: reorder(inst, m, 5.0), lambda m: relocate(inst, m, rng),
                 lambda m: collapse(inst, m), lambda m: merge_visits(inst, m, rng)):
        after = step(moves)
        assert valid(scene, after)
        assert cost_key(inst, after) <= before
        moves, before = after, cost_key(inst, after)


def test_perturbed_orders_stay_valid(walked) -> None:
    scene, inst, moves = walked
    rng = np.random.default_rng(2)
    for _ in range(5):
        kicked = perturb(inst, moves, rng, 6)
        assert sorted(kicked) == sorted(moves)
        assert valid(scene, kicked)


def test_collapse_drops_a_needless_buffer_visit(trivial: Scene) -> None:
    inst = Instance(trivial)
    moves = [(0, (50.0, 50.0, 0.0)), (0, (80.0, 80.0, 0.0)), (1, (80.0, 10.0, 0.0))]
    assert valid(trivial, moves)
    out = collapse(inst, moves)
    assert len(out) == 2 and valid(trivial, out)


def test_two_buffer_visits_in_a_row_become_one(trivial: Scene) -> None:
    inst = Instance(trivial)
    moves = [(0, (50.0, 50.0, 0.0)), (0, (50.0, 20.0, 0.0)), (0, (80.0, 80.0, 0.0)),
             (1, (80.0, 10.0, 0.0))]
    assert valid(trivial, moves)
    merged = merge_visits(inst, moves, np.random.default_rng(0))
    assert len(merged) == 3 and valid(trivial, merged)
    assert len(collapse(inst, merged)) == 2


def test_sample_around_draws_what_one_normal_call_per_ring_and_a_uniform_call_draw() -> None:
    """The vectorised draw gives exactly the numbers (and leaves the generator in exactly the
    state) of the plain calls: ``normal`` per attractor and ring, ``uniform``, ``integers``."""
    from rearrange.planners.dependency.operators import RING_SCALES

    att = np.array([[1.0, 2.0], [50.0, -3.0], [7.5, 7.5]])
    bounds = (-10.0, 0.0, 90.0, 40.0)
    for thetas, per, uniform in (([0.0], 5, 7), ([0.0, 90.0, 33.0], 3, 0), ([12.0, 5.0], 0, 9)):
        got_rng, ref_rng = np.random.default_rng(11), np.random.default_rng(11)
        got = sample_around(got_rng, att, 2.5, thetas, per, bounds, uniform=uniform)
        xy = [ref_rng.normal(a, s * 2.5, size=(per, 2)) for a in att for s in RING_SCALES]
        xy.append(ref_rng.uniform(bounds[:2], bounds[2:], size=(uniform, 2)))
        ref = np.vstack(xy)
        th = (np.full(len(ref), thetas[0]) if len(thetas) == 1
              else np.asarray(thetas)[ref_rng.integers(0, len(thetas), size=len(ref))])
        assert got.shape == (len(att) * len(RING_SCALES) * per + uniform, 3)
        assert np.array_equal(got, np.column_stack([ref, th]))
        assert got_rng.random() == ref_rng.random()


def reference_collapse(inst: Instance, moves: list) -> list:
    """``collapse`` as first written: every stay's conflicts by one ``pair_conflicts`` call
    against all stays, every slot measured with ``path_length``."""
    import math

    from rearrange.planners.dependency.operators import _stay_conflicts
    from rearrange.planners.dependency.schedule import path_length, stays, timeline

    out = list(moves)
    changed = True
    while changed:
        changed = False
        tl = timeline(inst, out)
        st = stays(inst, out, tl)
        m = len(out)
        n_start = int((tl.prev < 0).sum())
        for t in range(m):
            k, place = out[t]
            if inst.is_goal(k, place):
                continue
            e, p = int(tl.next[t]), int(tl.prev[t])
            before = n_start + p if p >= 0 else int(
                np.flatnonzero((st.obj == k) & (st.begin < 0))[0])
            after = n_start + e
            b0, e1 = int(st.begin[before]), int(st.end[after])
            lo, hi = b0 + 1, e1
            for s_ in _stay_conflicts(inst, st, before).tolist():
                if st.end[s_] > b0:
                    hi = min(hi, int(st.begin[s_]))
            for s_ in _stay_conflicts(inst, st, after).tolist():
                if st.begin[s_] < e1:
                    lo = max(lo, int(st.end[s_]) + 1)
            if lo > hi:
                continue
            rest = [i for i in range(m) if i not in (t, e)]
            best, best_len = None, math.inf
            for tau in range(lo, hi + 1):
                cand = ([out[i] for i in rest if i < tau] + [out[e]]
                        + [out[i] for i in rest if i >= tau])
                length = path_length(inst, cand)
                if length < best_len:
                    best, best_len = cand, length
            if best is not None:
                out = best
                changed = True
                break
    return out


def test_collapse_equals_the_slot_by_slot_reference() -> None:
    """Noisy walks (extra buffer visits) on mixed scenes, with and without a home: the same
    schedule as measuring every slot and every stay's conflicts on its own."""
    from rearrange.generate import generate
    from rearrange.planners.dependency.operators import _conflict_lists, _stay_conflicts
    from rearrange.planners.dependency.schedule import stays
    from rearrange.planners.dependency.walk import BuildParams, construct
    from rearrange.scene import Point

    dropped = 0
    for i, seed in enumerate((1, 4, 9, 10, 13)):
        scene = generate(16, 0.4, ("rectangle", "circle", "mixed")[seed % 3], seed)
        if i % 2:
            scene = scene.model_copy(update={"home": Point(x=5.0, y=-3.0)})
        inst = Instance(scene)
        moves, why = construct(inst, (), np.random.default_rng(seed), BuildParams(noise=2.0))
        assert moves is not None, why
        st = stays(inst, moves)
        near = _conflict_lists(inst, st)
        for i in range(len(st.obj)):
            assert sorted(near[i]) == sorted(_stay_conflicts(inst, st, i).tolist())
        ours = collapse(inst, moves)
        assert ours == reference_collapse(inst, moves)
        assert valid(scene, ours)
        dropped += len(moves) - len(ours)
    assert dropped > 0
