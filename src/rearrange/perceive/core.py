"""A scene from two top-down images: find, match and fit the objects (``rearrange perceive``).

Conventions (docs/perceive.md): the camera looks straight down; the image's left edge is
``xmin``, its top row ``ymax``. Object ids are 1, 2, ... in reading order of the start image:
by the start centre's ``y`` from the top (largest first), ties by ``x``. Objects that are found in
one image only are left out, with a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from rearrange.errors import InputError
from rearrange.perceive.fit import Fit, fit_object
from rearrange.perceive.render import world_outline
from rearrange.perceive.segment import Region, region_moments, segment
from rearrange.scene import Scene

#: Matching cost above which two regions are not the same object.
MATCH_GATE = 6.0


@dataclass(frozen=True)
class Frame:
    """Image to scene map: ``x = xmin + u / sx``, ``y = ymax - v / sy`` (``u, v`` in pixels)."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float
    sx: float
    sy: float

    @classmethod
    def of(
        cls,
        width: int,
        height: int,
        workspace: tuple[float, float, float, float] | None,
        scale: float | None = None,
    ) -> Frame:
        """The workspace given (or the image extent, times ``scale`` units per pixel)."""
        if workspace is None:
            k = 1.0 if scale is None else scale
            workspace = (0.0, 0.0, width * k, height * k)
        x0, y0, x1, y1 = workspace
        return cls(x0, y0, x1, y1, width / (x1 - x0), height / (y1 - y0))

    def to_scene(self, uv: NDArray[np.float64]) -> NDArray[np.float64]:
        """Image points ``(k, 2)`` to scene points (counter-clockwise stays counter-clockwise)."""
        pts = np.column_stack([self.xmin + uv[:, 0] / self.sx, self.ymax - uv[:, 1] / self.sy])
        return pts[::-1].copy()

    @property
    def pixel(self) -> float:
        """Size of one pixel in scene units (the mean of both axes)."""
        return 0.5 * (1.0 / self.sx + 1.0 / self.sy)


