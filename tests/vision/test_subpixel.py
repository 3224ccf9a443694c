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
    expected_match_score,
    extract_template,
    image_noise,
    match_template,
    normalise_template,
    round_marker,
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


# --- round markers -----------------------------------------------------------------------------


def _scene(kind: str, centre, radius_px: float, *, rng, limb_half_px: float = 16.0, limb_angle_deg: float = 20.0):
    """A marker of ``kind`` centred at ``centre`` on a limb band through it, over striped ground, in [0, 1].

    Returns the image (blurred by 0.8 px, noise of 0.01) and the distance, px, from the centre to
    the nearer limb edge (the extent of what is round about the marker).
    """
    shape = (120, 120)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    a = math.radians(limb_angle_deg)
    across = -(xx - centre[0]) * math.sin(a) + (yy - centre[1]) * math.cos(a)
    img = 0.25 + 0.15 * (np.sin(xx / 3.0) > 0)  # striped ground
    limb = np.clip(limb_half_px - np.abs(across) + 0.5, 0, 1)
    img = img * (1 - limb) + 0.45 * limb
    disk = _disk_coverage(shape, centre, radius_px)
    if kind == "disc":
        img = img * (1 - disk) + 0.92 * disk
    elif kind == "dark":
        cloth = 0.85 + 0.08 * np.sin(xx / 1.7) * np.cos(yy / 2.3)  # a light, textured kit under a dark disk
        img = img * (1 - limb) + cloth * limb
        img = img * (1 - disk) + 0.12 * disk
    elif kind == "ring":  # bright inner disk, dark ring, on a limb of nearly the ring's grey
        inner = _disk_coverage(shape, centre, 0.5 * radius_px)
        img = img * (1 - disk) + 0.3 * disk
        img = img * (1 - inner) + 0.9 * inner
    elif kind == "retro":  # a saturated dot and its bloom
        bloom = 0.3 * np.exp(-((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) / (2 * (1.2 * radius_px + 0.8) ** 2))
        img = np.minimum(img + bloom, 1.0)
        img = img * (1 - disk) + 1.0 * disk
    img = ndimage.gaussian_filter(img, 0.8) + rng.normal(0.0, 0.01, shape)
    return img.astype(np.float32), limb_half_px


@pytest.mark.parametrize("jpeg", [False, True])
@pytest.mark.parametrize("kind, radius_px", [("disc", 10.0), ("disc", 6.0), ("dark", 9.0), ("ring", 10.0),
                                             ("retro", 3.0)])
def test_round_marker_radius_and_extent_across_looks(kind, radius_px, jpeg):
    import cv2

    rng = np.random.default_rng(7)
    centre = (60.3, 59.6)
    img, limb_edge_px = _scene(kind, centre, radius_px, rng=rng)
    if jpeg:  # quality 40: blocks and ringing, as in compressed footage
        ok, buf = cv2.imencode(".jpg", np.clip(img * 255, 0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 40])
        img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE).astype(np.float32) / 255
    radius, extent = round_marker(img, centre, max_radius_px=24)
    if kind == "dark":
        # a dark disk on a light kit whose edge against the ground is 3 px beyond the marker's: the
        # quarter-turn test reaches past the limb's edge and takes it for the marker's (a known
        # limitation); what matters to the tracker is that the radius is never short of the marker's,
        # so that its template is never cut into the marker (within the 0.5 px bins and the 0.8 px blur)
        assert radius >= radius_px - 1.3
        return
    # the edge: within the 0.5 px bins plus the 0.8 px blur of the true radius (a retro dot's bloom
    # has no edge of its own: its dot's edge or the bloom's steep start, within 2.5 dot radii)
    if kind == "retro":
        assert radius_px - 1.0 <= radius <= 2.5 * radius_px
    else:
        assert abs(radius - radius_px) <= 1.3
    # what is round reaches past the edge and stops at the limb's edge, within a pixel and the blur
    assert radius <= extent <= limb_edge_px + 2.0


