"""The batched ``scene.check_well_formed`` against the one-object-at-a-time check it replaced.

``reference_check`` below is the implementation before the batching (one bounds call, one
``Layout.first_conflict`` per object), kept here as the reference: on many random bad scenes
(every shape kind, clearance 0 and positive, obstacles, objects without a goal, classes, buffer
zones, several errors at once) both must raise the same first error (same field, same message),
or both none.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import shapely

import rearrange.scene as scene_mod
from rearrange import InputError, Scene
from rearrange.geometry import Layout, Rules
from rearrange.placement import conflicts, near_pairs

_BATCHED = scene_mod.check_well_formed


def reference_check(scene: Scene) -> None:
    """``check_well_formed`` as it was before the batching (the reference)."""
    seen: dict[Any, int] = {}
    for k, o in enumerate(scene.objects):
        key = (type(o.id).__name__, o.id)
        if key in seen:
            raise InputError(
                f"objects[{k}].id", f"duplicate id {o.id!r} (also objects[{seen[key]}])"
            )
        seen[key] = k
    scene_mod._check_variants(scene)
    if not scene.objects:
        return
    rules = scene.rules
    plain = Rules(rules.xmin, rules.ymin, rules.xmax, rules.ymax, rules.clearance,
                  rules.obstacles)
    for which in ("start", "goal"):
        poses = scene.starts if which == "start" else scene.goals
        ks = [k for k, o in enumerate(scene.objects) if which == "start" or o.goal is not None]
        for k in ks:
            if not rules.inside(scene.bodies[k].bounds(poses[k : k + 1]))[0]:
                raise InputError(f"objects[{k}].{which}", "footprint lies outside the workspace")
        geoms = np.array([scene.bodies[k].footprint(
            scene.objects[k].start if which == "start" else scene.objects[k].target)
            for k in range(scene.n)], dtype=object)
        prints = scene._prints(poses, geoms)
        if len(rules.obstacles):
            lay = Layout(scene.bodies, plain, poses)
            for k in range(scene.n):
                lay.lift(k)
            for k in ks:
                why = lay.first_conflict(k, poses[k])
                if why is not None:
                    raise InputError(f"objects[{k}].{which}", f"overlaps obstacles[{why[1]}]")
        # Was ``conflict_pairs(p, p)`` then ``a < b``: the same pairs, as the exact test is
        # element-wise; filtered first here to spare the test the pairs it threw away.
        p = prints.take(ks)
        a, b = near_pairs(p, p, rules.clearance)
        keep = a < b
        a, b = a[keep], b[keep]
        bad = conflicts(p.take(a), p.take(b), rules.clearance)
        found = sorted(zip(a[bad].tolist(), b[bad].tolist(), strict=True))
        pairs = [(ks[i], ks[j]) for i, j in found]
        if pairs:
            i, j = pairs[0]
            what = "is closer than the clearance to" if rules.clearance > 0 else "overlaps"
            raise InputError(
                f"objects[{j}].{which}",
                f"{what} objects[{i}] (id {scene.objects[i].id!r}) at its {which}",
            )


def _outcome(check: Any, scene: Scene) -> tuple[str, str] | None:
    try:
        check(scene)
    except InputError as e:
        return (e.field, e.message)
    return None


def _unchecked(data: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> Scene:
    """The scene of ``data``, schema-checked but not checked for well-formedness."""
    with monkeypatch.context() as m:
        m.setattr(scene_mod, "check_well_formed", lambda scene: None)
        return Scene.from_dict(data)


def _shape(rng: np.random.Generator, kind: str, size: float) -> dict[str, Any]:
    if kind == "rectangle":
        return {"type": "rectangle", "width": size, "height": size * rng.uniform(0.3, 1.0)}
    if kind == "circle":
        return {"type": "circle", "radius": size / 2}
    if kind == "ellipse":
        return {"type": "ellipse", "width": size, "height": size * rng.uniform(0.3, 1.0)}
    m = int(rng.integers(3, 7))
    t = np.sort(rng.uniform(0, 2 * np.pi, m))
    r = size / 2 * rng.uniform(0.5, 1.0, m)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)]) + rng.uniform(-1, 1, 2)
    if not shapely.Polygon(pts).is_valid or shapely.Polygon(pts).area <= 1e-3:
        return {"type": "rectangle", "width": size, "height": size}
    return {"type": "polygon", "points": pts.tolist()}


def _pose(rng: np.random.Generator, side: float) -> dict[str, float]:
    """Mostly well inside the workspace; one in 25 across an edge."""
    lo, hi = (-2.0, side + 2.0) if rng.random() < 0.04 else (5.0, side - 5.0)
    return {"x": float(rng.uniform(lo, hi)), "y": float(rng.uniform(lo, hi)),
            "theta": float(rng.choice([0.0, 90.0, rng.uniform(-360, 360)]))}


def random_bad_scene(rng: np.random.Generator) -> dict[str, Any]:
    """A random scene, most often not well-formed, some errors placed on purpose."""
    side = float(rng.uniform(30, 80))
    n = int(rng.integers(2, 12))
    kinds = ["rectangle", "circle", "ellipse", "polygon"]
    mixed = rng.random() < 0.5
    kind0 = str(rng.choice(kinds))
    shapes = [_shape(rng, str(rng.choice(kinds)) if mixed else kind0, float(rng.uniform(2, 8)))
              for _ in range(n)]
    objects: list[dict[str, Any]] = []
    for k in range(n):
        o: dict[str, Any] = {"id": k, "shape": shapes[k], "start": _pose(rng, side),
                             "goal": _pose(rng, side)}
        if rng.random() < 0.15:
            o["goal"] = None
        objects.append(o)
    # Near-touching placements: objects set against a neighbour (tangent, edge to edge).
    for k in range(1, n):
        if rng.random() < 0.3:
            j = int(rng.integers(0, k))
            which = str(rng.choice(["start", "goal"]))
            if objects[j][which] is None or objects[k][which] is None:
                continue
            objects[k]["shape"] = objects[j]["shape"]
            width = 2 * objects[j]["shape"].get("radius", 0) or objects[j]["shape"].get(
                "width", 4.0)
            gap = float(rng.choice([0.0, 1e-9, -1e-9, 1e-4, -1e-4, 0.5]))
            objects[k][which] = {"x": objects[j][which]["x"] + width + gap,
                                 "y": objects[j][which]["y"], "theta": 0.0}
            objects[j][which] = {**objects[j][which], "theta": 0.0}
    if rng.random() < 0.1:
        k = int(rng.integers(1, n))
        objects[k]["id"] = objects[int(rng.integers(0, k))]["id"]
    if rng.random() < 0.15:
        for k in range(n):
            objects[k]["class"] = "bolt"
        if rng.random() < 0.5:
            for k in range(1, n):
                objects[k]["shape"] = objects[0]["shape"]
    data: dict[str, Any] = {
        "workspace": {"xmin": 0, "ymin": 0, "xmax": side, "ymax": side},
        "clearance": float(rng.choice([0.0, 0.0, 0.5, 2.0])),
        "objects": objects,
    }
    if rng.random() < 0.5:
        data["obstacles"] = [{"shape": _shape(rng, str(rng.choice(kinds)),
                                              float(rng.uniform(2, 10))),
                              "pose": _pose(rng, side)} for _ in range(int(rng.integers(1, 4)))]
    if rng.random() < 0.2:
        data["buffer_zones"] = [{"shape": {"type": "rectangle", "width": 10, "height": 10},
                                 "pose": _pose(rng, side)}]
    return data


def test_same_first_error_as_the_reference_on_random_scenes(
        monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(20261218)
    kinds: dict[str, int] = {}
    for _ in range(120):
        sc = _unchecked(random_bad_scene(rng), monkeypatch)
        new, old = _outcome(_BATCHED, sc), _outcome(reference_check, sc)
        assert new == old, (new, old, sc.to_dict())
        what = "well-formed" if old is None else old[1].split(" objects[")[0].split(" (")[0]
        kinds[what] = kinds.get(what, 0) + 1
    # The scenes reach every kind of error (and some are well-formed).
    for what in ("well-formed", "footprint lies outside the workspace", "overlaps",
                 "is closer than the clearance to", "overlaps obstacles[0]"):
        assert kinds.get(what, 0) >= 5, kinds
    assert any(k.startswith("duplicate id") for k in kinds), kinds
    assert any(k.startswith("differs from") for k in kinds), kinds


def test_errors_on_goals_and_later_objects(monkeypatch: pytest.MonkeyPatch) -> None:
    """Scenes whose starts are fine and whose goals are not, errors at high indices only."""
    rng = np.random.default_rng(7)
    fields = set()
    for _ in range(25):
        n = 40
        objs = [{"id": f"o{k}", "shape": {"type": "circle", "radius": 1.0},
                 "start": {"x": 3.0 * k + 2, "y": 2.0}, "goal": {"x": 3.0 * k + 2, "y": 8.0}}
                for k in range(n)]
        for _ in range(int(rng.integers(1, 4))):
            k = int(rng.integers(n // 2, n))
            j = int(rng.integers(0, n))
            objs[k]["goal"] = {"x": objs[j]["goal"]["x"] + float(rng.uniform(-2.2, 2.2)),
                               "y": 8.0 + float(rng.choice([0.0, 3.0, -7.5]))}
        data = {"workspace": {"xmin": 0, "ymin": 0, "xmax": 3.0 * n + 2, "ymax": 10},
                "objects": objs,
                "obstacles": [{"shape": {"type": "ellipse", "width": 4, "height": 2},
                               "pose": {"x": 3.0 * n - 1, "y": 5.0}}]}
        sc = _unchecked(data, monkeypatch)
        new, old = _outcome(_BATCHED, sc), _outcome(reference_check, sc)
        assert new == old
        if old is not None:
            fields.add(old[0].split(".")[1])
    assert fields == {"goal"}


def test_batched_footprints_are_the_per_object_ones(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        sc = _unchecked(random_bad_scene(rng), monkeypatch)
        for k, (b, o) in enumerate(zip(sc.bodies, sc.objects, strict=True)):
            for got, pose in ((sc.start_footprints[k], o.start), (sc.goal_footprints[k], o.target)):
                assert np.array_equal(shapely.get_coordinates(got),
                                      shapely.get_coordinates(b.footprint(pose)))
            assert np.array_equal(sc.bounds(sc.starts)[k], b.bounds(sc.starts[k : k + 1])[0])
        assert sc.kinds.tolist() == [b.kind for b in sc.bodies]
        assert sc.areas.tolist() == [b.area for b in sc.bodies]
