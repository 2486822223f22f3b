"""The benchmark suites: deterministic lists of named instances, each with its suite cell.

:data:`SUITES` (and :data:`FOLDER_SUITES`, ``dir:PATH`` and ``trlb:PATH``) is the registry the
CLI lists. An :class:`Instance` holds a picklable recipe for its scene, so that benchmark
workers build scenes in parallel. What each suite holds: ``docs/benchmarks.md``.
"""

from __future__ import annotations

import functools
import hashlib
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rearrange.errors import InputError
from rearrange.io import read_json
from rearrange.scene import Scene

TRLB_DENSITIES = (0.3, 0.4, 0.5, 0.6)
TRLB_SIZES = (7, 10, 20, 40, 100)
SHAPE_DENSITIES = (0.2, 0.3, 0.4)
SHAPE_SIZES = (7, 10, 20, 40)
#: Workspace side of the generated suites (TRLB's 1000 x 1000).
SIDE = 1000.0


@dataclass(frozen=True)
class Instance:
    """A named benchmark instance: its suite ``cell`` (grouping, e.g. ``{"density": 0.3, "n": 7}``)
    and a picklable zero-argument ``make`` that builds the scene deterministically."""

    name: str
    make: Callable[[], Scene]
    cell: dict[str, Any] = field(default_factory=dict)

    def scene(self) -> Scene:
        """Build the scene."""
        return self.make()


def cell_label(cell: dict[str, Any]) -> str:
    """``{"density": 0.3, "n": 7}`` -> ``"density=0.3 n=7"`` (the order of the dict)."""
    return " ".join(f"{k}={v}" for k, v in cell.items()) or "all"


# ---- recipes (module-level functions, so that partials of them pickle) ------------------------
def _generated(n: int, density: float, shape: str, seed: int, name: str) -> Scene:
    from rearrange.generate import generate

    scene = generate(n, density, shape, seed, width=SIDE, height=SIDE)
    return scene.replace(name=name)


def disc_tray(scene: Scene, slots: int) -> tuple[float, float]:
    """Size of a one-row tray of ``slots`` slots for the scene's first disc (each slot 1.1
    diameters square, so a disc fits without an exact pose)."""
    shape = scene.objects[0].shape
    r = float(getattr(shape, "radius", 0.0)) or scene.bodies[0].radius
    return (slots * 2.2 * r, 2.2 * r)


def _variant_generated(n: int, density: float, seed: int, name: str, classes: int,
                       slots: int) -> Scene:
    """A TRLB-like disc scene with ``classes`` classes (0: labelled) and a tray of ``slots``
    disc-sized slots (0: none) beside the workspace (docs/variants.md)."""
    from rearrange.generate import generate, with_variants

    scene = generate(n, density, "circle", seed, width=SIDE, height=SIDE)
    tray = disc_tray(scene, slots) if slots else None
    return with_variants(scene, classes=classes or None, tray=tray).replace(name=name)


def _rect(oid: int | str, w: float, h: float, start: tuple[float, float],
          goal: tuple[float, float]) -> dict[str, Any]:
    return {"id": oid, "shape": {"type": "rectangle", "width": w, "height": h},
            "start": {"x": start[0], "y": start[1]}, "goal": {"x": goal[0], "y": goal[1]}}


def _smoke(which: str) -> Scene:
    from rearrange.examples import example_scene

    if which == "example":
        return example_scene().replace(name="smoke-example")
    objects = {
        "trivial": [_rect(1, 10, 10, (10, 10), (80, 80)), _rect(2, 10, 10, (10, 80), (80, 10))],
        "swap": [_rect("a", 20, 20, (30, 50), (70, 50)), _rect("b", 20, 20, (70, 50), (30, 50))],
        "cycle3": [_rect(1, 20, 20, (20, 50), (50, 50)), _rect(2, 20, 20, (50, 50), (80, 50)),
                   _rect(3, 20, 20, (80, 50), (20, 50))],
    }[which]
    return Scene.from_dict({"name": f"smoke-{which}",
                            "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
                            "objects": objects})


def _random_poses(scene: Scene, rng: np.random.Generator, attempts: int = 50) -> np.ndarray:
    """Non-overlapping random poses for all of ``scene``'s objects (uniform positions, headings).

    Objects are placed one by one, largest first; when one finds no free pose among the samples,
    the whole arrangement is drawn again (bounded by ``attempts``).
    """
    from rearrange.geometry import sample_free_poses

    order = np.argsort(-scene.areas, kind="stable")
    for _ in range(attempts):
        lay = scene.layout()
        for k in range(scene.n):
            lay.lift(k)
        for k in order:
            free = sample_free_poses(lay, int(k), rng, count=256,
                                     thetas=rng.uniform(-180.0, 180.0, size=64).tolist())
            if len(free) == 0:
                break
            lay.move(int(k), free[0])
        else:
            return lay.poses.copy()
    raise RuntimeError(f"{scene.name}: no random arrangement found in {attempts} attempts")


