"""Objects on a work surface, found in one top-down image with classical image processing.

Four steps: the table colour and a smooth light field divided out; foreground as what lies off
the shadow segment of the table's colour (hysteresis threshold); touching objects separated by a
colour-edge watershed (merged again or split at a neck by convexity); sub-pixel outlines of each
region's soft coverage. The choices and their parameters: docs/perceive.md, "How it works".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage

#: Lowest relative brightness of the table that still counts as table in shadow.
SHADOW_FLOOR = 0.5
#: How much darker than the table (in its noise units) a table-hued pixel must be to count for
#: an object of the table's hue (:func:`_dark_objects`).
DARK_SIGMAS = 5.0
_POLY_DEGREE = 3


@dataclass(frozen=True)
class Region:
    """One object found in one image, in continuous image coordinates ``(u, v)`` (pixels)."""

    outline: NDArray[np.float64]  # (m, 2) sub-pixel outline, closed implicitly
    colour: NDArray[np.float64]  # median normalised colour of the interior (table = 1, 1, 1)
    area: float  # pixels
    touches_other: bool  # shares a border with another region (was split from it)
    touches_border: bool  # reaches the image border (may be cut off)


@dataclass(frozen=True)
class Segmentation:
    """What :func:`segment` found, with the intermediate maps (for debugging and plots)."""

    regions: tuple[Region, ...]
    normalised: NDArray[np.float64]  # (h, w, 3) image divided by the light field
    score: NDArray[np.float64]  # (h, w) distance from the table, in noise units
    labels: NDArray[np.int32]  # (h, w) region index + 1, 0 for table


def _powers(t: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.column_stack([t**i for i in range(_POLY_DEGREE + 1)])


def _light_field(
    img: NDArray[np.float64], mask: NDArray[np.bool_], step: int
) -> NDArray[np.float64]:
    """Per-channel smooth field fitted to ``img`` over ``mask`` (robust, log space)."""
    h, w, _ = img.shape
    scale = float(max(h, w))
    vs, us = np.mgrid[0:h:step, 0:w:step]
    sub = mask[::step, ::step]
    if sub.sum() < 30:
        sub = np.ones_like(sub)
    terms = [(i, j) for i in range(_POLY_DEGREE + 1) for j in range(_POLY_DEGREE + 1 - i)]
    pu, pv = _powers(us[sub] / scale), _powers(vs[sub] / scale)
    A = np.column_stack([pu[:, i] * pv[:, j] for i, j in terms])
    up, vp = _powers(np.arange(w) / scale), _powers(np.arange(h) / scale)
    out = np.empty_like(img)
    for k in range(3):
        y = np.log(np.maximum(img[::step, ::step, k][sub], 1.0))
        keep = np.ones(len(y), dtype=bool)
        coef: NDArray[np.float64] = np.zeros(A.shape[1])
        for _ in range(4):
            ak = A[keep]
            # Normal equations: 10 unknowns, well conditioned on [0, 1] (lstsq is 50x slower).
            coef = np.asarray(
                np.linalg.solve(ak.T @ ak + 1e-9 * np.eye(A.shape[1]), ak.T @ y[keep]), dtype=float
            )
            r = y - A @ coef
            sd = 1.4826 * float(np.median(np.abs(r[keep]))) + 1e-6
            keep = (r > -2.5 * sd) & (r < 3.0 * sd)
            if keep.sum() < A.shape[1] * 3:
                keep[:] = True
                break
        c = np.zeros((_POLY_DEGREE + 1, _POLY_DEGREE + 1))
        for (i, j), v in zip(terms, coef, strict=True):
            c[i, j] = v
        out[:, :, k] = np.exp(vp @ c.T @ up.T)
    return out


def _table_mask(n: NDArray[np.float64], s_hi: float, perp_max: float) -> NDArray[np.bool_]:
    s = n.mean(axis=2)
    perp = np.linalg.norm(n - s[:, :, None], axis=2)
    return (perp < perp_max) & (s < s_hi) & (s > SHADOW_FLOOR)


def _mode_colour(img: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.clip(img[::2, ::2] // 16, 0, 15).astype(int).reshape(-1, 3)
    code = q[:, 0] * 256 + q[:, 1] * 16 + q[:, 2]
    top = np.bincount(code, minlength=4096).argmax()
    pix = img[::2, ::2].reshape(-1, 3)[code == top]
    return np.median(pix, axis=0)


def _hysteresis(score: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.bool_]:
    weak = score > lo
    lab, n = ndimage.label(weak)
    if n == 0:
        return weak
    strong = np.zeros(n + 1, dtype=bool)
    strong[np.unique(lab[score > hi])] = True
    strong[0] = False
    return strong[lab]


def _disk(r: int) -> NDArray[np.bool_]:
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    return np.asarray(x * x + y * y <= r * r + r, dtype=bool)


def normalise(img: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The image divided by the fitted light field (table -> 1) and the table pixels used."""
    h, w, _ = img.shape
    step = max(1, round(math.sqrt(h * w / 6000)))
    t0 = _mode_colour(img)
    chroma = img / np.maximum(img.sum(axis=2, keepdims=True), 1.0)
    c0 = t0 / max(float(t0.sum()), 1.0)
    mask = np.linalg.norm(chroma - c0, axis=2) < 0.025
    bright = img.sum(axis=2) / max(float(t0.sum()), 1.0)
    mask &= (bright > SHADOW_FLOOR) & (bright < 2.0)
    field = _light_field(img, mask, step)
    for _ in range(2):
        n = img / field
        mask = _table_mask(ndimage.uniform_filter(n, size=(3, 3, 1)), 1.15, 0.06)
        field = _light_field(img, mask, step)
    return img / field, mask


