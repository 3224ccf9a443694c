"""Tests of vision.track's boundary: settings validation, bad seeds and frames, result shapes, reconciliation.

No rendered scenes here (see test_track.py): flat frames and constructed arrays.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from calib.provenance import Status
from vision import TrackerSettings, TrackResult, track_camera


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(template_half_px=0), r"template_half_px: expected an integer >= 1, got 0"),
        (dict(template_half_px=2.5), r"template_half_px: expected an integer >= 1, got 2\.5"),
        (dict(context_half_px=5), r"context_half_px: expected 0 or a value above template_half_px=12, got 5"),
        (dict(template_scale=-1.0), r"template_scale: expected a number in \[0, inf\], got -1\.0"),
        (dict(candidate_margin=-0.1), r"candidate_margin: expected a number in \[0, 1\], got -0\.1"),
        (dict(search_radius_px=True), r"search_radius_px: expected an integer >= 1, got True"),
        (dict(search_speed_factor=-1), r"search_speed_factor: expected a number in \[0, inf\], got -1"),
        (dict(initial_search_radius_px=4), r"initial_search_radius_px: expected >= search_radius_px=8, got 4"),
        (dict(min_score=1.5), r"min_score: expected a number in \[-1, 1\], got 1\.5"),
        (dict(lost_score=0.9), r"lost_score: expected a value below min_score=0\.85, got 0\.9"),
        (dict(lost_drop=0.05), r"lost_drop: expected a value above doubtful_drop=0\.1, got 0\.05"),
        (dict(max_jump_px=0.0), r"max_jump_px: expected a number in \(0, inf\], got 0\.0"),
        (dict(jump_speed_factor=math.inf), r"jump_speed_factor: expected a number in \[0, inf\], got inf"),
        (dict(ambiguity_margin=2.0), r"ambiguity_margin: expected a number in \[0, 1\], got 2\.0"),
        (dict(min_separation_px=-1.0), r"min_separation_px: expected a number in \[0, inf\], got -1\.0"),
        (dict(reference_weight=-0.1), r"reference_weight: expected a number in \[0, 1\]"),
        (dict(update_rate=math.nan), r"update_rate: expected a number in \[0, 1\], got nan"),
        (dict(motion_model="jerk"), r"motion_model: expected one of 'position', 'velocity', 'acceleration', got 'jerk'"),
        (dict(max_predicted_frames=-1), r"max_predicted_frames: expected an integer >= 0"),
        (dict(reacquire_radius_px=10), r"reacquire_radius_px: expected >= initial_search_radius_px=40, got 10"),
        (dict(reacquire_score=0.5), r"reacquire_score: expected >= min_score=0\.85, got 0\.5"),
        (dict(min_contrast_ratio=2.0), r"min_contrast_ratio: expected a number in \[0, 1\]"),
        (dict(seed_sigma_px="0.5"), r"seed_sigma_px: expected a number in \(0, inf\], got '0\.5'"),
        (dict(snap_seeds_px=-1.0), r"snap_seeds_px: expected a number in \[0, inf\], got -1\.0"),
        (dict(snap_min_symmetry=1.5), r"snap_min_symmetry: expected a number in \[-1, 1\], got 1\.5"),
    ],
)
def test_settings_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TrackerSettings(**kwargs)

def test_settings_are_frozen():
    with pytest.raises(AttributeError):
        TrackerSettings().min_score = 0.1


# --- tracking --------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "seeds, error, match",
    [
        ({3: [(0, 10, 10)]}, ValueError, r"seeds: unknown landmark 3 \(expected an index 0\.\.1 for n_landmarks=2\)"),
        ({-1: [(0, 10, 10)]}, ValueError, r"seeds: unknown landmark -1"),
        ({"a": [(0, 10, 10)]}, ValueError, r"seeds: expected integer landmark indices, got 'a'"),
        ({0: [(0, 10)]}, ValueError, r"seeds\[0\]: expected \(frame, x_px, y_px\) or \(frame, x_px, y_px, status\)"),
        ({0: [(0, 10, 10, 4)]}, ValueError, r"seeds\[0\]: status 4 is not a key-frame status"),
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
        ([np.zeros((30, 40), np.uint8)], dict(n_landmarks=1), TypeError, r"frames\[0\]: expected a float image"),
        ([np.zeros((30, 40, 3))], dict(n_landmarks=1), ValueError, r"frames\[0\]: expected a 2-D grey image \(H, W\)"),
    ],
    ids=["n_landmarks", "settings", "progress", "no-frames", "not-a-sequence", "uint8", "colour"],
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


# --- motion prediction, peaks, symmetric centres -------------------------------------------

def test_a_seed_on_a_flat_patch_is_reported():
    frames = np.full((4, 60, 80), 0.5, np.float32)
    res = track_camera(frames, {0: [(0, 40.0, 30.0)]}, n_landmarks=1)
    assert res.skipped == ("landmark 0, frame 0: seed (40, 30) px is on a flat patch (no texture to match): "
                           "not tracked from there",)
    assert res.status[0, 0] == Status.SEEDED and (res.status[1:, 0] == Status.LOST).all()

def test_reconciliation_flags_a_confident_sample_the_other_pass_doubted_elsewhere():
    from vision.track import TrackArrays, reconcile_passes

    fwd, bwd = TrackArrays.empty(3, 1), TrackArrays.empty(3, 1)
    for arr, t, st, xy in ((fwd, 0, Status.SEEDED, (10, 10)), (bwd, 0, Status.SEEDED, (10, 10)),
                           (fwd, 1, Status.PREDICTED, (11, 10)), (bwd, 1, Status.TRACKED, (30, 40)),
                           (fwd, 2, Status.TRACKED, (12, 10)), (bwd, 2, Status.PREDICTED, (12.2, 10))):
        arr.store(t, 0, st, xy, 0.9, 0.1)
    out, gap = reconcile_passes(fwd, bwd, {0: {0: (10, 10, int(Status.SEEDED))}}, TrackerSettings())
    assert out.status[1, 0] == Status.PREDICTED  # 36 px from where the forward pass expected it: flagged
    assert_allclose(gap[1, 0], np.hypot(19, 30))  # the disagreement is recorded
    assert out.status[2, 0] == Status.TRACKED  # the doubting pass agrees within 1 px: kept