def _pose(p: np.ndarray) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "theta": float(p[2])}


def _paper(mode: str, seed: int) -> Scene:
    from rearrange.examples import example_scene

    base = example_scene()
    if mode == "example":
        return base
    # One stream per mode, so that the two random cells are independent samples.
    rng = np.random.default_rng((seed, 1 if mode == "random-start" else 2))
    starts = _random_poses(base, rng)
    goals = _random_poses(base, rng) if mode == "random-both" else base.goals
    d = base.to_dict()
    d["name"] = f"paper-{mode}-s{seed}"
    for o, s, g in zip(d["objects"], starts, goals, strict=True):
        o["start"], o["goal"] = _pose(s), _pose(g)
    return Scene.from_dict(d)


def _load(path: str) -> Scene:
    return Scene.load(path)


def _trlb_pair(start: str, goal: str, name: str) -> Scene:
    from rearrange.formats import convert

    return convert([start, goal], name=name)


# ---- the suites -------------------------------------------------------------------------------
def _grid(prefix: str, shape: str, densities: tuple[float, ...], sizes: tuple[int, ...],
          runs: int, seed: int) -> list[Instance]:
    out = []
    for d in densities:
        for n in sizes:
            for r in range(runs):
                name = f"{prefix}-d{d:.2f}-n{n}-s{seed + r}"
                out.append(Instance(name, functools.partial(_generated, n, d, shape, seed + r,
                                                            name), {"density": d, "n": n}))
    return out


def _variant_grid(prefix: str, key: str, values: tuple[int, ...], densities: tuple[float, ...],
                  sizes: tuple[int, ...], runs: int, seed: int) -> list[Instance]:
    """One instance per density x n x run x ``key`` value: the same scene (same seed) with
    ``classes`` or tray ``slots`` set to each value, so the cells compare like with like."""
    out = []
    for d in densities:
        for n in sizes:
            for r in range(runs):
                for v in values:
                    name = f"{prefix}-d{d:.2f}-n{n}-s{seed + r}-{key}{v}"
                    classes, slots = (v, 0) if key == "classes" else (0, v)
                    out.append(Instance(name, functools.partial(
                        _variant_generated, n, d, seed + r, name, classes, slots),
                        {"density": d, "n": n, key: v}))
    return out


def _natural(path: Path) -> tuple[Any, ...]:
    """Sort key reading digit runs as numbers (``arr2`` before ``arr10``)."""
    return tuple((0, int(t)) if t.isdigit() else (1, t) for t in re.split(r"(\d+)", path.name))


def _natural_parts(rel: Path) -> tuple[Any, ...]:
    """:func:`_natural` of every folder name of a relative path, in order."""
    return tuple(_natural(Path(part)) for part in rel.parts)


def _json_files(folder: str, suite: str, recursive: bool = False) -> list[Path]:
    p = Path(folder).expanduser()
    if not p.is_dir():
        raise InputError("suite", f"{suite}: {folder!r} is not a folder")
    found = p.rglob("*.json") if recursive else p.glob("*.json")
    # Natural order by folder, then by name (``D=0.4/n=10/2_...`` before ``.../10_...``).
    files = sorted(found, key=lambda f: (*_natural_parts(f.relative_to(p).parent), *_natural(f)))
    if not files:
        raise InputError("suite", f"{suite}: no *.json files in {folder!r}")
    return files


def _dir_suite(folder: str, suite: str) -> list[Instance]:
    out = []
    for f in _json_files(folder, suite):
        data = read_json(f)
        n = len(data.get("objects", [])) if isinstance(data, dict) else 0
        out.append(Instance(f.stem, functools.partial(_load, str(f)), {"n": n}))
    return out


def _trlb_dir_suite(folder: str, suite: str) -> list[Instance]:
    groups: dict[tuple[Any, ...], list[Path]] = {}
    files = []
    seen: set[bytes] = set()
    for f in _json_files(folder, suite, recursive=True):
        # The same arrangement twice (a copy, a link) would pair with itself: kept once.
        digest = hashlib.sha1(f.read_bytes()).digest()
        if digest not in seen:
            seen.add(digest)
            files.append(f)
    # Instance names use file names, or paths below the folder when names repeat.
    stems = [f.stem for f in files]
    unique = len(set(stems)) == len(stems)
    label = {f: f.stem if unique else f.relative_to(Path(folder).expanduser()).with_suffix("")
             .as_posix() for f in files}
    for f in files:
        data = read_json(f)
        if not isinstance(data, dict) or not isinstance(data.get("point_list"), list):
            raise InputError("point_list", "not a TRLB arrangement file", str(f))
        key = (len(data["point_list"]), data.get("Object_Radius"), data.get("Object_Shape"),
               data.get("Workspace_Width"), data.get("Workspace_Height"))
        groups.setdefault(key, []).append(f)
    out = []
    for (n, radius, _, width, height), files in groups.items():
        if len(files) < 2:
            continue
        cell: dict[str, Any] = {"n": n}
        if all(isinstance(v, int | float) for v in (radius, width, height)):
            cell = {"density": round(n * math.pi * radius**2 / (width * height), 3), "n": n}
        for k, f in enumerate(files):
            g = files[(k + 1) % len(files)]
            name = f"{label[f]}-to-{label[g]}"
            out.append(Instance(name, functools.partial(_trlb_pair, str(f), str(g), name), cell))
    if not out:
        raise InputError("suite", f"{suite}: no two arrangements in {folder!r} share object "
                         "count, radius and workspace")
    return out