def segment(
    image: NDArray[np.uint8] | NDArray[np.float64],
    min_area: float | None = None,
    high: float = 8.0,
    low: float = 4.0,
) -> Segmentation:
    """Find the objects in one RGB image (``(h, w, 3)``, 0..255).

    ``min_area`` (pixels) drops smaller specks (default: 0.02 % of the image, at least 25 px);
    ``high`` and ``low`` are the hysteresis levels in units of the table's noise.
    """
    img = np.asarray(image, dtype=float)
    h, w, _ = img.shape
    if min_area is None:
        min_area = max(25.0, 2e-4 * h * w)
    n, table0 = normalise(img)
    ns = ndimage.gaussian_filter(n, sigma=(1.0, 1.0, 0))
    s = ns.mean(axis=2)
    perp = np.linalg.norm(ns - s[:, :, None], axis=2)
    table = table0 & _table_mask(ns, 1.15, 0.06)
    if table.sum() < 100:
        table = np.ones((h, w), dtype=bool)
    sig_p = 1.4826 * float(np.median(perp[table])) + 1e-4
    s_tab = s[table]
    sig_s = 1.4826 * float(np.median(np.abs(s_tab - np.median(s_tab)))) + 1e-4
    s_hi = 1.0 + 3.0 * sig_s
    excess = np.maximum(0.0, np.maximum(s - s_hi, SHADOW_FLOOR - s))
    score = np.sqrt((perp / sig_p) ** 2 + (excess / sig_s) ** 2)
    fg = _hysteresis(score, low, high)
    fg = ndimage.binary_opening(fg, structure=_disk(1))
    fg = ndimage.binary_fill_holes(fg)
    lab, k = ndimage.label(fg)
    if k:
        sizes = ndimage.sum_labels(fg, lab, index=np.arange(1, k + 1))
        fg = np.isin(lab, 1 + np.flatnonzero(sizes >= min_area))
    labels = _split(ns, fg, table, min_area)
    found_dark = _dark_objects(s, fg, labels, sig_s, min_area)
    refine: Callable[[int, NDArray[np.float64]], NDArray[np.float64]] | None = None
    if found_dark is not None:
        # Added after the split (they lie outside every region found), so nothing else
        # changes; their outline from their brightness against the table's as the shadows
        # leave it (their own shadow's rim is as dark as they are).
        dark, t = found_dark
        extra, _ = ndimage.label(dark)
        first = int(labels.max())
        labels = np.where(extra > 0, extra + first, labels).astype(np.int32)
        score, b, rhos = _dark_score(s, score, labels, first, t, table, sig_s)

        def sharpen(j: int, uv: NDArray[np.float64]) -> NDArray[np.float64]:
            return _sharp_edge(uv, s, b) if j in rhos else uv

        refine = sharpen
    regions = _regions(labels, score, ns, min_area, refine)
    return Segmentation(tuple(regions), n, score, labels)


def _dark_objects(
    s: NDArray[np.float64], fg: NDArray[np.bool_], labels: NDArray[np.int32], sig_s: float,
    min_area: float,
) -> tuple[NDArray[np.bool_], tuple[int, int]] | None:
    """Objects of the table's hue that are only darker (the shadow segment takes them for table).

    Every cast shadow is its caster shifted by one offset ``t`` (one light): ``t`` is the shift
    of the found foreground that best covers the dark table-hued pixels outside it. A dark
    component ``D`` that is an object ``O`` with its own shadow is ``O | (O + t)``, so ``O`` is
    ``D & (D - t)`` (for convex ``O``). Kept: what is left thicker than a shadow and at least a
    quarter of the median region found, with ``t``. None when there is none."""
    dark = (s < 1.0 - DARK_SIGMAS * sig_s) & ~fg
    if not dark.any() or not fg.any():
        return None
    t = _shadow_shift(dark, fg)
    # A shadow's own pixels are those explained by the shift; what is left is thick only where
    # an object is.
    obj = dark & _shifted(dark, (-t[0], -t[1]))
    obj = ndimage.binary_opening(obj, structure=_disk(2))
    lab, k = ndimage.label(obj)
    if k == 0:
        return None
    idx = np.arange(1, k + 1)
    sizes = ndimage.sum_labels(obj, lab, index=idx)
    thick = np.asarray(ndimage.maximum(ndimage.distance_transform_edt(obj), lab, index=idx))
    found = np.bincount(labels.ravel())[1:]
    least = max(min_area, 0.25 * float(np.median(found[found > 0]))) if found.any() else min_area
    shadow = max(2.0, math.hypot(*t))
    good = np.zeros(k + 1, dtype=bool)
    good[1:] = (sizes >= least) & (thick > shadow + 1.0)
    out = good[lab]
    return (out, t) if out.any() else None


