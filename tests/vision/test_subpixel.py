"""Tests of vision.subpixel and vision.motion: sub-pixel NCC peaks, matching, uncertainty, prediction.

Truth is by construction: patterns pasted at known sub-pixel offsets (an
analytic Gaussian, a spline-shifted texture, a disk with area antialiasing).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import ndimage

from vision.motion import predict_position
from vision.subpixel import (
    blob_scale,
    extract_template,
    match_template,
    normalise_template,
    subpixel_peak,
)


def _disk_coverage(shape, xy, radius_px):
    """Area antialiased disk: fraction of each pixel covered (linear edge approximation)."""
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    return np.clip(radius_px - np.hypot(xx - xy[0], yy - xy[1]) + 0.5, 0.0, 1.0)


# --- sub-pixel peak and matching -------------------------------------------------------------


def test_subpixel_peak_is_exact_on_a_quadratic():
    v, u = np.mgrid[0:7, 0:9].astype(float)
    surface = 1.0 - 0.3 * (u - 4.2) ** 2 - 0.1 * (u - 4.2) * (v - 2.7) - 0.2 * (v - 2.7) ** 2
    u_px, v_px, hess = subpixel_peak(surface)
    # a quadratic is fitted exactly: only rounding error remains
    assert_allclose([u_px, v_px], [4.2, 2.7], atol=1e-9)
    assert_allclose(hess, [[-0.6, -0.1], [-0.1, -0.4]], atol=1e-9)


def test_subpixel_peak_on_the_border_is_none():
    scores = np.zeros((5, 5))
    scores[0, 2] = 1.0
    assert subpixel_peak(scores) is None
    with pytest.raises(ValueError, match=r"scores: expected a non-empty 2-D array"):
        subpixel_peak(np.zeros(3))


def test_extract_template_centre_convention():
    img = np.arange(100, dtype=np.float32).reshape(10, 10)  # value = 10 * row + col
    tpl = extract_template(img, (3.25, 6.5), half_px=2)
    assert tpl.shape == (5, 5)
    # the centre element is the bilinear value at x=3.25 (col), y=6.5 (row)
    assert_allclose(tpl[2, 2], 10 * 6.5 + 3.25, rtol=1e-6)
    with pytest.raises(ValueError, match=r"xy_px: expected a point inside the 10x10 px image, got \(10, 2\)"):
        extract_template(img, (10.0, 2.0), half_px=2)
    with pytest.raises(ValueError, match=r"half_px: expected an integer >= 1"):
        extract_template(img, (3, 3), half_px=0)


def _gaussian(shape, xy, sigma_px=2.5):
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    return np.exp(-((xx - xy[0]) ** 2 + (yy - xy[1]) ** 2) / (2 * sigma_px**2))


def _texture_shifted(shape, xy):
    """A smooth random texture, shifted by a spline so that its origin pattern sits at ``xy``."""
    base = ndimage.gaussian_filter(np.random.default_rng(7).standard_normal(shape), 2.0)
    return ndimage.shift(base, (xy[1] - shape[0] // 2, xy[0] - shape[1] // 2), order=3, mode="nearest")


OFFSETS_PX = [(dx, dy) for dx in np.linspace(-0.5, 0.5, 11) for dy in (-0.4, 0.0, 0.25)]


@pytest.mark.parametrize(
    "render, max_err_px, rms_err_px",
    [
        # measured: max 0.007, RMS 0.002 px
        (lambda shape, xy: _gaussian(shape, xy), 0.02, 0.01),
        # measured: max 0.033, RMS 0.011 px (the disk's sharp edge makes the NCC peak less quadratic)
        (lambda shape, xy: _disk_coverage(shape, xy, 4.0), 0.06, 0.03),
        # measured: max 0.022, RMS 0.012 px (spline-shifted smooth texture)
        (_texture_shifted, 0.03, 0.015),
    ],
    ids=["gaussian-blob", "antialiased-disk", "shifted-texture"],
)
def test_subpixel_bias_table(render, max_err_px, rms_err_px):
    """Noise-free sub-pixel offsets recovered by matching the integer-centred template."""
    shape, c = (61, 61), (30.0, 30.0)
    tpl = extract_template(render(shape, c).astype(np.float32), c, half_px=8)
    errors = []
    for dx, dy in OFFSETS_PX:
        img = render(shape, (c[0] + dx, c[1] + dy)).astype(np.float32)
        m = match_template(img, tpl, centre_xy_px=c, search_radius_px=4)
        assert m.found
        errors.append(np.subtract(m.xy_px, (c[0] + dx, c[1] + dy)))
    errors = np.asarray(errors)
    assert np.abs(errors).max() < max_err_px
    assert np.sqrt(np.mean(errors**2)) < rms_err_px


def test_match_template_failures():
    img = _gaussian((40, 40), (20, 20)).astype(np.float32)
    tpl = extract_template(img, (20, 20), half_px=5)
    assert match_template(img, tpl, centre_xy_px=(80, 20), search_radius_px=3).failure == "window outside image"
    # the target is 8 px away, outside a 3 px search: the best score is on the window edge
    m = match_template(img, tpl, centre_xy_px=(28, 20), search_radius_px=3)
    assert m.failure == "peak on window edge" and not m.found and math.isnan(m.xy_px[0])
    flat = np.zeros((11, 11), np.float32)
    assert match_template(img, flat, centre_xy_px=(20, 20), search_radius_px=3).failure == "flat template"
    with pytest.raises(ValueError, match=r"template: expected odd height and width"):
        match_template(img, np.ones((4, 5), np.float32), centre_xy_px=(20, 20), search_radius_px=3)
    with pytest.raises(ValueError, match=r"search_radius_px: expected an integer >= 1, got 0"):
        match_template(img, tpl, centre_xy_px=(20, 20), search_radius_px=0)
    with pytest.raises(ValueError, match=r"centre_xy_px: expected a finite \(x, y\) point"):
        match_template(img, tpl, centre_xy_px=(np.nan, 20), search_radius_px=3)
    with pytest.raises(TypeError, match=r"image: expected a float image, got dtype uint8"):
        match_template(img.astype(np.uint8), tpl, centre_xy_px=(20, 20), search_radius_px=3)


def test_flat_windows_score_zero():
    # On a noise-free flat region NCC is undefined; such windows must not win.
    img = np.zeros((40, 40), np.float32)
    img[18:23, 18:23] = 1.0
    tpl = extract_template(img, (20, 20), half_px=4)
    far = match_template(img, tpl, centre_xy_px=(8, 8), search_radius_px=3)
    assert far.score == 0.0


@pytest.mark.parametrize(
    "kind, noise",
    [("disk", 0.05), ("disk", 0.2), ("texture", 0.02), ("texture", 0.1)],
)
def test_sigma_tracks_the_real_scatter(kind, noise):
    """sigma_px (the curvature model) against the measured scatter of noisy matches.

    Measured median sigma / RMS error per axis: disk 1.7 (0.05) and 1.1 (0.2),
    texture 1.06 (0.02) and 0.86 (0.1); at low noise the 0.02 px floor dominates.
    """
    rng = np.random.default_rng(11)
    c = (30.0, 30.0)
    if kind == "disk":
        clean = _disk_coverage((61, 61), c, 4.0)
    else:
        tex = _texture_shifted((61, 61), c)
        clean = 0.5 + 0.1 * tex / tex.std()
    tpl = extract_template(clean.astype(np.float32), c, half_px=8)
    sig, err = [], []
    for _ in range(60):
        img = (clean + noise * rng.standard_normal(clean.shape)).astype(np.float32)
        m = match_template(img, tpl, centre_xy_px=c, search_radius_px=3)
        sig.append(m.sigma_px)
        err.append(np.subtract(m.xy_px, c))
    ratio = np.median(sig) / np.sqrt(np.mean(np.square(err)))
    # an uncalibrated first-order model: within a factor 2.5 of the scatter
    # (60 trials estimate the RMS to about +-10 %)
    assert 1 / 2.5 < ratio < 2.5


def test_normalise_template():
    t = normalise_template(np.array([[2.0, 4.0], [6.0, 8.0]]))
    assert_allclose([t.mean(), t.std()], [0.0, 1.0], atol=1e-6)
    assert not normalise_template(np.ones((3, 3))).any()


def test_predict_position_models():
    # constant acceleration from three consecutive samples: exact on a parabola
    samples = [(t, (2.0 * t + 0.5 * t * t, 10.0 - t)) for t in range(3)]
    p = predict_position(samples, 3)
    assert p.order == 2 and p.has_velocity
    assert_allclose(p.xy_px, (2.0 * 3 + 4.5, 7.0), atol=1e-12)
    # too far ahead for the acceleration: constant velocity at the last sample
    assert predict_position(samples, 9).order == 1
    # a gap: constant velocity over it, unless it is longer than max_velocity_gap
    gapped = [(0, (0.0, 0.0)), (3, (6.0, 3.0))]
    assert_allclose(predict_position(gapped, 4, max_velocity_gap=3).xy_px, (8.0, 4.0))
    assert predict_position(gapped, 4).order == 0  # the default gap is 2 frames
    # backwards in time, and no velocity from one sample
    assert_allclose(predict_position([(5, (10.0, 0.0)), (4, (12.0, 1.0))], 3).xy_px, (14.0, 2.0))
    one = predict_position([(2, (1.0, 1.0))], 3)
    assert not one.has_velocity and math.isnan(one.speed_px) and one.xy_px == (1.0, 1.0)
    with pytest.raises(ValueError, match=r"samples: expected at least one"):
        predict_position([], 1)
    with pytest.raises(ValueError, match=r"t: expected a frame other than the last sample's \(2\)"):
        predict_position([(2, (1.0, 1.0))], 2)


def test_blob_scale():
    # a Gaussian blob's own sigma; a disk's radius / sqrt(2) (to the scale grid)
    yy, xx = np.mgrid[0:90, 0:90]
    for sigma in (1.5, 3.0, 6.0):
        assert blob_scale(np.exp(-((xx - 45) ** 2 + (yy - 44) ** 2) / (2 * sigma**2)), (45, 44)) == sigma
    assert blob_scale(_disk_coverage((90, 90), (45.3, 44.6), 8.5), (45, 45)) == 6.0