@dataclass(frozen=True)
class Perception:
    """The scene found, and the warnings (one line each) about what could not be matched."""

    scene: Scene
    warnings: tuple[str, ...] = ()
    start_regions: tuple[Region, ...] = ()
    goal_regions: tuple[Region, ...] = ()
    fits: tuple[Fit, ...] = field(default=(), repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The scene as a ``rearrange-scene/1`` document."""
        return self.scene.to_dict()


def load_image(path: str | Path) -> NDArray[np.uint8]:
    """An RGB image as an ``(h, w, 3)`` array; any failure is an InputError naming the file."""
    from PIL import Image, UnidentifiedImageError

    src = str(path)
    try:
        with Image.open(path) as im:
            im.load()
            arr = np.asarray(im.convert("RGB"))
    except FileNotFoundError:
        raise InputError("", "no such file", src) from None
    except IsADirectoryError:
        raise InputError("", "is a directory, not an image", src) from None
    except UnidentifiedImageError:
        raise InputError("", "not an image PIL can read (PNG or JPEG expected)", src) from None
    except (OSError, ValueError) as exc:
        raise InputError("", f"cannot read image: {exc}", src) from None
    if arr.shape[0] < 8 or arr.shape[1] < 8:
        raise InputError("", f"image is too small ({arr.shape[1]} x {arr.shape[0]} px)", src)
    return arr


def _features(regions: tuple[Region, ...], frame: Frame) -> NDArray[np.float64]:
    """Per region: log area, log elongation, rectangularity, colour (3).

    Rectangularity (area over the minimum-area rectangle's) tells rectangles (1), ellipses
    (0.785) and polygons apart and, unlike the perimeter, hardly depends on outline noise.
    """
    rows = []
    for r in regions:
        pts = frame.to_scene(r.outline)
        a, _, _, cov = region_moments(pts)
        ev = np.linalg.eigvalsh(cov)
        elong = 0.5 * math.log(max(ev[1], 1e-12) / max(ev[0], 1e-12))
        box = shapely.minimum_rotated_rectangle(shapely.Polygon(pts)).area
        rect = a / max(float(box), 1e-12)
        rows.append([math.log(max(a, 1e-12)), elong, rect, *r.colour.tolist()])
    return np.asarray(rows, dtype=float).reshape(-1, 6)


def match(fa: NDArray[np.float64], fb: NDArray[np.float64]) -> list[tuple[int, int, float]]:
    """Optimal one-to-one assignment of regions by shape and colour; gated pairs are dropped."""
    if len(fa) == 0 or len(fb) == 0:
        return []
    # Scales: area 8 %, elongation 0.12, rectangularity 0.04, colour 0.06 (normalised units).
    w = np.array([1 / 0.08, 1 / 0.12, 1 / 0.04, 1 / 0.06, 1 / 0.06, 1 / 0.06])
    d = (fa[:, None, :] - fb[None, :, :]) * w
    cost = np.sqrt(np.sum(d[:, :, :3] ** 2, axis=2) + np.sum(d[:, :, 3:] ** 2, axis=2))
    ia, ib = linear_sum_assignment(np.minimum(cost, 10 * MATCH_GATE))
    return [
        (int(i), int(j), float(cost[i, j]))
        for i, j in zip(ia, ib, strict=True)
        if cost[i, j] <= MATCH_GATE
    ]


def _footprint(shape: dict[str, Any], pose: tuple[float, float, float]) -> shapely.Polygon:
    from pydantic import TypeAdapter

    from rearrange.geometry import Shape

    sh = TypeAdapter(Shape).validate_python(shape)
    return shapely.Polygon(world_outline(sh, *pose))


class _Jammed(Exception):
    """Footprints that could not be pushed apart (a mis-segmented or mis-fitted object)."""

    def __init__(self, pairs: list[tuple[int, int]]):
        super().__init__(pairs)
        self.pairs = pairs


def _round_pose(p: tuple[float, float, float], digits: int) -> tuple[float, float, float]:
    return (round(p[0], digits), round(p[1], digits), round(p[2], 4))


def _rounded(f: Fit, digits: int) -> Fit:
    """The fit with sizes rounded to a thousandth of a pixel (files stay readable)."""
    shape: dict[str, Any] = {}
    for k, v in f.shape.items():
        if k == "points":
            shape[k] = [[round(a, digits), round(b, digits)] for a, b in v]
        elif isinstance(v, float):
            shape[k] = round(v, digits)
        else:
            shape[k] = v
    return Fit(f.kind, shape, f.poses, f.error)


def _separate(
    fits: list[Fit], view: int, frame: Frame, warnings: list[str], name: str
) -> list[tuple[float, float, float]]:
    """Poses of one view moved (sub-pixel) so footprints lie inside and do not overlap."""
    poses = [f.poses[view] for f in fits]
    gap = 5e-3 * frame.pixel  # more than the rounding of the written poses
    moved = 0.0

    def fp(k: int) -> shapely.Polygon:
        return _footprint(fits[k].shape, poses[k])

    def clamp(k: int) -> None:
        nonlocal moved
        x0, y0, x1, y1 = fp(k).bounds
        dx = max(0.0, frame.xmin + gap - x0) - max(0.0, x1 - (frame.xmax - gap))
        dy = max(0.0, frame.ymin + gap - y0) - max(0.0, y1 - (frame.ymax - gap))
        if dx or dy:
            x, y, t = poses[k]
            poses[k] = (x + dx, y + dy, t)
            moved = max(moved, math.hypot(dx, dy))

    for k in range(len(fits)):
        clamp(k)
    for _ in range(60):
        geoms = [fp(k) for k in range(len(fits))]
        tree = shapely.STRtree(geoms)
        a, b = tree.query(geoms, predicate="intersects")
        pairs = [(i, j) for i, j in zip(a.tolist(), b.tolist(), strict=True) if i < j]
        bad = [
            (i, j)
            for i, j in pairs
            if geoms[i].intersection(geoms[j]).area > 0 or geoms[i].distance(geoms[j]) < gap
        ]
        if not bad:
            break
        for i, j in bad:
            xi, yi, ti = poses[i]
            xj, yj, tj = poses[j]
            d = np.array([xj - xi, yj - yi])
            n = float(np.linalg.norm(d))
            d = d / n if n > 1e-12 else np.array([1.0, 0.0])
            gi, gj = fp(i), fp(j)
            # Smallest push along the centre line that separates the pair (bisection).
            lo, hi = 0.0, max(frame.pixel, 1e-9)
            while (
                shapely.affinity.translate(gj, *(hi * d)).intersects(
                    shapely.affinity.translate(gi, *(-hi * d))
                )
                and hi < 1e6
            ):
                hi *= 2
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                if shapely.affinity.translate(gj, *(mid * d)).intersects(
                    shapely.affinity.translate(gi, *(-mid * d))
                ):
                    lo = mid
                else:
                    hi = mid
            s = hi + gap
            poses[i] = (xi - s * d[0], yi - s * d[1], ti)
            poses[j] = (xj + s * d[0], yj + s * d[1], tj)
            moved = max(moved, s)
            clamp(i)
            clamp(j)
    else:
        raise _Jammed(bad)
    if moved > 0.5 * frame.pixel:
        warnings.append(
            f"{name}: footprints moved by up to {moved / frame.pixel:.2f} px to lie inside the "
            "workspace and not overlap"
        )
    return poses


def perceive(
    start: NDArray[np.uint8],
    goal: NDArray[np.uint8],
    workspace: tuple[float, float, float, float] | None = None,
    units: str | None = None,
    scale: float | None = None,
    names: tuple[str, str] = ("start image", "goal image"),
    scene_name: str = "perceived",
) -> Perception:
    """A well-formed scene from a start and a goal image (``(h, w, 3)`` RGB arrays).

    ``workspace`` is ``(xmin, ymin, xmax, ymax)`` of the area the images show; without it the
    workspace is the image extent in pixels (times ``scale`` units per pixel when given).
    ``names`` label the two images in errors and warnings. Raises :class:`InputError` when the
    images differ in size or no object is found.
    """
    if start.shape != goal.shape:
        raise InputError(
            "",
            f"size {goal.shape[1]} x {goal.shape[0]} px differs from the start image's "
            f"{start.shape[1]} x {start.shape[0]} px",
            names[1],
        )
    h, w = start.shape[:2]
    frame = Frame.of(w, h, workspace, scale)
    seg_a, seg_b = segment(start), segment(goal)
    for sg, nm in ((seg_a, names[0]), (seg_b, names[1])):
        if not sg.regions:
            raise InputError("", "no objects found on the work surface", nm)
    warnings: list[str] = []
    ra, rb = seg_a.regions, seg_b.regions
    pairs = match(_features(ra, frame), _features(rb, frame))
    used_a = {i for i, _, _ in pairs}
    used_b = {j for _, j, _ in pairs}

    def where(r: Region) -> str:
        pts = frame.to_scene(r.outline)
        _, cx, cy, _ = region_moments(pts)
        return f"({cx:.4g}, {cy:.4g})"

    for i, r in enumerate(ra):
        if i not in used_a:
            warnings.append(
                f"{names[0]}: object at {where(r)} has no match in the goal image; left out"
            )
    for j, r in enumerate(rb):
        if j not in used_b:
            warnings.append(
                f"{names[1]}: object at {where(r)} has no match in the start image; left out"
            )
    if not pairs:
        raise InputError("", "no object could be matched between the two images", names[0])
    fits = [
        fit_object((frame.to_scene(ra[i].outline), frame.to_scene(rb[j].outline)), frame.pixel)
        for i, j, _ in pairs
    ]
    for i, j, _ in pairs:
        for r, nm in ((ra[i], names[0]), (rb[j], names[1])):
            if r.touches_border:
                warnings.append(
                    f"{nm}: object at {where(r)} runs along the image border: its footprint may "
                    "be cut off"
                )
    order = sorted(range(len(fits)), key=lambda k: (-fits[k].poses[0][1], fits[k].poses[0][0]))
    digits = max(0, math.ceil(-math.log10(frame.pixel / 1000.0)))
    fits = [_rounded(fits[k], digits) for k in order]
    while True:
        try:
            starts = [_round_pose(p, digits) for p in _separate(fits, 0, frame, warnings, names[0])]
            goals = [_round_pose(p, digits) for p in _separate(fits, 1, frame, warnings, names[1])]
            break
        except _Jammed as jam:
            # Leave out the worse-fitting object of the first pair that stays overlapping.
            i, j = jam.pairs[0]
            k = i if fits[i].error / frame.pixel >= fits[j].error / frame.pixel else j
            x, y, _ = fits[k].poses[0]
            warnings.append(
                f"object at ({x:.4g}, {y:.4g}) in the start image overlaps its "
                "neighbours in one image however it is placed; left out"
            )
            fits = fits[:k] + fits[k + 1 :]
            if not fits:
                raise InputError(
                    "", "no object could be placed without overlaps", names[0]
                ) from None
    objects = [
        {
            "id": k + 1,
            "shape": f.shape,
            "start": {"x": s[0], "y": s[1], "theta": s[2]},
            "goal": {"x": g[0], "y": g[1], "theta": g[2]},
        }
        for k, (f, s, g) in enumerate(zip(fits, starts, goals, strict=True))
    ]
    data: dict[str, Any] = {
        "name": scene_name,
        "workspace": {
            "xmin": frame.xmin,
            "ymin": frame.ymin,
            "xmax": frame.xmax,
            "ymax": frame.ymax,
        },
        "objects": objects,
    }
    if units is not None:
        data["units"] = units
    elif workspace is None and scale is None:
        data["units"] = "px"
    scene = Scene.from_dict(data, source="perceived scene")
    return Perception(scene, tuple(warnings), ra, rb, tuple(fits))
