"""vision.synth.scan and per-camera offsets: the scanner look and late cameras, against their own definitions."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vision.synth import SynthSettings, apply_scan, scan_jitter

S = SynthSettings(image_size=(160, 120), scan_shift_px=1.0, scan_rotation_deg=0.15, scan_exposure=0.02, seed=3)


def test_jitter_is_deterministic_and_drawn_at_the_asked_spread():
    a = scan_jitter(S, camera_index=1, frame_index=7)
    assert a == scan_jitter(S, camera_index=1, frame_index=7)
    draws = [scan_jitter(S, camera_index=0, frame_index=k) for k in range(400)]
    shifts = np.array([d.shift_px for d in draws])
    rot = np.array([d.rotation_deg for d in draws])
    # 800 and 400 normal draws: the sample SD is within 4 / sqrt(2 n) (= 10 %, 14 %) of the setting
    assert_allclose(shifts.std(), 1.0, rtol=0.10)
    assert_allclose(rot.std(), 0.15, rtol=0.14)
    assert scan_jitter(SynthSettings(), camera_index=0, frame_index=0).still


def test_apply_scan_moves_the_picture_by_its_matrix():
    img = np.zeros((120, 160), np.float32)
    img[60, 80] = 1.0  # a point at q = (80, 60)
    j = scan_jitter(SynthSettings(image_size=(160, 120), scan_shift_px=3.0, seed=1), camera_index=0, frame_index=2)
    out = apply_scan(img, j)
    ys, xs = np.mgrid[0:120, 0:160]
    w = np.clip(out, 0, None)
    centroid = np.array([(w * xs).sum(), (w * ys).sum()]) / w.sum()
    want = j.matrix[:, :2] @ [80.0, 60.0] + j.matrix[:, 2]
    assert_allclose(centroid, want, rtol=0, atol=0.05)  # a cubic spline's ringing shifts a point's centroid < 0.05 px


def test_a_rendered_trial_records_where_the_landmarks_appear(tmp_path):
    from vision.synth import render_synthetic_trial

    s = SynthSettings(image_size=(256, 192), duration_s=0.05, turn_duration_s=0.2, fps=100.0, scan_shift_px=1.0,
                      scan_rotation_deg=0.15, time_offsets_s=(0.0, 0.023), seed=2)
    render_synthetic_trial(tmp_path / "t", s)
    with np.load(tmp_path / "t" / "truth" / "truth.npz") as z:
        params, p_cam, p = z["scan_params"], z["points2d_camera_px"], z["points2d_px"]
        offsets = z["time_offsets_s"]
    assert_allclose(offsets, [0.0, 0.023], rtol=0, atol=0)
    c = np.array([(256 - 1) / 2, (192 - 1) / 2])
    zc = params[..., 0] + 1j * params[..., 1]
    t = params[..., 2] + 1j * params[..., 3]
    q = p_cam[..., 0] + 1j * p_cam[..., 1]
    want = complex(*c) + zc[..., None] * (q - complex(*c)) + t[..., None]
    assert_allclose(p[..., 0] + 1j * p[..., 1], want, rtol=0, atol=1e-9)  # p = c + z (q - c) + t, exactly
    # camera B's frame k shows the athlete of camera A's frame k + 2.3: B's camera points are its projections then
    from calib import project
    from vision.synth import body_motion, build_cameras

    cams = build_cameras(s)
    pos = body_motion(np.arange(s.n_frames) / s.fps + 0.023, duration_s=s.turn_duration_s)[0]
    assert_allclose(p_cam[1], project(pos, cams[1]), rtol=0, atol=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    ({"scan_shift_px": -1.0}, r"scan_shift_px: expected a standard deviation in \[0, 50\]"),
    ({"scan_rotation_deg": 11.0}, r"scan_rotation_deg: expected a standard deviation in \[0, 10\]"),
    ({"scan_exposure": 0.6}, r"scan_exposure: expected a standard deviation in \[0, 0.5\]"),
    ({"time_offsets_s": 0.1}, "time_offsets_s: expected a tuple of seconds"),
    ({"time_offsets_s": (0.0,)}, r"time_offsets_s: expected 2 offsets \(n_cameras\) or none, got 1"),
    ({"time_offsets_s": (0.0, 0.5), "duration_s": 0.3, "turn_duration_s": 0.5},
     "time_offsets_s: camera 1's frames would be exposed from 0.5 to 0.8 s"),
    ({"time_offsets_s": (-0.01, 0.0), "duration_s": 0.3, "turn_duration_s": 0.5}, "outside the turn"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        SynthSettings(**kwargs)
