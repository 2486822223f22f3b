"""Parts of the segmentation: the shadow model behind dark-object outlines, the tidy step."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from rearrange.perceive.segment import _Caster, _halved, _shadow_model


def _discs(h: int = 120, w: int = 160) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    occ = ((yy - 50) ** 2 + (xx - 60) ** 2 < 20**2) | ((yy - 80) ** 2 + (xx - 120) ** 2 < 14**2)
    return occ.astype(float)


@pytest.mark.parametrize(
    ("t", "sigma"), [((0.0, 0.0), 1.0), ((-3.0, 5.5), 2.0), ((4.25, -7.5), 3.5)]
)
def test_fft_cast_matches_shift_then_blur(t: tuple[float, float], sigma: float) -> None:
    occ = _discs()
    ref = ndimage.gaussian_filter(ndimage.shift(occ, t, order=1), sigma, truncate=6.0)
    got = _Caster(occ)(t, sigma)
    # Linear interpolation (the reference) and the FFT's exact shift differ by a little at
    # fractional shifts; nothing wraps round the padded transform.
    assert np.max(np.abs(got - ref)) < 0.03
    assert abs(got.sum() - ref.sum()) < 1e-6 * occ.size + 0.5


def test_halved_is_the_mean_of_blocks() -> None:
    a = np.arange(35, dtype=float).reshape(5, 7)
    h = _halved(a)
    assert h.shape == (2, 3)
    assert h[1, 2] == pytest.approx(np.mean(a[2:4, 4:6]))


def test_shadow_model_recovers_a_drawn_shadow() -> None:
    # A table darkened by k * (occupancy moved by t, blurred): the fit finds t, sigma and k from
    # a correlation shift that is short by half, as the correlation's often is.
    occ = _discs(200, 240) > 0.5
    t_true, sigma_true, k_true = (-4.0, -9.0), 4.0, 0.35
    s = 1.0 - k_true * _Caster(occ.astype(float))(t_true, sigma_true)
    s[occ] = 0.3
    rng = np.random.default_rng(0)
    s += rng.normal(0.0, 0.005, size=s.shape)
    t, sigma, k, _ = _shadow_model(s, occ, (-2, -5), np.ones_like(occ))
    assert abs(t[0] - t_true[0]) <= 0.5 and abs(t[1] - t_true[1]) <= 0.5
    assert abs(sigma - sigma_true) < 0.6
    assert abs(k - k_true) < 0.04


def test_tidy_gives_a_thin_tip_back_to_its_own_object() -> None:
    # Object 1: a square with a spike two pixels wide pointing at object 2 across three pixels
    # of table. The tidy step's opening cuts the spike off; it must go back to object 1 (through
    # the foreground), not to object 2 (nearer across the table).
    from rearrange.perceive.segment import _tidy

    labels = np.zeros((60, 90), dtype=np.int32)
    labels[20:40, 5:25] = 1
    labels[29:31, 25:60] = 1  # the spike
    labels[15:45, 63:85] = 2
    fg = labels > 0
    out = _tidy(labels, fg)
    assert (out[29:31, 25:60] == out[30, 10]).all()
    assert out[30, 10] != out[30, 70]
    assert ((out > 0) == fg).all()
