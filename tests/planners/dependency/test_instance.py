"""What the dependency planner derives once from a scene (instance.py): its fast overlap test
errs only towards conflict."""

from __future__ import annotations

import itertools

import numpy as np

from rearrange.generate import generate
from rearrange.planners.dependency.instance import Instance, pair_conflicts, placeable


def test_fast_overlap_test_errs_only_towards_conflict() -> None:
    from rearrange.placement import conflicts

    scene = generate(6, 0.3, "mixed", 7)
    inst = Instance(scene)
    rng = np.random.default_rng(3)
    k = len(scene.objects)
    obj = np.repeat(np.arange(k), 40)
    poses = np.column_stack([rng.uniform(100, 900, (len(obj), 2)),
                             rng.uniform(0, 360, len(obj))])
    geoms = np.array([inst.footprint(int(o), p) for o, p in zip(obj, poses, strict=True)])
    a, b = np.array(list(itertools.combinations(range(len(obj)), 2))).T
    a, b = a[obj[a] != obj[b]], b[obj[a] != obj[b]]
    fast = pair_conflicts(inst, obj[a], poses[a], geoms[a], obj[b], poses[b], geoms[b])
    exact = conflicts(inst.prints(obj[a], poses[a], geoms[a]),
                      inst.prints(obj[b], poses[b], geoms[b]), 0.0)
    assert not np.any(exact & ~fast)
    assert np.mean(fast == exact) > 0.99