class _Caster:
    """The shadow cast by ``occ`` moved by ``t`` (rows, cols) and blurred by ``sigma`` px, for
    many ``(t, sigma)``: one FFT of ``occ`` (zero-padded so nothing wraps round), then a phase
    ramp and a Gaussian per call."""

    PAD = 64

    def __init__(self, occ: NDArray[np.float64]):
        h, w = occ.shape
        self.shape = (h, w)
        self.full = (h + self.PAD, w + self.PAD)
        self.f = np.fft.rfft2(occ, s=self.full)
        self.fy = np.fft.fftfreq(self.full[0])
        self.fx = np.fft.rfftfreq(self.full[1])
        self._blur: dict[float, NDArray[np.float64]] = {}

    def __call__(self, t: tuple[float, float], sigma: float) -> NDArray[np.float64]:
        if sigma not in self._blur:
            self._blur[sigma] = np.exp(
                -2.0 * (np.pi * sigma) ** 2 * (self.fy[:, None] ** 2 + self.fx[None, :] ** 2))
        ramp = np.outer(np.exp(-2j * np.pi * self.fy * t[0]), np.exp(-2j * np.pi * self.fx * t[1]))
        out = np.fft.irfft2(self.f * ramp * self._blur[sigma], s=self.full)
        return np.asarray(out[: self.shape[0], : self.shape[1]])