@pytest.mark.parametrize("what", ["texture", "edge", "corner", "flat"])
def test_round_marker_is_nan_off_markers(what):
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:100, 0:100].astype(float)
    img = {
        "texture": ndimage.gaussian_filter(rng.random((100, 100)), 2.0),
        "edge": (xx + 0.3 * yy > 65).astype(float),
        "corner": ((xx > 50) & (yy > 50)).astype(float),
        "flat": np.full((100, 100), 0.5),
    }[what] + rng.normal(0, 0.005, (100, 100))
    assert np.isnan(round_marker(img.astype(np.float32), (50.0, 50.0), max_radius_px=24)).all()


@pytest.mark.parametrize("kwargs, match", [
    ({"max_radius_px": 2}, "max_radius_px: expected an integer >= 3, got 2"),
    ({"max_radius_px": 10.0}, "max_radius_px: expected an integer >= 3, got 10.0"),
    ({"max_radius_px": 10, "step_px": 0.0}, r"step_px: expected a number in \(0, 1\], got 0.0"),
    ({"max_radius_px": 10, "step_px": True}, r"step_px: expected a number in \(0, 1\], got True"),
])
def test_round_marker_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        round_marker(np.zeros((40, 40), np.float32), (20.0, 20.0), **kwargs)


# --- image noise and the score a true match can reach -------------------------------------------


@pytest.mark.parametrize("picture", ["flat", "ramp", "edges", "texture"])
@pytest.mark.parametrize("noise", [0.005, 0.02, 0.05])
def test_image_noise_reads_the_noise_not_the_picture(picture, noise):
    rng = np.random.default_rng(11)
    yy, xx = np.mgrid[0:256, 0:256].astype(float)
    base = {
        "flat": np.full((256, 256), 0.4),
        "ramp": 0.2 + 0.002 * xx + 0.001 * yy,
        "edges": 0.3 + 0.4 * ((xx // 32 + yy // 32) % 2),  # a checkerboard of 32 px squares
        "texture": 0.4 + 0.2 * ndimage.gaussian_filter(rng.normal(0, 1, (256, 256)), 3.0),
    }[picture]
    est = image_noise(base + rng.normal(0.0, noise, base.shape))
    # 65,000 pixels: the median's scatter is about 1 %; edges and texture add at most a few %
    assert_allclose(est, noise, rtol=0.1)


def test_expected_match_score_falls_with_noise_and_size():
    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:80, 0:80]
    marker = np.clip(8.5 - np.hypot(xx - 40, yy - 40), 0, 1).astype(np.float32)
    blob = np.exp(-((xx - 40) ** 2 + (yy - 40) ** 2) / (2 * 0.8**2)).astype(np.float32)
    clean = expected_match_score(marker, (40, 40), half_px=10, noise=0.0)
    tiny = expected_match_score(blob, (40, 40), half_px=3, noise=0.0)
    assert clean > 0.95 > tiny > 0.8  # a 17 px disk barely cares about the sub-pixel phase; a 2 px blob does
    # what a true match of it scores, over many noisy copies, against the expectation
    for img, half in ((marker, 10), (blob, 3)):
        noisy = img + rng.normal(0, 0.1, img.shape).astype(np.float32)
        want = expected_match_score(noisy, (40, 40), half_px=half, noise=0.1)
        t = normalise_template(extract_template(noisy, (40, 40), half_px=half))
        got = []
        for _ in range(50):
            other = img + rng.normal(0, 0.1, img.shape).astype(np.float32)
            dx, dy = rng.uniform(-0.5, 0.5, 2)  # the integer peak is up to half a pixel off
            got.append(float(np.mean(t * normalise_template(extract_template(other, (40 + dx, 40 + dy), half_px=half)))))
        # a lower bound by design (the worst phase, half a pixel on one axis): true matches score at
        # or above it (measured: the median 0.03 above for the disk, 0.13 for the blob), and most of them
        assert want - 0.02 <= np.median(got) <= want + 0.2
        assert np.mean(np.array(got) >= want - 0.05) >= 0.9


@pytest.mark.parametrize("call, match", [
    (lambda: image_noise(np.zeros((2, 5))), "image: expected at least 3x3 pixels, got 5x2"),
    (lambda: expected_match_score(np.zeros((9, 9)), (4, 4), half_px=2, noise=-1.0),
     "noise: expected a standard deviation >= 0, got -1.0"),
    (lambda: expected_match_score(np.zeros((9, 9)), (4, 4), half_px=2, noise=True),
     "noise: expected a standard deviation >= 0, got True"),
])
def test_noise_and_expected_score_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