def _candidates(scene, inst: Instance, k: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform candidate poses plus poses on the rims of the other objects (centre distance
    near the sum of the outer radii, where the sure-conflict and sure-free shortcuts end)."""
    r = scene.rules
    uni = np.column_stack([rng.uniform(r.xmin, r.xmax, 300), rng.uniform(r.ymin, r.ymax, 300),
                           rng.uniform(0, 360, 300)])
    j = rng.integers(0, scene.n, 300)
    ang = rng.uniform(0, 2 * np.pi, 300)
    dist = (inst.radius[k] + inst.radius[j]) * rng.uniform(0.9, 1.1, 300)
    rim = np.column_stack([scene.starts[j, 0] + dist * np.cos(ang),
                           scene.starts[j, 1] + dist * np.sin(ang), rng.uniform(0, 360, 300)])
    return np.vstack([uni, rim])


def test_placeable_never_accepts_what_the_placement_rule_refuses() -> None:
    for scene in (generate(12, 0.5, "circle", 4), generate(8, 0.4, "mixed", 2)):
        inst = Instance(scene)
        layout = scene.layout()
        rng = np.random.default_rng(5)
        agree, free = [], 0
        for k in range(scene.n):
            cand = _candidates(scene, inst, k, rng)
            others = np.delete(np.arange(scene.n), k)
            fast = placeable(inst, k, cand, others, scene.starts[others],
                             scene.start_footprints[others])
            layout.lift(k)
            exact = layout.free_mask(k, cand)
            layout.move(k, scene.starts[k])
            assert not np.any(fast & ~exact)
            agree.append(np.mean(fast == exact))
            free += int(fast.sum())
        assert min(agree) > 0.97
        assert free > 10  # the test sees placeable poses too, not only refusals


def test_fast_boxes_and_box_meeting_equal_the_scalar_boxes() -> None:
    """numpy boxes of every shape kind match ``Body.box`` to rounding, and which pairs' boxes
    meet is exactly what the scalar boxes say, also for pairs built to touch."""
    from rearrange.planners.dependency.instance import _boxes_meet, boxes, fast_boxes

    rng = np.random.default_rng(3)
    for shape in ("rectangle", "ellipse", "mixed", "polygon"):
        scene = generate(30, 0.4, shape, 1)
        inst = Instance(scene)
        obj = np.arange(scene.n)
        poses = np.column_stack([rng.uniform(0, 100, (scene.n, 2)),
                                 rng.choice([0.0, 30.0, 90.0, 137.5, 180.0, 270.0], scene.n)])
        exact = boxes(inst, obj, poses)
        assert np.allclose(fast_boxes(inst, obj, poses), exact, rtol=0, atol=1e-9)
        for k in range(0, scene.n, 5):
            cand = poses[rng.integers(0, scene.n, 40)] + rng.normal(0, 3, (40, 3))
            cb = scene.bodies[k].bounds(cand)
            # Candidates shifted to touch object 0's box exactly, edge to edge.
            cand[:5, 0] += exact[0, 2] - cb[:5, 0]
            qi, fi = np.repeat(np.arange(40), scene.n), np.tile(obj, 40)
            got = _boxes_meet(inst, k, cand, obj, poses, qi, fi)
            a, b = scene.bodies[k].bounds(cand)[qi], exact[fi]
            c = scene.clearance
            want = ((a[:, 0] < b[:, 2] + c) & (b[:, 0] < a[:, 2] + c)
                    & (a[:, 1] < b[:, 3] + c) & (b[:, 1] < a[:, 3] + c))
            if inst.round_shape[k] and inst.round_shape.all():
                continue  # all circles: the test is skipped by design
            assert np.array_equal(got, want)


def test_rectangle_pairs_by_separating_axes_equal_the_shapely_predicates() -> None:
    """Rectangle pairs around touching (edge to edge, corner to corner, turned, nested, at
    either clearance): ``pair_conflicts`` equals ``placement.conflicts(fast=True)`` pair by
    pair, and the separating axes settle most pairs on their own."""
    from rearrange.placement import conflicts
    from rearrange.planners.dependency.instance import quad_separation

    rng = np.random.default_rng(11)
    for clearance in (0.0, 0.5):
        scene = generate(12, 0.3, "rectangle", 2, clearance=clearance)
        inst = Instance(scene)
        m = 2000
        a, b = rng.integers(0, scene.n, m), rng.integers(0, scene.n, m)
        pa = np.column_stack([rng.uniform(0, 10, (m, 2)), rng.choice([0.0, 45.0, 90.0], m)])
        # b at a's pose shifted by a multiple of the two half sizes (touching when exact)
        ha, hb = inst.half_axes[a], inst.half_axes[b]
        step = (ha[:, 0] + hb[:, 0]) * rng.choice([0.5, 1.0, 1.0 + 1e-12, 1.3], m)
        pb = pa.copy()
        pb[:, 0] += step + rng.choice([0.0, clearance], m)
        pb[:, 1] += rng.choice([0.0, 1.0, -2.0], m) * (ha[:, 1] + hb[:, 1])
        pb[:, 2] = np.where(rng.random(m) < 0.7, pa[:, 2], rng.uniform(0, 180, m))
        ga = np.array([scene.bodies[k].footprints(p[None])[0] for k, p in zip(a, pa, strict=True)])
        gb = np.array([scene.bodies[k].footprints(p[None])[0] for k, p in zip(b, pb, strict=True)])
        got = pair_conflicts(inst, a, pa, ga, b, pb, gb)
        want = conflicts(inst.prints(a, pa, ga), inst.prints(b, pb, gb), clearance, fast=True)
        assert np.array_equal(got, want)
        sep, tol = quad_separation(ga, gb)
        settled = (sep > clearance + tol) | (sep < -tol)
        assert settled.mean() > 0.5 and 0 < want.mean() < 1


def test_placeable_with_the_grid_equals_the_dense_matrices(monkeypatch) -> None:
    """Many objects: placeable finds neighbours with a grid; forced to the dense distance
    matrices it gives the same answer for every candidate (mixed shapes, candidates spread
    over the plane and clustered at the objects)."""
    from rearrange.planners.dependency import instance as mod

    rng = np.random.default_rng(21)
    free = tried = 0
    for shape, clearance in (("mixed", 0.0),):
        scene = generate(300, 0.25, shape, 3, width=200.0, height=200.0, clearance=clearance)
        inst = Instance(scene)
        assert scene.n >= mod.GRID_FROM
        for k in rng.choice(scene.n, 10, replace=False).tolist():
            others = inst.others(k)
            near = scene.starts[rng.integers(0, scene.n, 150)] + rng.normal(0, 4, (150, 3))
            spread = np.column_stack([rng.uniform(0, 200, (150, 2)), rng.uniform(0, 360, 150)])
            cand = np.vstack([near, spread])
            args = (inst, k, cand, others, scene.starts[others], scene.start_footprints[others])
            grid = mod.placeable(*args)
            monkeypatch.setattr(mod, "GRID_FROM", 10**9)
            dense = mod.placeable(*args)
            monkeypatch.setattr(mod, "GRID_FROM", 256)
            assert np.array_equal(grid, dense)
            free, tried = free + int(dense.sum()), tried + len(cand)
    assert 0 < free < tried
