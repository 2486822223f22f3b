"""Top-down camera images of a scene, drawn by the project (test data for ``perceive``).

:func:`render_pair` draws a scene's start and goal arrangements as two images seen by one camera
looking straight down on a table: the same table texture, light and object colours in both, sensor
noise drawn afresh per image. :class:`Conditions` says how hard the images are (noise, blur, uneven
light, shadows, table texture, JPEG compression); :data:`CONDITIONS` names three presets.

Geometry (the contract's camera convention): the image spans the workspace exactly, its left edge
is ``xmin`` and its top row ``ymax``; pixel ``(row, col)`` covers ``u in [col, col + 1)``,
``v in [row, row + 1)`` of the continuous image coordinates ``u = (x - xmin) * sx``,
``v = (ymax - y) * sy``. Footprints are drawn with 8 x 8 supersampling (anti-aliased edges).
"""

from __future__ import annotations

import colorsys
import io
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage

from rearrange.geometry import Circle, Ellipse, Polygon, Rectangle
from rearrange.scene import Scene

RGB = tuple[float, float, float]

#: Default table colour (light wood), 8-bit sRGB levels.
TABLE = (178.0, 152.0, 118.0)
_SUPERSAMPLE = 8
_CURVE = 256  # vertices of a drawn circle or ellipse


