"""kinematics.sync: camera time offsets from tracked landmarks, truth by construction (projected paths)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import look_at_camera, project
from kinematics import SyncSettings, estimate_time_offsets


def _cameras(n=3):
    spots = ((20, 0, 1.5), (0, 20, 1.5), (-14, 14, 3.0))
    return [look_at_camera(name, position_m=p, target_m=(0, 0, 1), image_size=(800, 600), focal_px=2000.0)
            for name, p in zip("ABC", spots[:n])]


def _path(t):
    """(T, 4, 3): four landmarks circling at different heights and speeds (a turning athlete, roughly)."""
    t = np.asarray(t, dtype=float)
    return np.stack([np.stack([0.8 * np.cos(4 * t + a), 0.8 * np.sin(4 * t + a), 1 + 0.25 * a + 0.1 * np.sin(7 * t)],
                              -1) for a in (0.0, 1.0, 2.0, 3.0)], 1)


def _tracks(cams, offsets_s, fps, n_frames, *, noise_px=0.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for cam, off, f, n in zip(cams, offsets_s, fps, n_frames):
        px = project(_path(np.arange(n) / f + off), cam)
        out.append(px + noise_px * rng.standard_normal(px.shape))
    return out


def test_a_sub_frame_offset_is_found():
    cams = _cameras(2)
    tracks = _tracks(cams, (0.0, 0.004), (100.0, 100.0), (80, 80))
    r = estimate_time_offsets(tracks, cams, fps=100.0)
    # noise-free projections: only the cubic resampling's error remains (fourth order, ~1e-6 of a frame here)
    assert_allclose(r.offsets_s, [0.0, 0.004], rtol=0, atol=2e-6)


def test_many_whole_frames_late_is_found_by_the_coarse_search():
    cams = _cameras(2)
    tracks = _tracks(cams, (0.0, 0.1234), (100.0, 100.0), (120, 120))
    r = estimate_time_offsets(tracks, cams, fps=100.0)
    assert_allclose(r.offsets_s[1], 0.1234, rtol=0, atol=2e-6)  # as above: 12.34 frames, found to 1e-4 frame
    scored = [o for o, _ in r.pairs[0].coarse]
    assert min(scored) < -0.2 and max(scored) > 0.2  # the coarse search covered max_offset_s both ways


def test_an_early_camera_has_a_negative_offset_and_three_cameras_are_solved_together():
    cams = _cameras(3)
    tracks = _tracks(cams, (0.0, -0.0132, 0.0071), (100.0, 100.0, 100.0), (90, 90, 90))
    r = estimate_time_offsets(tracks, cams, fps=100.0)
    assert len(r.pairs) == 3
    assert_allclose(r.offsets_s, [0.0, -0.0132, 0.0071], rtol=0, atol=2e-6)  # noise-free, as above


def test_cameras_with_different_frame_rates_follow_from_the_same_model():
    cams = _cameras(2)
    tracks = _tracks(cams, (0.0, 0.0031), (100.0, 60.0), (90, 54))
    r = estimate_time_offsets(tracks, cams, fps=[100.0, 60.0])
    # noise-free; camera B's cubic resampling at 60 frames/s is coarser: 1e-5 s is 6e-4 of B's frame
    assert_allclose(r.offsets_s[1], 0.0031, rtol=0, atol=1e-5)


def test_the_uncertainty_matches_the_scatter_over_noisy_repeats():
    cams = _cameras(2)
    found, sigmas = [], []
    for seed in range(16):
        tracks = _tracks(cams, (0.0, 0.0043), (100.0, 100.0), (80, 80), noise_px=0.1, seed=seed)
        r = estimate_time_offsets(tracks, cams, fps=100.0)
        found.append(r.offsets_s[1])
        sigmas.append(r.sigma_s[1])
    found, sigmas = np.array(found), np.array(sigmas)
    z = (found - 0.0043) / sigmas
    # 0.1 px of noise (about 1 mm at these cameras' 10 mm per pixel: the linear regime of the fit);
    # 16 repeats: the RMS of z (1 when sigma is right) has a sampling spread of about 1 / sqrt(32) = 0.18;
    # [0.5, 2] admits that and a sandwich estimate's own bias, and fails for a sigma off by more than 2x
    assert 0.5 < np.sqrt(np.mean(z**2)) < 2.0
    assert np.all(np.abs(found - 0.0043) < 0.0005)  # and every one is within the 0.5 ms


def test_synchronised_cameras_give_zero_within_the_uncertainty():
    cams = _cameras(2)
    tracks = _tracks(cams, (0.0, 0.0), (100.0, 100.0), (80, 80), noise_px=0.1, seed=5)
    r = estimate_time_offsets(tracks, cams, fps=100.0)
    assert abs(r.offsets_s[1]) < 3 * r.sigma_s[1]  # a correction of zero within 3 sigma
    assert r.sigma_s[1] < 5e-4  # and it is measured: within the 0.5 ms


def test_missing_samples_and_a_camera_without_enough_in_common():
    cams = _cameras(3)
    tracks = _tracks(cams, (0.0, 0.005, 0.0), (100.0,) * 3, (80, 80, 80))
    tracks[1][::3] = np.nan  # B misses every third frame
    tracks[2][:] = np.nan
    tracks[2][:5] = project(_path(np.arange(5) / 100.0), cams[2])  # C sees 5 frames: too few for a pair
    r = estimate_time_offsets(tracks, cams, fps=100.0)
    # noise-free, but B's runs of two samples are interpolated by the line through them: 1e-5 s is 1e-3 frame
    assert_allclose(r.offsets_s[:2], [0.0, 0.005], rtol=0, atol=1e-5)
    assert np.isnan(r.offsets_s[2])
    assert any("camera C" in n and "offset unknown" in n for n in r.notes)


def test_inputs_are_not_changed():
    cams = _cameras(2)
    tracks = _tracks(cams, (0.0, 0.004), (100.0, 100.0), (60, 60))
    tracks[0][5] = np.nan
    before = [t.copy() for t in tracks]
    estimate_time_offsets(tracks, cams, fps=100.0)
    for a, b in zip(tracks, before):
        assert_allclose(a, b, equal_nan=True, rtol=0, atol=0)


@pytest.mark.parametrize("kwargs, match", [
    ({"max_offset_s": 0.0}, "max_offset_s: expected a positive number of seconds"),
    ({"significance_sigma": -1.0}, "significance_sigma: expected a positive number, got -1.0"),
    ({"block_s": float("nan")}, "block_s: expected a positive number of seconds"),
    ({"min_samples": 2}, "min_samples: expected a whole number >= 3"),
    ({"min_samples": 3.5}, "min_samples: expected a whole number"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SyncSettings(**kwargs)


@pytest.mark.parametrize("change, match", [
    (lambda t, c: (t[:1], c[:1], 100.0), "cameras: expected two or more cameras, got 1"),
    (lambda t, c: (t[:1], c, 100.0), r"tracks_px: expected one track array per camera \(2\), got 1"),
    (lambda t, c: ([t[0], t[1][:, :2]], c, 100.0), r"tracks_px\[1\]: expected shape \(T, 4, 2\)"),
    (lambda t, c: (t, c, [100.0]), r"fps: expected one frame rate or one per camera \(2\), got 1"),
    (lambda t, c: (t, c, [100.0, -1.0]), "fps: camera 1: expected a positive number of frames per second"),
    (lambda t, c: (t, [c[0], "B"], 100.0), "cameras"),
])
def test_bad_input(change, match):
    cams = _cameras(2)
    tracks, cameras, fps = change(_tracks(cams, (0.0, 0.0), (100.0, 100.0), (40, 40)), cams)
    with pytest.raises((ValueError, TypeError), match=match):
        estimate_time_offsets(tracks, cameras, fps=fps)


def test_bad_settings_type():
    cams = _cameras(2)
    with pytest.raises(TypeError, match="settings: expected a SyncSettings, got dict"):
        estimate_time_offsets(_tracks(cams, (0, 0), (100.0, 100.0), (40, 40)), cams, fps=100.0, settings={})
