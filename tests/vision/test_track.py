"""Tests of vision.subpixel and vision.track: sub-pixel NCC matching and the template tracker.

Truth is by construction: markers are rendered analytically at known sub-pixel
positions (a disk with area antialiasing over a smooth texture, plus noise).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy import ndimage

from calib.provenance import Status
from vision.frames import ArrayFrames
from vision.subpixel import extract_template, match_template, normalise_template, subpixel_peak
from vision.track import TrackerSettings, TrackResult, track_camera

SIZE = (160, 120)  # (width, height) px


def _background(rng, size=SIZE, *, amp=0.05, sigma_px=1.5):
    """Smooth static texture around grey 0.4 with standard deviation ``amp``."""
    w, h = size
    tex = ndimage.gaussian_filter(rng.standard_normal((h, w)), sigma_px)
    return 0.4 + amp * tex / tex.std()


def _disk_coverage(shape, xy, radius_px):
    """Area antialiased disk: fraction of each pixel covered (linear edge approximation)."""
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    return np.clip(radius_px - np.hypot(xx - xy[0], yy - xy[1]) + 0.5, 0.0, 1.0)


def _render(truth, *, seed=0, radius_px=5.0, noise=0.02, occluded=(), size=SIZE):
    """Frames (T, H, W) of a bright disk at ``truth[t]`` over a textured background.

    ``truth`` is (T, K, 2) or (T, 2); frames in ``occluded`` get a flat grey
    square (plus noise) over every marker.
    """
    rng = np.random.default_rng(seed)
    truth = np.asarray(truth, dtype=float).reshape(len(truth), -1, 2)
    bg = _background(rng, size)
    frames = []
    for t, points in enumerate(truth):
        img = bg.copy()
        for xy in points:
            c = _disk_coverage(bg.shape, xy, radius_px)
            img = img * (1 - c) + 0.9 * c
            if t in occluded:
                x, y = np.round(xy).astype(int)
                img[y - 12 : y + 13, x - 12 : x + 13] = 0.4
        frames.append(img + noise * rng.standard_normal(img.shape))
    return np.asarray(frames, dtype=np.float32)


def _curve(n_frames, x0=30.0, y0=40.0):
    """Smooth sub-pixel trajectory (T, 2) px: ~2 px/frame with acceleration."""
    t = np.arange(n_frames, dtype=float)
    return np.stack([x0 + 1.7 * t + 3.0 * np.sin(0.2 * t), y0 + 0.6 * t + 0.005 * t**2], axis=1)


def _rms_px(result_xy, truth):
    """Per-axis RMS error over the finite samples."""
    err = np.asarray(result_xy) - truth
    return float(np.sqrt(np.nanmean(err**2)))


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


# --- TrackerSettings -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(template_half_px=0), r"template_half_px: expected an integer >= 1, got 0"),
        (dict(template_half_px=2.5), r"template_half_px: expected an integer >= 1, got 2\.5"),
        (dict(search_radius_px=True), r"search_radius_px: expected an integer >= 1, got True"),
        (dict(min_score=1.5), r"min_score: expected a number in \[-1, 1\], got 1\.5"),
        (dict(lost_score=0.7), r"lost_score: expected a value below min_score=0\.6, got 0\.7"),
        (dict(max_jump_px=0.0), r"max_jump_px: expected a number in \(0, inf\], got 0\.0"),
        (dict(reference_weight=-0.1), r"reference_weight: expected a number in \[0, 1\]"),
        (dict(update_rate=math.nan), r"update_rate: expected a number in \[0, 1\], got nan"),
        (dict(predict_velocity=1), r"predict_velocity: expected True or False, got 1"),
        (dict(max_predicted_frames=-1), r"max_predicted_frames: expected an integer >= 0"),
        (dict(reacquire_radius_px=10), r"reacquire_radius_px: expected >= search_radius_px=20, got 10"),
        (dict(reacquire_score=0.5), r"reacquire_score: expected >= min_score=0\.6, got 0\.5"),
        (dict(min_contrast_ratio=2.0), r"min_contrast_ratio: expected a number in \[0, 1\]"),
        (dict(seed_sigma_px="0.5"), r"seed_sigma_px: expected a number in \(0, inf\], got '0\.5'"),
    ],
)
def test_settings_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TrackerSettings(**kwargs)


def test_settings_are_frozen():
    with pytest.raises(AttributeError):
        TrackerSettings().min_score = 0.1


# --- tracking --------------------------------------------------------------------------------


def test_tracks_a_moving_disk_to_sub_pixel_accuracy():
    truth = _curve(60)
    frames = _render(truth, seed=1)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert isinstance(res, TrackResult) and res.n_frames == 60 and res.n_landmarks == 1
    assert res.xy_px.shape == (60, 1, 2) and res.status.dtype == np.int8
    assert res.status[0, 0] == Status.SEEDED
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    # measured 0.084 px per axis, max 0.23 px (noise 0.02, texture std 0.05); target < 0.2 px
    assert _rms_px(res.xy_px[:, 0], truth) < 0.2
    assert np.all(res.score[1:, 0] > 0.8)
    # sigma_px is the uncalibrated curvature model: same order as the real error
    assert 0.01 < np.median(res.sigma_px[1:, 0]) < 0.3
    assert res.sigma_px[0, 0] == TrackerSettings().seed_sigma_px and res.score[0, 0] == 1.0


def test_inputs_are_not_mutated():
    truth = _curve(10)
    frames = _render(truth, seed=2)
    before = frames.copy()
    seeds = {0: [(0, *truth[0])]}
    track_camera(frames, seeds, n_landmarks=1)
    assert_array_equal(frames, before)
    assert seeds == {0: [(0, *truth[0])]}


def test_occluded_landmark_goes_lost_and_is_reacquired():
    truth = _curve(50)
    covered = range(20, 26)
    frames = _render(truth, seed=3, occluded=covered)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    st = res.status[:, 0]
    assert_array_equal(st[covered], Status.LOST)
    assert np.all(np.isnan(res.xy_px[covered, 0]))  # never holds the last position
    assert np.all(np.isnan(res.sigma_px[covered, 0]))
    assert_array_equal(st[1:20], Status.TRACKED)
    # re-acquired on the first uncovered frame and tracked to the end
    assert_array_equal(st[26:], Status.TRACKED)
    # same accuracy as before the occlusion (0.2 px per axis)
    assert _rms_px(res.xy_px[26:, 0], truth[26:]) < 0.2


def test_lost_for_good_after_reacquire_frames():
    truth = _curve(40)
    frames = _render(truth, seed=4, occluded=range(10, 40))
    s = TrackerSettings(reacquire_frames=3)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1, settings=s)
    assert_array_equal(res.status[10:, 0], Status.LOST)
    # the search stops after reacquire_frames: no score is computed any more
    assert np.isfinite(res.score[11:14, 0]).all() and np.isnan(res.score[14:, 0]).all()


def test_backward_tracking_from_a_seed_in_the_middle():
    truth = _curve(60)
    frames = _render(truth, seed=5)
    res = track_camera(frames, {0: [(30, *truth[30])]}, n_landmarks=1)
    st = res.status[:, 0]
    assert st[30] == Status.SEEDED
    assert_array_equal(st[:30], Status.TRACKED)
    assert_array_equal(st[31:], Status.TRACKED)
    assert _rms_px(res.xy_px[:30, 0], truth[:30]) < 0.2  # backward pass, same accuracy
    assert _rms_px(res.xy_px[31:, 0], truth[31:]) < 0.2


def test_several_landmarks_seeds_reanchor_and_unseeded_stay_missing():
    truth = np.stack([_curve(40, 30, 30), _curve(40, 40, 60)], axis=1)  # (T, 2, 2)
    frames = _render(truth, seed=6)
    # landmark 1 is first seeded at frame 25: tracked backwards from there
    # landmark 0 is re-seeded at frame 20 with a click 0.3 px off the truth
    click = truth[20, 0] + (0.3, 0.0)
    seeds = {0: [(0, *truth[0, 0]), (20, *click)], 1: [(25, *truth[25, 1])], 2: []}
    res = track_camera(frames, seeds, n_landmarks=3)
    assert res.status[20, 0] == Status.SEEDED
    assert_allclose(res.xy_px[20, 0], click, rtol=0, atol=0)  # the seed is stored as clicked
    assert res.status[25, 1] == Status.SEEDED
    tracked = np.ones(40, bool)
    tracked[[0, 20]] = False
    assert_array_equal(res.status[tracked, 0], Status.TRACKED)
    assert_array_equal(res.status[np.arange(40) != 25, 1], Status.TRACKED)
    assert_array_equal(res.status[:, 2], Status.MISSING)
    assert np.isnan(res.xy_px[:, 2]).all() and np.isnan(res.score[:, 2]).all()
    # accuracy for both; after the biased seed the track stays within the click offset
    assert _rms_px(res.xy_px[:, 1], truth[:, 1]) < 0.2
    assert _rms_px(res.xy_px[:20, 0], truth[:20, 0]) < 0.2
    assert _rms_px(res.xy_px[21:, 0], truth[21:, 0]) < 0.4


def test_doubtful_matches_are_predicted_then_lost():
    # Straight constant-velocity motion: the prediction is the truth. Requiring
    # an unreachable score makes every match doubtful.
    t = np.arange(20, dtype=float)
    truth = np.stack([30 + 1.5 * t, 40 + 0.5 * t], axis=1)
    frames = _render(truth, seed=8)
    s = TrackerSettings(min_score=0.999, lost_score=0.3, reacquire_score=0.999, max_predicted_frames=4)
    seeds = {0: [(0, *truth[0]), (1, *truth[1])]}
    res = track_camera(frames, seeds, n_landmarks=1, settings=s)
    st = res.status[:, 0]
    assert_array_equal(st[2:6], Status.PREDICTED)
    # the sample is the constant-velocity prediction from the two seeds: exact here
    assert_allclose(res.xy_px[2:6, 0], truth[2:6], atol=1e-9)
    assert np.all(res.sigma_px[2:6, 0] > 0)
    # the fifth doubtful frame in a row is a loss; re-acquisition needs min_score: never
    assert_array_equal(st[6:], Status.LOST)


def test_fast_motion_right_after_a_seed():
    # 17 px/frame: beyond max_jump_px from the seed (no velocity yet) but in the window
    t = np.arange(6, dtype=float)
    truth = np.stack([25 + 17.0 * t, 50 + 2.0 * t], axis=1)
    frames = _render(truth, seed=14)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[:, 0], truth) < 0.2


def test_implausible_jump_is_lost():
    # the marker moves steadily, then teleports 18 px sideways (inside the
    # search window, beyond max_jump_px) and stays there
    t = np.arange(16, dtype=float)
    truth = np.stack([30 + 2.0 * t, 50 + 0 * t], axis=1)
    truth[10:, 1] += 18.0
    frames = _render(truth, seed=15)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert res.status[10, 0] == Status.LOST and np.isnan(res.xy_px[10, 0]).all()
    # then re-acquired in the larger window
    assert_array_equal(res.status[11:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[11:, 0], truth[11:]) < 0.2


def test_leaving_the_image_is_lost_not_held():
    t = np.arange(30, dtype=float)
    truth = np.stack([120 + 2.0 * t, 60 + 0 * t], axis=1)  # exits on the right (width 160)
    frames = _render(truth, seed=9)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    st = res.status[:, 0]
    inside = truth[:, 0] < SIZE[0] - 1 - 10 - 1  # the 21 px template still fits with a margin
    assert np.all(st[inside][1:] == Status.TRACKED)
    assert np.all(st[truth[:, 0] > SIZE[0] - 0.5] == Status.LOST)
    assert np.isnan(res.xy_px[st == Status.LOST]).all()
    good = st == Status.TRACKED
    assert _rms_px(res.xy_px[good, 0], truth[good]) < 0.2


def test_seeds_at_frame_zero_only_need_no_backward_pass():
    truth = _curve(8)
    src = _CountingFrames(_render(truth, seed=10))
    track_camera(src, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert src.reads == list(range(8))


class _CountingFrames(ArrayFrames):
    """ArrayFrames that records every frame it decodes."""

    def __init__(self, frames):
        super().__init__(frames)
        self.reads = []

    def _read(self, index):
        self.reads.append(index)
        return super()._read(index)


def test_each_frame_is_decoded_once_per_pass_and_progress_is_reported():
    truth = np.stack([_curve(30, 30, 30), _curve(30, 40, 60)], axis=1)
    src = _CountingFrames(_render(truth, seed=12))
    calls = []
    seeds = {0: [(5, *truth[5, 0]), (20, *truth[20, 0])], 1: [(12, *truth[12, 1])]}
    res = track_camera(src, seeds, n_landmarks=2, progress=lambda done, total: calls.append((done, total)))
    # forward pass 5..29, backward pass 12..0
    assert src.reads == list(range(5, 30)) + list(range(12, -1, -1))
    assert calls == [(i, 38) for i in range(1, 39)]
    assert_array_equal(res.status[:, 0] == Status.SEEDED, np.isin(np.arange(30), [5, 20]))


def test_plain_sequences_are_accepted():
    truth = _curve(6)
    frames = _render(truth, seed=13)
    a = track_camera(list(frames), {0: [(2, *truth[2])]}, n_landmarks=1)
    b = track_camera(ArrayFrames(frames), {0: [(2, *truth[2])]}, n_landmarks=1)
    assert_array_equal(a.status, b.status)
    assert_allclose(a.xy_px, b.xy_px, rtol=0, atol=0)  # same computation, bit for bit


@pytest.mark.parametrize(
    "seeds, error, match",
    [
        ({3: [(0, 10, 10)]}, ValueError, r"seeds: unknown landmark 3 \(expected an index 0\.\.1 for n_landmarks=2\)"),
        ({-1: [(0, 10, 10)]}, ValueError, r"seeds: unknown landmark -1"),
        ({"a": [(0, 10, 10)]}, ValueError, r"seeds: expected integer landmark indices, got 'a'"),
        ({0: [(5, 10, 10)]}, ValueError, r"seeds\[0\]: frame 5 is not a frame index 0\.\.4"),
        ({0: [(1.5, 10, 10)]}, ValueError, r"seeds\[0\]: frame 1\.5 is not a frame index"),
        ({1: [(2, 40, 10)]}, ValueError, r"seeds\[1\] at frame 2: \(40, 10\) px is outside the 40x30 px image"),
        ({0: [(0, 10, -0.6)]}, ValueError, r"seeds\[0\] at frame 0: \(10, -0\.6\) px is outside"),
        ({0: [(0, np.nan, 10)]}, ValueError, r"seeds\[0\] at frame 0: \(nan, 10\) px is outside"),
        ({0: [(0, 10)]}, ValueError, r"seeds\[0\]: expected a sequence of \(frame, x_px, y_px\) clicks"),
        ({0: [(1, 10, 10), (1, 11, 10)]}, ValueError, r"seeds\[0\]: two clicks at frame 1"),
        ([(0, 10, 10)], TypeError, r"seeds: expected a mapping landmark index"),
    ],
)
def test_bad_seeds(seeds, error, match):
    frames = np.zeros((5, 30, 40), np.float32)
    with pytest.raises(error, match=match):
        track_camera(frames, seeds, n_landmarks=2)


@pytest.mark.parametrize(
    "frames, kwargs, error, match",
    [
        (np.zeros((3, 30, 40), np.float32), dict(n_landmarks=0), ValueError, r"n_landmarks: expected an integer >= 1, got 0"),
        (np.zeros((3, 30, 40), np.float32), dict(n_landmarks=1, settings={}), TypeError, r"settings: expected a TrackerSettings"),
        (np.zeros((3, 30, 40), np.float32), dict(n_landmarks=1, progress=3), TypeError, r"progress: expected a callable"),
        ([], dict(n_landmarks=1), ValueError, r"frames: expected at least one frame"),
        (5, dict(n_landmarks=1), TypeError, r"frames: expected a FrameSource or a sequence"),
        ([np.zeros((30, 40)), np.zeros((31, 40))], dict(n_landmarks=1), ValueError, r"frames\[1\]: expected a 2-D grey image of shape \(30, 40\)"),
        ([np.zeros((30, 40), np.uint8)], dict(n_landmarks=1), TypeError, r"frames\[0\]: expected a float image"),
        ([np.zeros((30, 40, 3))], dict(n_landmarks=1), ValueError, r"frames\[0\]: expected a 2-D grey image \(H, W\)"),
    ],
    ids=["n_landmarks", "settings", "progress", "no-frames", "not-a-sequence", "size-change", "uint8", "colour"],
)
def test_bad_frames_and_options(frames, kwargs, error, match):
    with pytest.raises(error, match=match):
        track_camera(frames, {0: [(0, 10.0, 10.0)]}, **kwargs)


def test_no_seeds_gives_all_missing():
    res = track_camera(np.zeros((4, 30, 40), np.float32), {}, n_landmarks=2)
    assert_array_equal(res.status, Status.MISSING)
    assert np.isnan(res.xy_px).all()


def test_result_shapes_are_checked():
    with pytest.raises(ValueError, match=r"xy_px: expected shape \(2, 3, 2\)"):
        TrackResult(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3), np.int8))