def _smoke_suite(runs: int, seed: int) -> list[Instance]:
    return [Instance(f"smoke-{w}", functools.partial(_smoke, w), {"n": n})
            for w, n in (("trivial", 2), ("swap", 2), ("cycle3", 3), ("example", 7))]


def _paper_suite(runs: int, seed: int) -> list[Instance]:
    out = [Instance("paper-example", functools.partial(_paper, "example", seed),
                    {"kind": "example"})]
    for mode in ("random-start", "random-both"):
        out += [Instance(f"paper-{mode}-s{seed + r}", functools.partial(_paper, mode, seed + r),
                         {"kind": mode}) for r in range(runs)]
    return out


@dataclass(frozen=True)
class Suite:
    """A registered suite: ``build(runs, seed)`` lists its instances (``build(path, name)`` for
    a suite named by a prefix and a folder, e.g. ``dir:PATH``)."""

    name: str
    description: str
    build: Callable[..., list[Instance]]


#: Named suites; see ``docs/benchmarks.md`` for what each holds.
SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite("smoke", "four tiny scenes (2, 2, 3 objects and the bundled example); runs ignored",
              _smoke_suite),
        Suite("trlb", "discs as in TRLB: densities 0.3-0.6 x n = 7, 10, 20, 40, 100",
              functools.partial(_grid, "trlb", "circle", TRLB_DENSITIES, TRLB_SIZES)),
        Suite("rectangles", "rectangles: densities 0.2-0.4 x n = 7, 10, 20, 40",
              functools.partial(_grid, "rectangles", "rectangle", SHAPE_DENSITIES,
                                SHAPE_SIZES)),
        Suite("mixed", "every shape kind, cycled: densities 0.2-0.4 x n = 7, 10, 20, 40",
              functools.partial(_grid, "mixed", "mixed", SHAPE_DENSITIES, SHAPE_SIZES)),
        Suite("paper", "the bundled example's objects: the example, random starts, random "
              "starts and goals", _paper_suite),
        Suite("unlabeled", "TRLB-like discs, labelled (classes=0), all one class (1) and 4 "
              "classes: densities 0.3-0.6 x n = 10, 20, 40",
              functools.partial(_variant_grid, "unlabeled", "classes", (0, 1, 4),
                                TRLB_DENSITIES, (10, 20, 40))),
        Suite("tray", "dense TRLB-like discs (density 0.6, 0.7) with no tray and trays of 2 and "
              "5 disc-sized slots beside the table: n = 10, 20, 40",
              functools.partial(_variant_grid, "tray", "slots", (0, 2, 5), (0.6, 0.7),
                                (10, 20, 40))),
    )
}
#: Suites named by a prefix and a folder.
FOLDER_SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite("dir:PATH", "every *.json scene file in the folder", _dir_suite),
        Suite("trlb:PATH", "a folder of TRLB arrangement files, paired start -> goal",
              _trlb_dir_suite),
    )
}
#: How the suite names read in error messages and help.
KNOWN = ", ".join((*SUITES, *FOLDER_SUITES))


def suite(name: str, runs: int = 10, seed: int = 0) -> list[Instance]:
    """The instances of suite ``name`` (:data:`SUITES`, or a :data:`FOLDER_SUITES` prefix and
    a folder), in a fixed order.

    Raises
    ------
    InputError
        Unknown names, unusable folders (field ``suite``) and ``runs < 1`` (``runs``).
    """
    if runs < 1:
        raise InputError("runs", "must be >= 1")
    for spec in FOLDER_SUITES.values():
        prefix = spec.name.split(":", 1)[0] + ":"
        if name.startswith(prefix):
            return spec.build(name[len(prefix):], name)
    named = SUITES.get(name)
    if named is None:
        raise InputError("suite", f"unknown suite {name!r} (known: {KNOWN})")
    return named.build(runs, seed)


def scenes(name: str, runs: int = 10, seed: int = 0) -> list[tuple[str, Scene]]:
    """Suite ``name`` as ``(instance name, Scene)`` pairs, built here."""
    return [(inst.name, inst.scene()) for inst in suite(name, runs, seed)]
