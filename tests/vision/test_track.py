"""Tests of vision.subpixel and vision.track: sub-pixel NCC matching and the template tracker.

Truth is by construction: markers are rendered analytically at known sub-pixel
positions (a disk with area antialiasing over a smooth texture, plus noise).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy import ndimage

from calib.provenance import Status
from vision import TrackerSettings, TrackResult, retrack_camera, track_camera
from vision.frames import ArrayFrames
from vision.subpixel import (
    correlation_map,
    extract_template,
    find_peaks,
    symmetric_centre,
)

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



# --- TrackerSettings -------------------------------------------------------------------------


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
    # sigma_px: the calibrated peak-shape model, within a factor of 2 of the real per-axis error (measured
    # 0.051 px against 0.084 px RMS per axis: on this textured disk the model is 1.7x too confident)
    ratio = np.median(res.sigma_px[1:, 0]) / _rms_px(res.xy_px[1:, 0], truth[1:])  # _rms_px is per axis
    assert 0.5 < ratio < 2.0
    assert res.score[0, 0] == 1.0
    # the click on the marker is moved to its centre of symmetry, with that centre's uncertainty
    assert np.hypot(*(res.xy_px[0, 0] - truth[0])) < 0.1 and res.sigma_px[0, 0] < TrackerSettings().seed_sigma_px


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
    # the seed is moved to the marker's centre (a disk: point-symmetric), not stored as clicked
    assert np.hypot(*(res.xy_px[20, 0] - truth[20, 0])) < 0.1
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
    # an unreachable score (not lowered to what the marker can reach) makes every match doubtful.
    t = np.arange(20, dtype=float)
    truth = np.stack([30 + 1.5 * t, 40 + 0.5 * t], axis=1)
    frames = _render(truth, seed=8)
    s = TrackerSettings(min_score=0.999, lost_score=0.3, reacquire_score=0.999, max_predicted_frames=4,
                        snap_seeds_px=0.0, scores_from_image=False)
    seeds = {0: [(0, *truth[0]), (1, *truth[1])]}
    res = track_camera(frames, seeds, n_landmarks=1, settings=s)
    st = res.status[:, 0]
    assert_array_equal(st[2:6], Status.PREDICTED)
    # the sample is the constant-velocity prediction from the two seeds: exact here
    assert_allclose(res.xy_px[2:6, 0], truth[2:6], atol=1e-9)
    assert np.all(res.sigma_px[2:6, 0] > 0)
    # the fifth doubtful frame in a row is a loss; re-acquisition needs reacquire_score: never
    assert_array_equal(st[6:], Status.LOST)


def test_fast_motion_right_after_a_seed():
    # 17 px/frame: beyond max_jump_px from the seed (no velocity yet) but in the window
    t = np.arange(6, dtype=float)
    truth = np.stack([25 + 17.0 * t, 50 + 2.0 * t], axis=1)
    frames = _render(truth, seed=14)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[:, 0], truth) < 0.2


def test_implausible_jump_is_lost_not_followed():
    # the marker moves steadily, then teleports 18 px sideways (inside the
    # search window, beyond the gate) and stays there: whatever is there now
    # is not where the landmark can have gone, so it stays lost
    t = np.arange(16, dtype=float)
    truth = np.stack([30 + 2.0 * t, 50 + 0 * t], axis=1)
    truth[10:, 1] += 18.0
    frames = _render(truth, seed=15)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert_array_equal(res.status[1:10, 0], Status.TRACKED)
    assert_array_equal(res.status[10:, 0], Status.LOST)
    assert np.isnan(res.xy_px[10:, 0]).all()
    # with a gate that admits such jumps it is followed
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1, settings=TrackerSettings(max_jump_px=19.0))
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[10:, 0], truth[10:]) < 0.2


def test_leaving_the_image_is_lost_not_held():
    t = np.arange(30, dtype=float)
    truth = np.stack([120 + 2.0 * t, 60 + 0 * t], axis=1)  # exits on the right (width 160)
    frames = _render(truth, seed=9)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    st = res.status[:, 0]
    half = TrackerSettings().template_half_px
    inside = truth[:, 0] < SIZE[0] - 1 - half - 1  # the matching template still fits with a margin
    assert np.all(st[inside][1:] == Status.TRACKED)
    assert np.all(st[truth[:, 0] > SIZE[0] - 0.5] == Status.LOST)
    assert np.isnan(res.xy_px[st == Status.LOST]).all()
    good = st == Status.TRACKED
    assert _rms_px(res.xy_px[good, 0], truth[good]) < 0.2


def test_seeds_at_frame_zero_only_need_no_backward_pass():
    truth = _curve(8)
    src = _CountingFrames(_render(truth, seed=10))
    track_camera(src, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert src.reads == list(range(8)) * 2  # forward pass, then refinement of seeded and tracked frames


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
    # forward pass 5..29, backward pass from the latest key frame 20 to 0, refinement of tracked frames,
    # then (once each, in order) frames before a landmark's first click that a marker-profile fit needs
    refined = [t for t in range(30) if np.isin(res.status[t], (Status.TRACKED, Status.SEEDED)).any()]
    passes = list(range(5, 30)) + list(range(20, -1, -1)) + refined
    assert src.reads[: len(passes)] == passes
    again = src.reads[len(passes):]
    assert again == sorted(set(again)) and all(t < 12 for t in again)
    assert calls == [(i, 76) for i in range(1, 77)]
    assert_array_equal(res.status[:, 0] == Status.SEEDED, np.isin(np.arange(30), [5, 20]))


def test_plain_sequences_are_accepted():
    truth = _curve(6)
    frames = _render(truth, seed=13)
    a = track_camera(list(frames), {0: [(2, *truth[2])]}, n_landmarks=1)
    b = track_camera(ArrayFrames(frames), {0: [(2, *truth[2])]}, n_landmarks=1)
    assert_array_equal(a.status, b.status)
    assert_allclose(a.xy_px, b.xy_px, rtol=0, atol=0)  # same computation, bit for bit


@pytest.mark.parametrize(
    "seed, match",
    [
        ((5, 10, 10), r"landmark 0: seed at frame 5 skipped: not a frame index 0\.\.4"),
        ((1.5, 10, 10), r"landmark 0: seed at frame 1\.5 skipped: not a frame index"),
        ((2, 170, 10), r"landmark 0, frame 2: seed \(170, 10\) px skipped: outside the 160x120 px image"),
        ((0, 10, -0.6), r"landmark 0, frame 0: seed \(10, -0\.6\) px skipped: outside"),
        ((0, np.nan, 10), r"landmark 0, frame 0: seed \(nan, 10\) px skipped: outside"),
        ((0, 1.0, 10), r"landmark 0, frame 0: seed \(1, 10\) px skipped: within 3 px of the image border"),
    ],
)
def test_unusable_seeds_are_skipped_and_the_rest_is_tracked(seed, match):
    truth = _curve(5)
    frames = _render(truth, seed=3)
    res = track_camera(frames, {0: [seed], 1: [(0, *truth[0])]}, n_landmarks=2)
    assert len(res.skipped) == 1 and re.search(match, res.skipped[0]), res.skipped
    assert_array_equal(res.status[:, 0], Status.MISSING)  # the bad seed's landmark has nothing to track from
    assert (res.status[1:, 1] == Status.TRACKED).all()  # the other landmark is tracked as usual


def test_unreadable_and_resized_frames_are_skipped():
    truth = _curve(8)
    frames = list(_render(truth, seed=4))
    frames[3] = np.zeros((frames[0].shape[0] + 1, frames[0].shape[1]), np.float32)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert res.skipped == (f"frame 3 skipped: it is {SIZE[0]}x{SIZE[1] + 1} px, expected {SIZE[0]}x{SIZE[1]} px "
                           "(the size of frame 0)",)
    assert res.status[3, 0] == Status.MISSING
    assert (res.status[4:, 0] == Status.TRACKED).all()  # tracking goes on across the skipped frame
    assert _rms_px(res.xy_px[4:, 0], truth[4:]) < 0.2


def test_find_peaks_and_score_maps():
    img = _render([[(40.0, 40.0), (62.3, 41.6)]], noise=0.0, size=(100, 80))[0]
    tpl = extract_template(img, (40.0, 40.0), half_px=8)
    smap = correlation_map(img, tpl, centre_xy_px=(50, 40), search_radius_px=20)
    peaks = find_peaks(smap.scores, min_separation_px=8)
    first, second = (smap.match(pk[:2]) for pk in peaks[:2])
    assert_allclose(first.xy_px, (40.0, 40.0), atol=0.05)
    assert_allclose(second.xy_px, (62.3, 41.6), atol=0.1)  # the other marker, refined on its own
    assert first.score > 0.99 and second.score > 0.9
    assert smap.match().xy_px == first.xy_px  # the default is the maximum
    assert correlation_map(img, tpl, centre_xy_px=(300, 40), search_radius_px=3).failure == "window outside image"


def test_symmetric_centre():
    c = (40.3, 30.7)
    img = _render([c], seed=21, noise=0.01, size=(80, 60))[0]
    snapped, sym = symmetric_centre(img, (41.2, 30.1), half_px=8, max_shift_px=1.5)
    assert sym > 0.8 and math.dist(snapped, c) < 0.1
    # farther than max_shift_px: the point is left alone
    assert symmetric_centre(img, (42.5, 30.7), half_px=8, max_shift_px=1.0)[0] == (42.5, 30.7)
    # a feature without point symmetry (a corner) is left alone
    corner = np.zeros((60, 80), np.float32)
    corner[30:, 40:] = 1.0
    assert symmetric_centre(corner, (40.5, 30.5), half_px=8, max_shift_px=1.5)[0] == (40.5, 30.5)


# --- robustness: identity, occlusion, speed ------------------------------------------------


def _flat_scene(markers, bars=(), *, size=(200, 120), noise=0.02, seed=0, hide=()):
    """Frames of bright disks (radius 5) and dark bars on a flat grey background.

    ``markers`` is (T, K, 2) px; ``bars`` are ``(x0, y0, x1, y1, k)`` boxes
    relative to marker ``k`` (they move with it); ``hide`` maps a frame to the
    markers a flat grey square covers there.
    """
    rng = np.random.default_rng(seed)
    w, h = size
    frames = []
    for t, points in enumerate(np.asarray(markers, dtype=float)):
        img = np.full((h, w), 0.4)
        yy, xx = np.mgrid[0:h, 0:w]
        for x0, y0, x1, y1, k in bars:
            x, y = points[k]
            img[(xx >= x + x0) & (xx <= x + x1) & (yy >= y + y0) & (yy <= y + y1)] = 0.15
        for k, xy in enumerate(points):
            c = _disk_coverage(img.shape, xy, 5.0)
            img = img * (1 - c) + 0.9 * c
            if k in dict(hide).get(t, ()):
                x, y = np.round(xy).astype(int)
                img[y - 6 : y + 7, x - 6 : x + 7] = 0.4
        frames.append(img + noise * rng.standard_normal(img.shape))
    return np.asarray(frames, dtype=np.float32)


def test_identical_markers_are_told_apart_by_their_surroundings():
    # Two identical disks 20 px apart moving 12 px/frame; landmark 0 (right) is
    # seeded, so on the first frame nothing tells its velocity: its old place
    # is 8 px from the other disk and 12 px from itself. The matching template
    # (half 12) sees a lone disk either way; the context template (half 24)
    # sees the bar behind the left disk.
    t = np.arange(6, dtype=float)[:, None]
    truth = np.stack([np.hstack([70 + 12 * t, 60 + 0 * t]), np.hstack([50 + 12 * t, 60 + 0 * t])], axis=1)
    frames = _flat_scene(truth, bars=[(-30, -4, -16, 4, 1)], seed=1)
    res = track_camera(frames, {0: [(0, *truth[0, 0])]}, n_landmarks=1)
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[:, 0], truth[:, 0]) < 0.1
    # without the context the two are a tie: doubtful, then lost, never the wrong disk
    res = track_camera(frames, {0: [(0, *truth[0, 0])]}, n_landmarks=1,
                       settings=TrackerSettings(context_half_px=0))
    assert res.status[1, 0] == Status.PREDICTED
    assert not np.any((res.status[:, 0] == Status.TRACKED) & (np.hypot(*(res.xy_px[:, 0] - truth[:, 0]).T) > 1))


@pytest.mark.parametrize("seed_the_other", [True, False], ids=["other-tracked", "other-unseeded"])
def test_an_occluded_marker_is_lost_not_swapped_and_comes_back(seed_the_other):
    # landmark 0 (4 px/frame) is covered for frames 15..22 while an identical,
    # still marker stays in view 11 px beside its path: as the search region
    # grows it takes in that marker, which must not be taken for landmark 0,
    # whether it is tracked itself (another landmark's place) or not (it was in
    # view, away from landmark 0, all along)
    t = np.arange(32, dtype=float)
    truth = np.stack([np.stack([40 + 4 * t, 60 + 0 * t], axis=1), np.tile([112.0, 71.0], (32, 1))], axis=1)
    covered = range(15, 23)
    frames = _flat_scene(truth, hide={f: (0,) for f in covered}, seed=2)
    seeds = {0: [(0, *truth[0, 0])]} | ({1: [(0, *truth[0, 1])]} if seed_the_other else {})
    res = track_camera(frames, seeds, n_landmarks=2)
    st = res.status
    assert_array_equal(st[covered, 0], Status.LOST)
    assert np.isnan(res.xy_px[covered, 0]).all()
    if seed_the_other:
        assert_array_equal(st[1:, 1], Status.TRACKED)  # the other one is not disturbed
        assert _rms_px(res.xy_px[:, 1], truth[:, 1]) < 0.1
    # back on the first uncovered frame (confirmed on the next one), on itself
    assert_array_equal(st[23:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[23:, 0], truth[23:, 0]) < 0.1


def test_a_fast_accelerating_marker_is_followed():
    # a circle of radius 90 px at 0.4 rad/frame: 36 px/frame, 14 px/frame^2
    # (a constant-velocity prediction is 14 px off, a constant-acceleration one < 1 px)
    a = 0.4 * np.arange(15)
    truth = np.stack([200 + 90 * np.cos(a), 150 + 90 * np.sin(a)], axis=1)
    frames = _render(truth, seed=16, size=(400, 300))
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[:, 0], truth) < 0.2


def test_backward_pass_does_not_run_into_the_occlusion_before_the_first_seed():
    # landmark 1 is hidden for frames 0..11 and seeded at its first visible
    # frame 12, 20 px from landmark 0 (seeded at frame 0): the backward pass
    # must not latch onto landmark 0 or anything else in frames 0..11
    t = np.arange(20, dtype=float)[:, None]
    truth = np.stack([np.hstack([50 + 1.0 * t, 60 + 0 * t]), np.hstack([70 + 1.0 * t, 60 + 0 * t])], axis=1)
    frames = _flat_scene(truth, hide={f: (1,) for f in range(12)}, seed=3)
    seeds = {0: [(0, *truth[0, 0])], 1: [(12, *truth[12, 1])]}
    res = track_camera(frames, seeds, n_landmarks=2)
    assert_array_equal(res.status[:12, 1], Status.LOST)
    assert np.isnan(res.xy_px[:12, 1]).all()
    assert_array_equal(res.status[13:, 1], Status.TRACKED)
    assert_array_equal(res.status[1:, 0], Status.TRACKED)


def test_a_click_off_the_marker_centre_is_corrected():
    truth = _curve(20)
    frames = _render(truth, seed=17, noise=0.01)
    click = truth[0] + (0.9, -0.7)
    res = track_camera(frames, {0: [(0, *click)]}, n_landmarks=1)
    assert np.hypot(*(res.xy_px[0, 0] - truth[0])) < 0.1  # the seed sample is the marker's centre
    assert _rms_px(res.xy_px[1:, 0], truth[1:]) < 0.15  # so is the track
    off = TrackerSettings(snap_seeds_px=0.0, refine_symmetric=False)
    res = track_camera(frames, {0: [(0, *click)]}, n_landmarks=1, settings=off)
    assert_allclose(res.xy_px[0, 0], click, rtol=0, atol=0)  # without snapping the seed is the click
    assert _rms_px(res.xy_px[1:, 0], truth[1:]) > 0.5  # and the track keeps its offset


def test_a_click_on_a_partly_hidden_marker_stays_where_it_was_made():
    truth = _curve(20)
    frames = _render(truth, seed=17, noise=0.01)
    x, y = np.round(truth[0]).astype(int)
    frames[0, y - 10 : y + 11, x + 5 : x + 14] = 0.7  # a limb over the right of the marker at the click
    click = truth[0] + (0.9, -0.7)
    res = track_camera(frames, {0: [(0, *click)]}, n_landmarks=1)
    # its centre of symmetry there scores 0.85 (measured), below fit_min_symmetry=0.9: the click is kept
    assert res.status[0, 0] == Status.SEEDED
    assert_allclose(res.xy_px[0, 0], click, rtol=0, atol=1e-9)


def test_in_a_marker_session_a_marker_hidden_in_part_throughout_is_flagged():
    # five markers; a flat bar covers the right half of marker 0 in every frame, from its click on, so it is
    # never symmetric: alone it would pass for a natural landmark (no symmetry test); among markers it is one
    starts = [(20, 30), (70, 30), (20, 75), (70, 75), (110, 55)]
    truth = np.stack([_curve(12, x, y) for x, y in starts], axis=1)
    frames = _render(truth, seed=21, radius_px=6.0, noise=0.01)
    for t in range(12):
        x, y = np.round(truth[t, 0]).astype(int)
        frames[t, y - 10 : y + 11, x + 1 : x + 14] = 0.4
    seeds = {k: [(0, *truth[0, k])] for k in range(5)}
    res = track_camera(frames, seeds, n_landmarks=5)
    assert not (res.status[1:, 0] == Status.TRACKED).any()  # flagged (or lost), never vouched for
    assert (res.status[1:, 1:] == Status.TRACKED).all()
    alone = track_camera(frames, seeds, n_landmarks=5, settings=TrackerSettings(marker_session_share=2.0))
    assert (alone.status[1:, 0] == Status.TRACKED).sum() > 0  # without the session rule: trusted


def test_template_sizes_follow_the_size_of_the_seeded_feature():
    # a small marker (radius 2.5 px) 9 px from the left edge: its own,
    # smaller templates fit there, the fixed 25 px one does not
    t = np.arange(12, dtype=float)
    truth = np.stack([9.0 + 0 * t, 30 + 2.0 * t], axis=1)
    frames = _render(truth, seed=18, radius_px=2.5)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    assert_array_equal(res.status[1:, 0], Status.TRACKED)
    assert _rms_px(res.xy_px[:, 0], truth) < 0.2
    fixed = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1, settings=TrackerSettings(template_scale=0.0))
    assert_array_equal(fixed.status[1:, 0], Status.LOST)


def _partly_hidden_marker():
    truth = _curve(16)
    frames = _render(truth, seed=21, radius_px=6.0)
    for t in (8, 9, 10):  # a flat occluder covers the right part of the marker (about a third of it)
        x, y = np.round(truth[t]).astype(int)
        frames[t, y - 10 : y + 11, x + 3 : x + 14] = 0.4
    return frames, truth


def test_a_partly_hidden_marker_is_flagged_not_trusted():
    frames, truth = _partly_hidden_marker()
    plain = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1,
                         settings=TrackerSettings(flag_asymmetric=False, fit_partial=False))
    # without the check all three are trusted, about 1 px off (measured 1.15, 1.16, 1.00 px)
    assert (plain.status[8:11, 0] == Status.TRACKED).all()
    assert np.hypot(*(plain.xy_px[8:11, 0] - truth[8:11]).T).min() > 0.8
    unfitted = TrackerSettings(fit_partial=False)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1, settings=unfitted)
    st = res.status[:, 0]
    assert (st[1:8] == Status.TRACKED).all() and (st[11:] == Status.TRACKED).all()
    assert (st[8:11] != Status.TRACKED).sum() >= 2  # not symmetric there: flagged
    ok = st == Status.TRACKED
    assert np.hypot(*(res.xy_px[ok, 0] - truth[ok]).T).max() < 1.5  # measured: the one kept is frame 8


@pytest.mark.xfail(strict=True, reason=(
    "known regression since the round-marker template (9 px half size instead of 14 on this 6 px disk): "
    "the match of frame 9 starts 1.2 px off and the profile fit ends 2.36 px off with sigma 0.05 px, "
    "kept. The fit's inlier test cannot tell the cover from the texture around the marker: its profile "
    "reaches twice the symmetry patch, and whole markers agree only 60-70 %. A profile of the marker "
    "alone fixes this case (0.12-0.23 px) but on the look matrix vouches for 15 more hidden discs"))
def test_a_partly_hidden_marker_is_kept_only_where_the_profile_fit_centres_it():
    frames, truth = _partly_hidden_marker()
    # with the profile fit (the default) a sample is kept only where the fit centres it on the part that shows
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    st = res.status[:, 0]
    kept = np.flatnonzero(st[8:11] == Status.TRACKED) + 8
    assert kept.size >= 1  # measured: frames 9 and 10 (frame 8 flagged)
    # on this texture the fit is worse than on a plain background (measured 0.28 px), far better than 1.15 px
    assert np.hypot(*(res.xy_px[kept, 0] - truth[kept]).T).max() < 0.5


def test_retrack_changes_only_the_corrected_landmark_between_its_stops():
    truth = np.stack([_curve(30, 30, 30), _curve(30, 40, 70)], axis=1)  # (T, 2, 2)
    frames = _render(truth, seed=22)
    seeds = {0: [(0, *truth[0, 0]), (25, *truth[25, 0])], 1: [(0, *truth[0, 1])]}
    res = track_camera(frames, seeds, n_landmarks=2)
    # spoil landmark 0 from frame 10 to 20 (as a wrong track would be), then correct it at frame 12
    bad_xy = res.xy_px.copy()
    bad_xy[10:21, 0] += (6.0, 0.0)
    bad = TrackResult(bad_xy, res.score, res.sigma_px, res.status, res.fb_gap_px)
    new = retrack_camera(frames, bad, seeds, landmark=0, frame=12, xy_px=truth[12, 0])
    assert new.status[12, 0] == Status.CORRECTED
    assert_allclose(new.xy_px[12, 0], truth[12, 0], rtol=0, atol=0)  # a correction is stored as given
    # forwards it re-tracks 13..20 (the old track disagrees), then agrees at 21 and 22 and stops there
    assert _rms_px(new.xy_px[10:21, 0], truth[10:21, 0]) < 0.2
    assert_array_equal(new.xy_px[23:, 0], bad.xy_px[23:, 0])  # beyond the agreement: untouched
    assert_array_equal(new.xy_px[:, 1], bad.xy_px[:, 1])  # the other landmark: untouched
    assert_array_equal(new.status[:, 1], bad.status[:, 1])
    assert_array_equal(bad.xy_px, bad_xy)  # the input is not modified


def test_retrack_refuses_a_correction_outside_the_image():
    truth = _curve(5)
    frames = _render(truth, seed=23)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    with pytest.raises(ValueError, match=r"xy_px: the correction \(500, 10\) px at frame 2 is outside"):
        retrack_camera(frames, res, {0: [(0, *truth[0])]}, landmark=0, frame=2, xy_px=(500.0, 10.0))
    with pytest.raises(ValueError, match=r"landmark: expected an index 0\.\.0, got 3"):
        retrack_camera(frames, res, {0: [(0, *truth[0])]}, landmark=3, frame=2, xy_px=(50.0, 10.0))


def test_tracking_again_only_some_landmarks_keeps_the_others():
    truth = np.stack([_curve(20, 30, 30), _curve(20, 40, 70)], axis=1)
    frames = _render(truth, seed=24)
    seeds = {0: [(0, *truth[0, 0])], 1: [(0, *truth[0, 1])]}
    first = track_camera(frames, seeds, n_landmarks=2)
    more = {0: [(0, *truth[0, 0]), (12, *truth[12, 0], int(Status.TRACKED))], 1: seeds[1]}  # a new key for 0
    again = track_camera(frames, more, n_landmarks=2, previous=first, landmarks=[0])
    for name in ("xy_px", "score", "sigma_px", "status"):
        assert_array_equal(getattr(again, name)[:, 1], getattr(first, name)[:, 1])  # landmark 1: copied
    assert again.status[12, 0] == Status.TRACKED and again.status[0, 0] == Status.SEEDED
    assert _rms_px(again.xy_px[:, 0], truth[:, 0]) < 0.2
    with pytest.raises(TypeError, match=r"previous, landmarks: expected both"):
        track_camera(frames, seeds, n_landmarks=2, landmarks=[0])



def _two_disks_parting(n_frames: int, *, radius_px: float = 10.0, gap_px: float = 2.0, seed: int = 0):
    """Two solid bright disks 2 px apart that part (1 px a frame), the first on a limb turning under it."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames, dtype=float)
    a = np.stack([60.0 + 2.0 * t, 80.0 + 0.5 * t], axis=1)
    b = a + np.stack([2 * radius_px + gap_px + t, 0.3 * t], axis=1)
    yy, xx = np.mgrid[0:160, 0:200].astype(float)
    frames = np.empty((n_frames, 160, 200), np.float32)
    for i in range(n_frames):
        img = 0.3 + 0.1 * (np.sin((xx + 0.5 * yy) / 2.5) > 0)  # striped ground, fixed in the image
        turn = math.radians(5.0 + 3.0 * i)
        across = -(xx - a[i, 0]) * math.sin(turn) + (yy - a[i, 1]) * math.cos(turn)
        limb = np.clip(12.5 - np.abs(across), 0, 1)
        img = img * (1 - limb) + 0.45 * limb
        for x, y in (a[i], b[i]):
            disk = np.clip(radius_px + 0.5 - np.hypot(xx - x, yy - y), 0, 1)
            img = img * (1 - disk) + 0.92 * disk
        frames[i] = ndimage.gaussian_filter(img, 0.8) + rng.normal(0, 0.01, img.shape)
    return frames, np.stack([a, b], axis=1)