@dataclass(frozen=True)
class Conditions:
    """How a camera image departs from an ideal one. Levels are 8-bit grey levels."""

    noise: float = 0.0  # standard deviation of Gaussian sensor noise, per channel
    blur: float = 0.0  # Gaussian blur (defocus) sigma in pixels
    light: float = 0.0  # uneven light: relative brightness spread across the image (0.3 = +-15 %)
    shadow: float = 0.0  # darkening of the table under an object's cast shadow (0..1)
    texture: float = 0.0  # table texture (wood grain and blotches) amplitude
    shading: float = 0.0  # brightness spread across one object (its own light gradient)
    jpeg: int | None = None  # JPEG quality (None: lossless)

    def __post_init__(self) -> None:
        for name in ("noise", "blur", "light", "shadow", "texture", "shading"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if self.shadow > 0.9 or self.light > 1.0:
            raise ValueError("shadow must be <= 0.9 and light <= 1")
        if self.jpeg is not None and not 1 <= self.jpeg <= 100:
            raise ValueError(f"jpeg quality must be 1..100, got {self.jpeg!r}")


#: Presets: an ideal image, a typical cell camera, and a poor one.
CONDITIONS: dict[str, Conditions] = {
    "clean": Conditions(),
    "moderate": Conditions(
        noise=4.0, blur=0.8, light=0.3, shadow=0.35, texture=6.0, shading=0.06, jpeg=85
    ),
    "harsh": Conditions(
        noise=9.0, blur=1.4, light=0.6, shadow=0.55, texture=12.0, shading=0.12, jpeg=55
    ),
}


@dataclass(frozen=True)
class Camera:
    """Image size and the scene-to-pixel map of :func:`render`."""

    width: int
    height: int
    xmin: float
    ymax: float
    sx: float  # pixels per scene unit along x
    sy: float  # pixels per scene unit along y

    @classmethod
    def for_scene(cls, scene: Scene, size: int = 800) -> Camera:
        """A camera whose image spans the workspace, ``size`` pixels along its longer side."""
        ws = scene.workspace
        scale = size / max(ws.width, ws.height)
        w = max(1, round(ws.width * scale))
        h = max(1, round(ws.height * scale))
        return cls(w, h, ws.xmin, ws.ymax, w / ws.width, h / ws.height)

    def to_image(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Scene points ``(k, 2)`` to continuous image coordinates ``(u, v)``."""
        return np.column_stack([(xy[:, 0] - self.xmin) * self.sx, (self.ymax - xy[:, 1]) * self.sy])


@dataclass(frozen=True)
class Look:
    """What stays the same between the start and the goal image: table, light, colours."""

    table: NDArray[np.float64]  # (h, w, 3) table surface, before the light
    light: NDArray[np.float64]  # (h, w) multiplicative light field
    colours: dict[int | str, RGB] = field(default_factory=dict)
    shadow_offset: tuple[float, float] = (0.0, 0.0)  # (du, dv) pixels
    shading_dir: float = 0.0  # radians


def object_colours(
    scene: Scene, rng: np.random.Generator, table: RGB = TABLE
) -> dict[int | str, RGB]:
    """Distinct colours per object id: hues spread by the golden angle from a random start.

    Saturation and value are drawn so that every colour differs clearly from ``table``.
    """
    out: dict[int | str, RGB] = {}
    hue = float(rng.uniform(0, 1))
    tab = np.asarray(table)
    for o in scene.objects:
        for _ in range(50):
            s = float(rng.uniform(0.35, 0.85))
            v = float(rng.uniform(0.35, 0.95))
            rgb = np.asarray(colorsys.hsv_to_rgb(hue % 1.0, s, v)) * 255.0
            if np.linalg.norm(rgb - tab) > 60:
                break
        hue += 0.618034
        out[o.id] = (float(rgb[0]), float(rgb[1]), float(rgb[2]))
    return out


def make_look(
    scene: Scene,
    camera: Camera,
    conditions: Conditions,
    rng: np.random.Generator,
    table: RGB = TABLE,
    colours: dict[int | str, RGB] | None = None,
) -> Look:
    """Draw the table texture, the light field and the object colours once for both images."""
    h, w = camera.height, camera.width
    base = np.broadcast_to(np.asarray(table, dtype=float), (h, w, 3)).copy()
    if conditions.texture > 0:
        grain = ndimage.gaussian_filter(rng.standard_normal((h, w)), sigma=(0.7, 25.0))
        blotch = ndimage.gaussian_filter(rng.standard_normal((h, w)), sigma=18.0)
        fine = rng.standard_normal((h, w))
        tex = grain / (grain.std() + 1e-12) + 0.7 * blotch / (blotch.std() + 1e-12) + 0.3 * fine
        base += conditions.texture * tex[:, :, None] * np.array([1.0, 0.9, 0.75])
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    xx, yy = xx / max(w, h) - 0.5 * w / max(w, h), yy / max(w, h) - 0.5 * h / max(w, h)
    light = np.ones((h, w))
    if conditions.light > 0:
        a = float(rng.uniform(0, 2 * math.pi))
        cx, cy = rng.uniform(-0.3, 0.3, size=2)
        grad = xx * math.cos(a) + yy * math.sin(a)
        spot = -((xx - cx) ** 2 + (yy - cy) ** 2)
        field_ = 0.6 * grad / (np.ptp(grad) + 1e-12) + 0.4 * spot / (np.ptp(spot) + 1e-12)
        field_ = (field_ - field_.min()) / (np.ptp(field_) + 1e-12) - 0.5
        light = 1.0 + conditions.light * field_
    size = math.sqrt(scene.workspace.area / max(1, scene.n)) * math.sqrt(camera.sx * camera.sy)
    a = float(rng.uniform(0, 2 * math.pi))
    off = 0.04 * size
    cols = colours if colours is not None else object_colours(scene, rng, table)
    return Look(
        base,
        light,
        cols,
        (off * math.cos(a), off * math.sin(a)),
        float(rng.uniform(0, 2 * math.pi)),
    )


def _outline(shape: Rectangle | Circle | Ellipse | Polygon) -> NDArray[np.float64]:
    if isinstance(shape, Circle | Ellipse):
        a, b = (
            (shape.radius, shape.radius)
            if isinstance(shape, Circle)
            else (shape.width / 2, shape.height / 2)
        )
        t = np.linspace(0.0, 2 * math.pi, _CURVE, endpoint=False)
        return np.column_stack([a * np.cos(t), b * np.sin(t)])
    if isinstance(shape, Rectangle):
        w, h = shape.width / 2, shape.height / 2
        return np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
    return np.asarray(shape.points, dtype=float)


def world_outline(
    shape: Rectangle | Circle | Ellipse | Polygon, x: float, y: float, theta: float
) -> NDArray[np.float64]:
    """The shape's outline at pose ``(x, y, theta)`` (curves with 256 vertices)."""
    p = _outline(shape)
    t = math.radians(theta)
    c, s = math.cos(t), math.sin(t)
    return np.column_stack([p[:, 0] * c - p[:, 1] * s + x, p[:, 0] * s + p[:, 1] * c + y])


def coverage(
    outline_uv: NDArray[np.float64], height: int, width: int
) -> tuple[NDArray[np.float64], int, int]:
    """Anti-aliased coverage (0..1) of a polygon in image coordinates, on its pixel bounding box.

    Returns ``(cov, row0, col0)``: ``cov[i, j]`` is the covered fraction of pixel
    ``(row0 + i, col0 + j)``, from an exact inside test of 8 x 8 sample points per pixel
    (even-odd scanlines, so any simple polygon works).
    """
    u0 = max(0, math.floor(outline_uv[:, 0].min()) - 1)
    v0 = max(0, math.floor(outline_uv[:, 1].min()) - 1)
    u1 = min(width, math.ceil(outline_uv[:, 0].max()) + 1)
    v1 = min(height, math.ceil(outline_uv[:, 1].max()) + 1)
    if u1 <= u0 or v1 <= v0:
        return np.zeros((0, 0)), v0, u0
    ss = _SUPERSAMPLE
    nu, nv = (u1 - u0) * ss, (v1 - v0) * ss
    # Work in sample units: sample (i, j) has its centre at (j + 0.5, i + 0.5).
    p = (outline_uv - np.array([u0, v0])) * ss
    a, b = p, np.roll(p, -1, axis=0)
    yc = np.arange(nv)[:, None] + 0.5
    lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    crosses = (yc >= lo) & (yc < hi)
    dy = np.where(b[:, 1] == a[:, 1], 1.0, b[:, 1] - a[:, 1])
    xs = a[:, 0] + (yc - a[:, 1]) * (b[:, 0] - a[:, 0]) / dy
    xs = np.sort(np.where(crosses, xs, np.inf), axis=1)
    k = int(crosses.sum(axis=1).max()) if crosses.any() else 0
    diff = np.zeros((nv, nu + 1))
    rows = np.arange(nv)
    for e in range(0, k - 1, 2):
        x0, x1 = xs[:, e], xs[:, e + 1]
        ok = np.isfinite(x1)
        # samples j with x0 <= j + 0.5 < x1
        j0 = np.clip(np.ceil(x0[ok] - 0.5), 0, nu).astype(int)
        j1 = np.clip(np.ceil(x1[ok] - 0.5), 0, nu).astype(int)
        np.add.at(diff, (rows[ok], j0), 1.0)
        np.add.at(diff, (rows[ok], j1), -1.0)
    inside = np.cumsum(diff[:, :nu], axis=1) > 0.5
    cov = inside.reshape(v1 - v0, ss, u1 - u0, ss).mean(axis=(1, 3))
    return cov, v0, u0


def render(
    scene: Scene,
    which: str,
    camera: Camera,
    look: Look,
    conditions: Conditions,
    rng: np.random.Generator,
) -> Image.Image:
    """One image of the ``which`` (``"start"`` or ``"goal"``) arrangement as an RGB image."""
    if which not in ("start", "goal"):
        raise ValueError(f"which must be 'start' or 'goal', got {which!r}")
    h, w = camera.height, camera.width
    covs = []
    for o in scene.objects:
        pose = o.start if which == "start" else o.target
        uv = camera.to_image(world_outline(o.shape, pose.x, pose.y, pose.theta))
        covs.append(coverage(uv, h, w))
    img = look.table.copy()
    if conditions.shadow > 0:
        occ = np.zeros((h, w))
        for cov, r0, c0 in covs:
            sl = (slice(r0, r0 + cov.shape[0]), slice(c0, c0 + cov.shape[1]))
            occ[sl] = np.maximum(occ[sl], cov)
        du, dv = look.shadow_offset
        soft = max(1.0, 0.6 * math.hypot(du, dv))
        shade = ndimage.gaussian_filter(ndimage.shift(occ, (dv, du), order=1), soft)
        img *= (1.0 - conditions.shadow * np.clip(shade, 0, 1))[:, :, None]
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    gdir = np.array([math.cos(look.shading_dir), math.sin(look.shading_dir)])
    for o, (cov, r0, c0) in zip(scene.objects, covs, strict=True):
        if cov.size == 0:
            continue
        sl = (slice(r0, r0 + cov.shape[0]), slice(c0, c0 + cov.shape[1]))
        colour = np.asarray(look.colours.get(o.id, (90.0, 90.0, 200.0)), dtype=float)
        patch = np.broadcast_to(colour, (*cov.shape, 3)).copy()
        if conditions.shading > 0:
            g = xx[sl] * gdir[0] + yy[sl] * gdir[1]
            span = max(1.0, float(np.ptp(g[cov > 0.5])) if np.any(cov > 0.5) else 1.0)
            g = (g - float(np.mean(g[cov > 0.5])) if np.any(cov > 0.5) else g) / span
            patch *= (1.0 + conditions.shading * g)[:, :, None]
        a = cov[:, :, None]
        img[sl] = img[sl] * (1 - a) + patch * a
    img *= look.light[:, :, None]
    if conditions.blur > 0:
        img = ndimage.gaussian_filter(img, sigma=(conditions.blur, conditions.blur, 0))
    if conditions.noise > 0:
        img = img + rng.normal(0.0, conditions.noise, size=img.shape)
    out = Image.fromarray(np.clip(np.rint(img), 0, 255).astype(np.uint8), "RGB")
    if conditions.jpeg is not None:
        buf = io.BytesIO()
        out.save(buf, format="JPEG", quality=conditions.jpeg)
        buf.seek(0)
        out = Image.open(buf).convert("RGB")
    return out


def render_pair(
    scene: Scene,
    conditions: Conditions | str = "clean",
    seed: int = 0,
    size: int = 800,
    table: RGB = TABLE,
    colours: dict[int | str, RGB] | None = None,
) -> tuple[Image.Image, Image.Image]:
    """The start and the goal image of ``scene`` under ``conditions`` (a preset name or value).

    One seed gives the same pair. ``colours`` maps object ids to RGB (default: distinct random
    colours, see :func:`object_colours`).
    """
    cond = CONDITIONS[conditions] if isinstance(conditions, str) else conditions
    rng = np.random.default_rng(seed)
    camera = Camera.for_scene(scene, size)
    look = make_look(scene, camera, cond, rng, table, colours)
    return (
        render(scene, "start", camera, look, cond, rng),
        render(scene, "goal", camera, look, cond, rng),
    )