def _halved(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Means of 2 x 2 blocks (an odd last row or column dropped)."""
    h, w = a.shape[0] // 2 * 2, a.shape[1] // 2 * 2
    return np.asarray(a[:h, :w].reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3)))


def _shadow_model(
    s: NDArray[np.float64], occ: NDArray[np.bool_], t: tuple[int, int], table: NDArray[np.bool_]
) -> tuple[tuple[float, float], float, float, _Caster]:
    """Shift, softness and depth ``(t, sigma, k)`` of the cast shadows, fitted to the table:
    its brightness is ``1 - k * cast(t, sigma)`` (least squares over the length of the shift
    ``t`` found and the softness, then ``t`` to a quarter pixel, both at half resolution, then
    the softness at full resolution). Also returns the full-resolution caster."""
    near = table & ~ndimage.binary_dilation(occ, iterations=4)

    def fitter(cast: _Caster, sel: NDArray[np.bool_], y: NDArray[np.float64]
               ) -> Callable[[tuple[float, float], float], tuple[float, float]]:
        memo: dict[tuple[float, float, float], tuple[float, float]] = {}

        def fit(tt: tuple[float, float], sigma: float) -> tuple[float, float]:
            key = (tt[0], tt[1], sigma)
            if key not in memo:
                x = cast(tt, sigma)[sel]
                k = float(np.dot(x, y) / max(float(np.dot(x, x)), 1e-12))
                memo[key] = (float(np.sum((y - k * x) ** 2)), k)
            return memo[key]

        return fit

    near2 = _halved(near.astype(float)) == 1.0
    half = fitter(_Caster(_halved(occ.astype(float))), near2, 1.0 - _halved(s)[near2])
    r = math.hypot(*t)
    # The shift found by correlation has the right direction but may be short (it sees the
    # darker core of a soft shadow): search its length and the softness, then refine both.
    best = (np.inf, (float(t[0]), float(t[1])), 1.0)
    for f in (0.75, 1.0, 1.3, 1.7, 2.2, 2.8):
        if r * f > _Caster.PAD / 2:
            break
        tt = (t[0] * f, t[1] * f)
        for g in (0.15, 0.3, 0.45, 0.6, 0.8, 1.0):
            sg = max(0.7, g * r * f)
            e = half((tt[0] / 2, tt[1] / 2), sg / 2)[0]
            if e < best[0]:
                best = (e, tt, sg)
    _, tf, sigma = best
    steps = (-0.5, -0.25, 0.0, 0.25, 0.5)
    tf = min(((tf[0] + a, tf[1] + b) for a in steps for b in steps),
             key=lambda tt: half((tt[0] / 2, tt[1] / 2), sigma / 2)[0])
    cast = _Caster(occ.astype(float))
    full = fitter(cast, near, 1.0 - s[near])
    sigma = min((0.8 * sigma, 0.9 * sigma, sigma, 1.1 * sigma, 1.25 * sigma),
                key=lambda sg: full(tf, sg)[0])
    return tf, sigma, full(tf, sigma)[1], cast


def _dark_score(
    s: NDArray[np.float64],
    score: NDArray[np.float64],
    labels: NDArray[np.int32],
    first: int,
    t: tuple[int, int],
    table: NDArray[np.bool_],
    sig_s: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[int, float]]:
    """``score`` near the dark objects (labels above ``first``) replaced by their coverage,
    unmixed from the table's brightness under the fitted shadows: a pixel of brightness ``s``
    is ``alpha`` object (brightness ``rho``) over table darkened to ``b = 1 - k * cast``, so
    ``alpha = (b - s) / (b - rho)``; where ``b`` and ``rho`` are too close to tell apart, the
    table's own brightness 1 stands in for ``b``. Scaled so that an interior scores as a region
    of contrast ``1 - rho`` would. Also returns ``b`` and each dark object's ``rho``."""
    occ = labels > 0
    tf, sigma, k, cast = _shadow_model(s, occ, t, table)
    b = 1.0 - k * cast(tf, sigma)
    dark = labels > first
    _, (ri, ci) = ndimage.distance_transform_edt(~dark, return_indices=True)
    nearest = labels[ri, ci]
    band = ndimage.binary_dilation(dark, iterations=3) & ((labels == 0) | dark)
    out = score.copy()
    rhos: dict[int, float] = {}
    for j in np.unique(labels[dark]).tolist():
        mine = labels == j
        inner = ndimage.binary_erosion(mine, iterations=2)
        rho = rhos[j] = float(np.median(s[inner if inner.sum() >= 5 else mine]))
        sel = band & (nearest == j)
        bb = b[sel]
        ok = bb - rho > 3.0 * sig_s
        bb = np.where(ok, bb, 1.0)
        alpha = (bb - s[sel]) / np.maximum(bb - rho, 1e-6)
        out[sel] = np.clip(alpha, 0.0, 1.5) * max(1.0 - rho, 1e-6) / sig_s
    return out, b, rhos


#: Edge blurs (px, the camera's and the smoothing's together) tried by :func:`_sharp_edge`.
EDGE_SIGMAS = (0.9, 1.2, 1.5, 1.9)


def _sharp_edge(
    uv: NDArray[np.float64], s: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """A dark object's outline ``uv`` moved to its sharp edge: along each outline normal the
    brightness is fitted by ``alpha rho' + (1 - alpha) (c0 + c1 u) b`` with ``alpha`` a blurred
    step (the object's edge is as sharp as the camera; its shadow is soft), ``rho'``, ``c0`` and
    ``c1`` (the object's shading, the table's texture and the shadow model's error) free per
    normal, the step's place searched on a tenth of a pixel, then a running median along the
    outline. Points whose fit is poor or at the search's end count as missing."""
    from scipy.special import ndtr

    m = len(uv)
    if m < 8:
        return uv
    area2 = float(np.sum(uv[:, 0] * np.roll(uv[:, 1], -1) - np.roll(uv[:, 0], -1) * uv[:, 1]))
    tang = np.roll(uv, -2, axis=0) - np.roll(uv, 2, axis=0)
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-9)
    # Outward normal: (ty, -tx) for a counter-clockwise outline in (u, v) with v pointing down.
    sign = 1.0 if area2 > 0 else -1.0
    nrm = sign * np.column_stack([tang[:, 1], -tang[:, 0]])
    steps = np.arange(-5.0, 7.01, 0.5)
    pts = uv[:, None, :] + steps[None, :, None] * nrm[:, None, :]
    coords = [pts[..., 1] - 0.5, pts[..., 0] - 0.5]  # (row, col) of pixel centres
    sv = ndimage.map_coordinates(s, coords, order=1, mode="nearest")
    bv = ndimage.map_coordinates(b, coords, order=1, mode="nearest")
    shifts = np.arange(-3.0, 3.01, 0.1)
    total = []
    for sigma in EDGE_SIGMAS:
        a = ndtr((shifts[:, None] - steps[None, :]) / sigma)[None]  # (1, shifts, steps)
        xs = np.stack(
            np.broadcast_arrays(a, (1.0 - a) * bv[:, None, :],
                                (1.0 - a) * bv[:, None, :] * steps[None, None, :]),
            axis=-1,
        )  # (m, shifts, steps, 3)
        y = np.broadcast_to(sv[:, None, :], xs.shape[:3])
        gram = np.einsum("...ki,...kj->...ij", xs, xs) + 1e-9 * np.eye(3)
        coef = np.linalg.solve(gram, np.einsum("...ki,...k->...i", xs, y)[..., None])[..., 0]
        sse = np.sum((y - np.einsum("...ki,...i->...k", xs, coef)) ** 2, axis=2)
        k = np.argmin(sse, axis=1)
        total.append((float(np.sum(sse[np.arange(m), k])), sigma, k, sse[np.arange(m), k]))
    _, _, k, sse = min(total, key=lambda z: z[0])
    u0 = np.where((k > 0) & (k < len(shifts) - 1) & (sse < 4.0 * np.median(sse)),
                  shifts[k], np.nan)
    # A running median along the outline (seven points) smooths what noise moved alone.
    win = np.stack([np.roll(u0, j) for j in range(-3, 4)])
    ok = np.isfinite(win).sum(axis=0) >= 3
    med = np.zeros(m)
    if ok.any():
        med[ok] = np.nanmedian(win[:, ok], axis=0)
    return uv + med[:, None] * nrm


def _shifted(mask: NDArray[np.bool_], t: tuple[int, int]) -> NDArray[np.bool_]:
    """``mask`` moved by ``t = (rows, cols)`` (what leaves the image is dropped)."""
    out = np.zeros_like(mask)
    h, w = mask.shape
    dr, dc = t
    out[max(0, dr):h + min(0, dr), max(0, dc):w + min(0, dc)] = (
        mask[max(0, -dr):h + min(0, -dr), max(0, -dc):w + min(0, -dc)])
    return out


def _shadow_shift(dark: NDArray[np.bool_], fg: NDArray[np.bool_], most: int = 20
                  ) -> tuple[int, int]:
    """The shift ``(rows, cols)`` of ``fg`` whose part outside ``fg`` best matches ``dark``:
    dark pixels it covers minus table pixels it covers, over shifts up to ``most`` pixels (both
    correlations at once by FFT)."""
    h, w = fg.shape
    ph, pw = h + most, w + most
    f = np.fft.rfft2(fg.astype(float), s=(ph, pw))
    gain = np.where(fg, 0.0, np.where(dark, 1.0, -1.0))
    g = np.fft.rfft2(gain, s=(ph, pw))
    corr = np.fft.irfft2(g * np.conj(f), s=(ph, pw))  # corr[dr, dc] = sum gain(x) fg(x - d)
    best, arg = -np.inf, (0, 0)
    for dr in range(-most, most + 1):
        for dc in range(-most, most + 1):
            if dr == 0 and dc == 0:
                continue
            v = corr[dr % ph, dc % pw]
            if v > best:
                best, arg = v, (dr, dc)
    return arg


def _gradient(ns: NDArray[np.float64]) -> NDArray[np.float64]:
    g = np.zeros(ns.shape[:2])
    for k in range(3):
        g += ndimage.sobel(ns[:, :, k], axis=0) ** 2 + ndimage.sobel(ns[:, :, k], axis=1) ** 2
    return np.sqrt(g) / 8.0


def _split(
    ns: NDArray[np.float64], fg: NDArray[np.bool_], table: NDArray[np.bool_], min_area: float
) -> NDArray[np.int32]:
    """Label the foreground, one label per object (touching objects split by colour edges)."""
    grad = _gradient(ns)
    g_tab = grad[table & ~ndimage.binary_dilation(fg, iterations=3)]
    g_noise = float(np.median(g_tab)) if g_tab.size else 0.0
    edge_vals = grad[fg & ~ndimage.binary_erosion(fg)]
    g_edge = float(np.median(edge_vals)) if edge_vals.size else 1.0
    g_thr = max(4.0 * g_noise, 0.25 * g_edge)
    interior = ndimage.binary_erosion(fg & (grad < g_thr), iterations=1)
    seeds, k = ndimage.label(interior)
    if k == 0:
        return np.zeros(fg.shape, dtype=np.int32)
    sizes = ndimage.sum_labels(interior, seeds, index=np.arange(1, k + 1))
    keep = np.zeros(k + 1, dtype=np.int32)
    good = 1 + np.flatnonzero(sizes >= min_area / 3)
    keep[good] = np.arange(1, len(good) + 1)
    markers = keep[seeds]
    # Components of the foreground without a seed (thin objects) seed themselves.
    comp, kc = ndimage.label(fg)
    has = np.zeros(kc + 1, dtype=bool)
    has[np.unique(comp[markers > 0])] = True
    nxt = int(markers.max()) + 1
    for c in np.flatnonzero(~has[1:]) + 1:
        markers[comp == c] = nxt
        nxt += 1
    markers[~ndimage.binary_dilation(fg, iterations=2)] = -1
    cost = np.clip(grad / max(g_edge, 1e-9) * 1000.0, 0, 65535).astype(np.uint16)
    ws = ndimage.watershed_ift(cost, markers.astype(np.int32))
    labels = np.where(fg, np.maximum(ws, 0), 0).astype(np.int32)
    labels = _tidy(labels, fg)
    labels = _merge_same_colour(labels, ns, g_noise)
    labels = _split_necks(labels, min_area)
    return _split_colours(labels, ns, min_area)


def _tidy(labels: NDArray[np.int32], fg: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Cut thin spurs off every region (a watershed can flood along a neighbour's rim) and give
    the cut pixels to the region nearest through the foreground."""
    out = np.zeros_like(labels)
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        sl = tuple(slice(max(0, s.start - 3), s.stop + 3) for s in sl)
        mask = labels[sl] == i
        core = ndimage.binary_opening(mask, structure=_disk(2))
        lab, k = ndimage.label(core)
        if k == 0:
            continue
        if k > 1:
            sizes = ndimage.sum_labels(core, lab, index=np.arange(1, k + 1))
            core = lab == 1 + int(np.argmax(sizes))
        out[sl][core] = i
    # The cut pixels go to the region they are nearest to through the foreground (a thin tip
    # back to its own object, not to a neighbour across the table), the rest to the nearest.
    cross = ndimage.generate_binary_structure(2, 1)
    free = fg & (out == 0)
    if free.any():
        box = ndimage.find_objects(ndimage.binary_dilation(free, iterations=1).astype(np.int8))[0]
        sub, fsub = out[box], free[box]  # a view: grown in place
        for _ in range(200):
            grown = np.where(fsub & (sub == 0), ndimage.grey_dilation(sub, footprint=cross), 0)
            if not grown.any():
                break
            sub[grown > 0] = grown[grown > 0]
    missing = fg & (out == 0)
    if missing.any() and out.any():
        _, (ri, ci) = ndimage.distance_transform_edt(out == 0, return_indices=True)
        out[missing] = out[ri[missing], ci[missing]]
    _, dense = np.unique(out, return_inverse=True)  # no empty labels
    return dense.reshape(out.shape).astype(np.int32)


def _solidity(mask: NDArray[np.bool_]) -> float:
    pts = np.argwhere(mask & ~ndimage.binary_erosion(mask))
    if len(pts) < 3:
        return 1.0
    hull = shapely.convex_hull(shapely.multipoints(pts.astype(float)))
    return float(mask.sum()) / max(float(hull.buffer(0.5, quad_segs=2).area), 1.0)


def _mix_residual(c: NDArray[np.float64], own: NDArray[np.float64]) -> float:
    """How far colour ``c`` is from every mixture ``a own + b grey`` with ``a, b >= 0``."""
    from scipy.optimize import nnls

    _, r = nnls(np.column_stack([own, np.ones(3)]), np.asarray(c, dtype=float))
    return float(r)


def _merge_same_colour(
    labels: NDArray[np.int32], ns: NDArray[np.float64], g_noise: float
) -> NDArray[np.int32]:
    """Merge adjacent regions of one colour whose union is convex (one object cut in two)."""
    k = int(labels.max())
    if k < 2:
        return labels
    idx = np.arange(1, k + 1)
    med = np.stack([ndimage.mean(ns[:, :, c], labels, idx) for c in range(3)], axis=1)
    parent = list(range(k + 1))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    # Adjacent pairs: a label next to a different label (4-neighbourhood).
    pairs: set[tuple[int, int]] = set()
    for a, b in (
        (labels[:, :-1], labels[:, 1:]),
        (labels[:-1, :], labels[1:, :]),
    ):
        m = (a != b) & (a > 0) & (b > 0)
        for p, q in zip(a[m].tolist(), b[m].tolist(), strict=True):
            pairs.add((min(p, q), max(p, q)))
    tol = max(0.04, 12.0 * g_noise)
    area = np.bincount(labels.ravel(), minlength=k + 1)
    for p, q in sorted(pairs):
        # A small piece (a thin tip the seeds cut off) is judged by the part it belongs to: its
        # colour may be that part's mixed with the table's grey (it is mostly edge).
        big, little = (p, q) if area[p] >= area[q] else (q, p)
        small = area[little] < 0.15 * (area[p] + area[q])
        far = np.linalg.norm(med[p - 1] - med[q - 1]) > tol
        if far and not (small and _mix_residual(med[little - 1], med[big - 1]) <= tol):
            continue
        rp, rq = find(p), find(q)
        if rp == rq:
            continue
        mp, mq = labels == p, labels == q
        union = mp | mq
        sep = _solidity(mp), _solidity(mq)
        ref = _solidity(labels == big) if small else min(sep)
        if _solidity(union) >= ref - 0.02:
            parent[rq] = rp
    roots = np.array([find(i) for i in range(k + 1)])
    _, dense = np.unique(roots, return_inverse=True)
    return dense.astype(np.int32)[labels]


def _split_necks(labels: NDArray[np.int32], min_area: float) -> NDArray[np.int32]:
    """Split regions that are clearly not convex at their necks (same-colour touching objects)."""
    out = labels.copy()
    nxt = int(labels.max()) + 1
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        sl = tuple(slice(max(0, s.start - 2), s.stop + 2) for s in sl)
        mask = labels[sl] == i
        if mask.sum() < 2 * min_area or _solidity(mask) > 0.95:
            continue
        dist = ndimage.distance_transform_edt(mask)
        peak = float(dist.max())
        # Cores: the region where the distance to the edge is large falls apart at a neck.
        nm = 0
        for frac in (0.4, 0.55, 0.7):
            mk, nm = ndimage.label(dist > frac * peak)
            if nm >= 2:
                break
        if nm < 2:
            continue
        # Grow the cores back over the region, one pixel a step (geodesic nearest core).
        ws = mk.astype(np.int32)
        cross = ndimage.generate_binary_structure(2, 1)
        for _ in range(int(peak) + 2):
            free = mask & (ws == 0)
            if not free.any():
                break
            grown = ndimage.grey_dilation(ws, footprint=cross)
            ws = np.where(free, grown, ws)
        parts = [(ws == j) & mask for j in range(1, nm + 1)]
        if any(p.sum() < min_area for p in parts):
            continue
        if min(_solidity(p) for p in parts) < _solidity(mask) + 0.03:
            continue
        view = out[sl]
        for p in parts[1:]:
            view[p] = nxt
            nxt += 1
    _, dense = np.unique(out, return_inverse=True)
    return dense.reshape(out.shape).astype(np.int32)


#: Chromaticity distance (colour over its brightness, grey = (1, 1, 1)) between the two halves
#: of a region above which it is two touching objects of different colours.
CHROMA_SPLIT = 0.15


def _to_mix(c: NDArray[np.float64], m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance of chromaticities ``c`` from the segment between grey and ``m``."""
    grey = np.ones(3)
    d = m - grey
    t = np.clip((c - grey) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.asarray(np.linalg.norm(c - grey - t[:, None] * d[None, :], axis=1))


def _split_colours(
    labels: NDArray[np.int32], ns: NDArray[np.float64], min_area: float
) -> NDArray[np.int32]:
    """Split regions whose interior has two colours (touching objects whose common edge was too
    weak for the seeds): a 2-means on the chromaticity of the interior, kept when the two means
    are clearly apart and each half is large."""
    out = labels.copy()
    nxt = int(labels.max()) + 1
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        sl = tuple(slice(max(0, t.start - 2), t.stop + 2) for t in sl)
        mask = labels[sl] == i
        if mask.sum() < 2 * min_area:
            continue
        inner = ndimage.binary_erosion(mask, iterations=4)  # off the colour bleeding at edges
        col = ns[sl][inner]
        if len(col) < min_area:
            continue
        chroma = 3.0 * col / np.maximum(col.sum(axis=1, keepdims=True), 1e-6)
        centre = chroma.mean(axis=0)
        _, _, vt = np.linalg.svd(chroma - centre, full_matrices=False)
        side = (chroma - centre) @ vt[0] > 0
        for _ in range(10):
            if side.all() or not side.any():
                break
            m0, m1 = chroma[~side].mean(axis=0), chroma[side].mean(axis=0)
            new = np.linalg.norm(chroma - m1, axis=1) < np.linalg.norm(chroma - m0, axis=1)
            if np.array_equal(new, side):
                break
            side = new
        if side.all() or not side.any():
            continue
        m0, m1 = chroma[~side].mean(axis=0), chroma[side].mean(axis=0)
        small = min(side.sum(), (~side).sum())
        if np.linalg.norm(m1 - m0) < CHROMA_SPLIT or small < max(min_area / 2, 0.15 * len(side)):
            continue
        # A half of the table's grey is table (a pocket the hole filling closed), not an object.
        if min(np.linalg.norm(m0 - 1.0), np.linalg.norm(m1 - 1.0)) < CHROMA_SPLIT:
            continue
        # Every pixel of the region to the half whose colour, mixed with the table's grey (an
        # edge pixel), comes nearer; then each half is its largest piece.
        cm = ns[sl][mask]
        cc = 3.0 * cm / np.maximum(cm.sum(axis=1, keepdims=True), 1e-6)
        two = np.zeros(mask.shape, dtype=bool)
        two[mask] = _to_mix(cc, m1) < _to_mix(cc, m0)
        lab, n = ndimage.label(two)
        if n > 1:
            sizes = ndimage.sum_labels(two, lab, index=np.arange(1, n + 1))
            two = lab == 1 + int(np.argmax(sizes))
        one = mask & ~two
        lab, n = ndimage.label(one)
        if n > 1:
            sizes = ndimage.sum_labels(one, lab, index=np.arange(1, n + 1))
            two = mask & ~(lab == 1 + int(np.argmax(sizes)))
        if min(two.sum(), (mask & ~two).sum()) >= min_area:
            out[sl][two] = nxt
            nxt += 1
    if nxt == int(labels.max()) + 1:
        return out
    _, dense = np.unique(out, return_inverse=True)
    return dense.reshape(out.shape).astype(np.int32)


def _outline(cov: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Largest closed contour of ``cov`` at 1/2 in index coordinates ``(col, row)``."""
    import contourpy

    gen = contourpy.contour_generator(z=cov, line_type=contourpy.LineType.Separate)
    best, best_area = None, 0.0
    for line in gen.lines(0.5):
        pts = np.asarray(line, dtype=float)
        if len(pts) < 4:
            continue
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))
        if area > best_area:
            best, best_area = pts, area
    if best is None:
        return None
    if np.allclose(best[0], best[-1]):
        best = best[:-1]
    return best


def _regions(
    labels: NDArray[np.int32],
    score: NDArray[np.float64],
    ns: NDArray[np.float64],
    min_area: float,
    refine: Callable[[int, NDArray[np.float64]], NDArray[np.float64]] | None = None,
) -> list[Region]:
    h, w = labels.shape
    out: list[Region] = []
    pad = 3
    # Every pixel belongs to its nearest region: a neighbour's rim is never part of an outline.
    if labels.any():
        _, (ri, ci) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        territory = labels[ri, ci]
    else:
        territory = labels
    slices = ndimage.find_objects(labels)
    colours = _colours(labels, ns, slices)
    for i, sl in enumerate(slices, start=1):
        if sl is None:
            continue
        r0, r1 = max(0, sl[0].start - pad), min(h, sl[0].stop + pad)
        c0, c1 = max(0, sl[1].start - pad), min(w, sl[1].stop + pad)
        lab = labels[r0:r1, c0:c1]
        mine = lab == i
        area = float(mine.sum())
        if area < min_area:
            continue
        inner = ndimage.binary_erosion(mine, iterations=2)
        if inner.sum() < 5:
            inner = mine
        sc = score[r0:r1, c0:c1]
        level = float(np.median(sc[inner]))
        cov = np.clip(sc / max(level, 1e-9), 0.0, 1.0)
        others = (lab > 0) & ~mine
        cov = np.where(territory[r0:r1, c0:c1] == i, cov, 0.0)
        if others.any():
            cov = _shared_border(cov, i, lab, mine, others, ns[r0:r1, c0:c1], colours)
        cov = np.pad(cov, 1)
        line = _outline(cov)
        if line is None:
            continue
        uv = line + np.array([c0 - 1 + 0.5, r0 - 1 + 0.5])
        if refine is not None:
            uv = refine(i, uv)
        colour = colours[i]  # the interior's median (two pixels in), as _colours found it
        near = (uv[:, 0] < 1.0) | (uv[:, 1] < 1.0) | (uv[:, 0] > w - 1.0) | (uv[:, 1] > h - 1.0)
        touches_border = bool(near.mean() > 0.05)  # runs along the border: may be cut off
        out.append(
            Region(
                outline=uv,
                colour=colour,
                area=area,
                touches_other=bool((ndimage.binary_dilation(mine) & others).any()),
                touches_border=bool(touches_border),
            )
        )
    return out


#: Largest condition number of (own colour, neighbour's colour, grey) for which a pixel near a
#: shared border is unmixed; beyond it the watershed border is taken as the edge.
UNMIX_COND = 25.0


def _colours(
    labels: NDArray[np.int32], ns: NDArray[np.float64], slices: list[tuple[slice, slice] | None]
) -> dict[int, NDArray[np.float64]]:
    """Median normalised colour of each region's interior (two pixels in from its edge)."""
    out: dict[int, NDArray[np.float64]] = {}
    for i, sl in enumerate(slices, start=1):
        if sl is None:
            continue
        mine = labels[sl] == i
        inner = ndimage.binary_erosion(mine, iterations=2)
        if inner.sum() < 5:
            inner = mine
        out[i] = np.median(ns[sl][inner], axis=0)
    return out


def _shared_border(
    cov: NDArray[np.float64],
    i: int,
    lab: NDArray[np.int32],
    mine: NDArray[np.bool_],
    others: NDArray[np.bool_],
    ns: NDArray[np.float64],
    colours: dict[int, NDArray[np.float64]],
) -> NDArray[np.float64]:
    """Region ``i``'s coverage near its neighbours: each pixel there is unmixed into this
    region's colour, the nearest neighbour's and the (shadowed) table's grey, so a narrow gap or
    a blurred contact is measured, not assumed. Where those colours cannot be told apart, the
    watershed border is the edge (coverage 1 up to it)."""
    d_oth, (ri, ci) = ndimage.distance_transform_edt(~others, return_indices=True)
    d_mine = ndimage.distance_transform_edt(~mine)
    band = (d_oth <= 3.0) & (d_mine <= 3.0)
    nearest = lab[ri, ci]
    out = cov.copy()
    contact = mine & ndimage.binary_dilation(others, iterations=1)
    own = colours.get(i)
    for j in np.unique(nearest[band]).tolist():
        sel = band & (nearest == j)
        other = colours.get(int(j))
        if own is not None and other is not None:
            m = np.column_stack([own, other, np.ones(3)])
            if np.linalg.cond(m) < UNMIX_COND:
                alpha = np.linalg.solve(m, ns[sel].T)[0]
                out[sel] = np.clip(alpha, 0.0, 1.0)
                continue
        out[sel & contact] = 1.0
    return out


def region_moments(pts: NDArray[np.float64]) -> tuple[float, float, float, NDArray[np.float64]]:
    """Area, centroid ``(cx, cy)`` and central second-moment matrix (per unit area) of a polygon."""
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * float(cr.sum())
    if abs(a) < 1e-12:
        return 0.0, float(x.mean()), float(y.mean()), np.eye(2)
    cx = float(((x + xn) * cr).sum()) / (6 * a)
    cy = float(((y + yn) * cr).sum()) / (6 * a)
    sxx = float(((x * x + x * xn + xn * xn) * cr).sum()) / (12 * a)
    syy = float(((y * y + y * yn + yn * yn) * cr).sum()) / (12 * a)
    sxy = float(((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cr).sum()) / (24 * a)
    cov = np.array([[sxx - cx * cx, sxy - cx * cy], [sxy - cx * cy, syy - cy * cy]])
    return abs(a), cx, cy, cov


def principal_angle(cov: NDArray[np.float64]) -> float:
    """Direction (radians, in (-pi/2, pi/2]) of the major axis of a second-moment matrix."""
    ang = 0.5 * math.atan2(2 * cov[0, 1], cov[0, 0] - cov[1, 1])
    return ang if ang > -math.pi / 2 else ang + math.pi