def test_solid_disks_are_tracked_by_themselves_not_by_what_surrounds_them():
    # the blob scale of a solid disk of radius r is r / sqrt 2, so its template used to reach 2.4 r:
    # mostly the limb, the ground and the neighbouring disk, which turn and move apart; the two
    # were lost in half of the frames (measured: 35 % and 48 % tracked). Cut to the round marker
    # (vision.subpixel.round_marker), each template follows its own disk.
    frames, truth = _two_disks_parting(24)
    res = track_camera(frames, {k: [(0, *truth[0, k])] for k in range(2)}, n_landmarks=2)
    assert_array_equal(res.status[1:], Status.TRACKED)
    # whole, sharp disks: the symmetric refinement centres them to a few tenths of a pixel at worst
    # (measured 0.03 and 0.21 px: the second disk's seed is cut next to the first)
    assert np.linalg.norm(res.xy_px - truth, axis=-1).max() < 0.4


def _bat(n_frames: int, *, speed_px: float = 6.0, seed: int = 1):
    """A 2 px blob (sigma 0.8 px) of beating brightness on an erratic path over a dim, mottled ground.

    The path wobbles with the wing beat (3 px at 1.3 rad a frame): its acceleration changes by up
    to 10 px per frame squared, so a constant-acceleration prediction is 1-5 px off (measured).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames, dtype=float)
    truth = np.stack([40 + speed_px * t + 15 * np.sin(t / 9), 120 + 60 * np.sin(t / 25) + 3 * np.sin(1.3 * t)], 1)
    yy, xx = np.mgrid[0:240, 0:640].astype(float)
    ground = ndimage.gaussian_filter(rng.normal(0, 1, (240, 640)), 8) * 0.05 + 0.2
    frames = np.empty((n_frames, 240, 640), np.float32)
    for i, (x, y) in enumerate(truth):
        amp = 0.5 + 0.2 * math.sin(1.3 * i)
        frames[i] = ground + amp * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 0.8**2)) + rng.normal(0, 0.02, ground.shape)
    return frames, truth


def test_a_small_fast_erratic_target_is_followed_while_it_is_plainly_visible():
    # a tiny blob's true matches score 0.76-0.92 (its half-pixel phase and the noise), under the
    # settings' min_score of 0.85, and the wing beat throws the prediction 1-5 px off: the tracker
    # lost it within a few frames, again and again (15 % tracked). Its own thresholds (vision.subpixel.expected_match_score)
    # and a gate grown to its measured prediction error keep it.
    frames, truth = _bat(90)
    res = track_camera(frames, {0: [(0, *truth[0])]}, n_landmarks=1)
    ok = res.status[:, 0] == Status.TRACKED
    assert ok[1:].mean() >= 0.95
    # a 2 px blob in 0.02 noise: sub-pixel matches within a pixel (measured max 0.40 px; 97 % tracked)
    assert np.linalg.norm(res.xy_px[ok, 0] - truth[ok], axis=1).max() < 1.0
