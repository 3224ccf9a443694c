"""Scene settings, cameras and the trial writer: files, shapes, truth, determinism, validation."""

from __future__ import annotations

import csv
import math

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Camera, project
from vision.synth import (
    FRAME_NAME_FORMAT,
    LANDMARKS,
    VISIBLE_EXPOSURE,
    SynthSettings,
    SynthTrial,
    body_motion,
    build_cameras,
    control_point_names,
    control_points_m,
    frame_times_s,
    render_synthetic_trial,
)

# A small trial: 3 cameras, 5 frames of 128 x 96 px, 16-bit.
SMALL = SynthSettings(
    n_cameras=3, angle_deg=100.0, image_size=(128, 96), fps=25.0, duration_s=0.16, bit_depth=16, roll_deg=3.0
)


@pytest.fixture(scope="module")
def small_trial(tmp_path_factory):
    out = tmp_path_factory.mktemp("trial")
    done = []
    trial = render_synthetic_trial(out, SMALL, progress=done.append)
    return out, trial, done


# --- settings and cameras -------------------------------------------------------------
def test_default_settings():
    s = SynthSettings()
    assert s.n_cameras == 2 and s.image_size == (1024, 768) and s.fps == 100.0
    assert s.duration_s == 1.2 and s.n_frames == 121 and s.bit_depth == 8
    assert s.focal_length_px == pytest.approx(1024 * 50 / 4)  # a 4 m space spans the width
    assert_allclose(frame_times_s(s)[[0, -1]], [0.0, 1.2], atol=1e-12)
    assert s.dist == (-2.0, 0.0, 0.0, 0.0, 0.0)
    assert SynthSettings(k1=0.0).dist == ()
    # A shorter trial films the start of the 1.2 s turn; the turn can be faster.
    assert (
        SynthSettings(duration_s=0.3).n_frames == 31 and SynthSettings(duration_s=0.3).turn_duration_s == 1.2
    )
    assert SynthSettings(duration_s=0.3, turn_duration_s=0.3).n_frames == 31


def test_cameras_stand_around_the_circle():
    s = SynthSettings(n_cameras=4, angle_deg=60.0, azimuth_deg=10.0, distance_m=30.0, height_m=2.0)
    cams = build_cameras(s)
    assert [c.name for c in cams] == ["A", "B", "C", "D"]
    for c, cam in enumerate(cams):
        assert isinstance(cam, Camera)
        centre = cam.center_m
        # Placed by construction: rounding only.
        assert_allclose(np.hypot(*centre[:2]), 30.0, atol=1e-9)
        assert_allclose(centre[2], 2.0, atol=1e-9)
        azimuth = math.degrees(math.atan2(centre[1], centre[0]))
        assert_allclose((azimuth - 10.0 - 60.0 * c + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
        # The target is on the optical axis: it projects to the principal point
        # (distortion is zero there).
        assert_allclose(project([0.0, 0.0, 1.0], cam), [511.5, 383.5], atol=1e-6)
    axes = np.array([cam.R[2, :2] / np.linalg.norm(cam.R[2, :2]) for cam in cams])
    angles = np.degrees(np.arccos(np.clip(np.sum(axes[1:] * axes[:-1], axis=1), -1, 1)))
    assert_allclose(angles, 60.0, atol=1e-9)  # between neighbouring optical axes, in plan view


def test_named_cameras_and_control_points():
    cams = build_cameras(SynthSettings(camera_names=("left", "right")))
    assert [c.name for c in cams] == ["left", "right"]
    p = control_points_m()
    assert p.shape == (18, 3) and len(control_point_names()) == 18
    # Not coplanar: the centred points span 3 dimensions.
    assert np.linalg.svd(p - p.mean(axis=0), compute_uv=False)[2] > 0.5
    assert np.all(np.hypot(p[:, 0], p[:, 1]) > 1.0675)  # outside the circle


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(n_cameras=1), "n_cameras"),
        (dict(angle_deg=0.0), "angle_deg"),
        (dict(n_cameras=3, angle_deg=180.0), "angle_deg"),
        (dict(distance_m=2.0), "distance_m"),
        (dict(height_m=-1.0), "height_m"),
        (dict(target_height_m=9.0), "target_height_m"),
        (dict(image_size=(8, 8)), "image_size"),
        (dict(focal_px=-5.0), "focal_px"),
        (dict(k1=-150.0), "k1"),
        (dict(fps=0.0), "fps"),
        (dict(duration_s=0.0), "duration_s"),
        (dict(duration_s=0.001), "duration_s"),
        (dict(duration_s=1.5), "duration_s"),
        (dict(turn_duration_s=0.0), "turn_duration_s"),
        (dict(marker_radius_m=0.0), "marker_radius_m"),
        (dict(noise_sigma=-1.0), "noise_sigma"),
        (dict(blur_sigma_px=-0.5), "blur_sigma_px"),
        (dict(brightness_drift=0.9), "brightness_drift"),
        (dict(bit_depth=12), "bit_depth"),
        (dict(seed=-3), "seed"),
        (dict(camera_names=("A", "A")), "camera_names"),
        (dict(camera_names=("A",)), "camera_names"),
        (dict(camera_names=("A", "b/c")), "camera_names"),
        (dict(roll_deg=float("nan")), "roll_deg"),
    ],
)
def test_bad_settings_raise_value_error_naming_the_parameter(changes, match):
    with pytest.raises(ValueError, match=match):
        SynthSettings(**changes)


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(n_cameras=2.0), "n_cameras"),
        (dict(image_size=(64.0, 48.0)), "image_size"),
        (dict(fps="100"), "fps"),
        (dict(seed=1.5), "seed"),
    ],
)
def test_bad_setting_types_raise_type_error(changes, match):
    with pytest.raises(TypeError, match=match):
        SynthSettings(**changes)


def test_bad_trial_arguments(tmp_path):
    with pytest.raises(TypeError, match="settings"):
        render_synthetic_trial(tmp_path, settings={"fps": 10})
    with pytest.raises(TypeError, match="progress"):
        render_synthetic_trial(tmp_path, SMALL, progress=3)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="out_dir"):
        render_synthetic_trial(tmp_path / "file", SMALL)


# --- the trial folder ---------------------------------------------------------------------
def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_trial_writes_every_file_with_the_right_shapes(small_trial):
    out, trial, done = small_trial
    C, T, K, P = 3, SMALL.n_frames, len(LANDMARKS), 18
    assert T == 5 and done == list(range(1, T + 1))
    assert isinstance(trial, SynthTrial)
    assert trial.camera_names == ("A", "B", "C") and trial.landmarks == LANDMARKS
    assert trial.n_frames == T and trial.fps == 25.0 and trial.image_size == (128, 96)
    assert trial.frame_dirs == ("frames/A", "frames/B", "frames/C")
    assert trial.out_dir == out.resolve()
    assert not (out / "trial.toml").exists() and not (out / "calibration.toml").exists()
    for c in range(C):
        files = sorted((out / trial.frame_dirs[c]).iterdir())
        assert [f.name for f in files] == [FRAME_NAME_FORMAT.format(i) for i in range(T)]
        img = cv2.imread(str(trial.frame_path(c, T - 1)), cv2.IMREAD_UNCHANGED)
        assert img.shape == (96, 128) and img.dtype == np.uint16
        cal = cv2.imread(str(out / trial.calibration_images[c]), cv2.IMREAD_UNCHANGED)
        assert cal.shape == (96, 128) and cal.dtype == np.uint16
    with np.load(out / "truth" / "truth.npz", allow_pickle=False) as z:
        shapes = {k: z[k].shape for k in z.files}
        assert shapes["time_s"] == (T,)
        for key in ("positions_m", "velocities_m_s", "accelerations_m_s2"):
            assert shapes[key] == (T, K, 3)
        assert shapes["points2d_px"] == (C, T, K, 2)
        assert shapes["visible"] == (C, T, K) and z["visible"].dtype == bool
        assert shapes["exposure"] == (C, T, K) and shapes["marker_radius_px"] == (C, T, K)
        assert tuple(z["landmarks"]) == LANDMARKS and tuple(z["cameras"]) == ("A", "B", "C")
        assert shapes["control_points_m"] == (P, 3) and shapes["control_points_px"] == (C, P, 2)
        assert float(z["fps"]) == 25.0 and z["fps"].shape == ()
        # The truth is the truth: the analytic motion and its true projections.
        # The start of the 1.2 s turn.
        x, v, a = body_motion(frame_times_s(SMALL))
        assert_allclose(z["positions_m"], x, rtol=0, atol=0)
        assert_allclose(z["velocities_m_s"], v, rtol=0, atol=0)
        assert_allclose(z["accelerations_m_s2"], a, rtol=0, atol=0)
        for c, cam in enumerate(trial.cameras):
            assert_allclose(z["points2d_px"][c], project(x, cam), rtol=0, atol=0)
            assert_allclose(z["control_points_px"][c], project(control_points_m(), cam), rtol=0, atol=0)
        assert np.array_equal(z["visible"], z["exposure"] >= VISIBLE_EXPOSURE)
        assert z["visible"].any()
        truth = {k: z[k] for k in z.files}
    rows = _rows(out / "truth" / "points3d.csv")
    assert len(rows) == T * K
    assert list(rows[0]) == [
        "frame",
        "time_s",
        "landmark",
        "x_m",
        "y_m",
        "z_m",
        "vx_m_s",
        "vy_m_s",
        "vz_m_s",
        "ax_m_s2",
        "ay_m_s2",
        "az_m_s2",
    ]
    r = rows[K * 2 + 5]  # frame 2, landmark 5
    assert (r["frame"], r["landmark"]) == ("2", LANDMARKS[5])
    # Written with 9 decimals: within 5e-10 of the arrays.
    assert_allclose(
        [float(r[k]) for k in ("x_m", "vy_m_s", "az_m_s2")],
        [
            truth["positions_m"][2, 5, 0],
            truth["velocities_m_s"][2, 5, 1],
            truth["accelerations_m_s2"][2, 5, 2],
        ],
        rtol=0,
        atol=5e-10,
    )
    rows = _rows(out / "truth" / "points2d.csv")
    assert len(rows) == C * T * K
    assert list(rows[0])[:6] == ["camera", "frame", "landmark", "x_px", "y_px", "visible"]
    r = rows[(1 * T + 3) * K + 7]  # camera B, frame 3, landmark 7
    assert (r["camera"], r["frame"], r["landmark"]) == ("B", "3", LANDMARKS[7])
    assert_allclose([float(r["x_px"]), float(r["y_px"])], truth["points2d_px"][1, 3, 7], atol=5e-7)
    assert int(r["visible"]) == int(truth["visible"][1, 3, 7])
    rows = _rows(out / "truth" / "control_points.csv")
    assert len(rows) == P and list(rows[0]) == ["point", "x_m", "y_m", "z_m"]
    rows = _rows(out / "truth" / "control_clicks.csv")
    assert len(rows) == C * P and list(rows[0]) == ["camera", "point", "x_px", "y_px"]


def test_trial_is_deterministic_from_the_seed(small_trial, tmp_path):
    out, trial, _ = small_trial
    again = render_synthetic_trial(tmp_path / "again", SMALL)
    other = render_synthetic_trial(tmp_path / "other", SMALL.replace(seed=7))
    for c in range(3):
        for f in range(SMALL.n_frames):
            a = (out / trial.frame_dirs[c] / FRAME_NAME_FORMAT.format(f)).read_bytes()
            assert a == again.frame_path(c, f).read_bytes()
            assert a != other.frame_path(c, f).read_bytes()


def test_eight_bit_frames_and_rerendering_into_the_same_folder(tmp_path):
    s = SynthSettings(image_size=(64, 48), fps=10.0, duration_s=0.3)
    render_synthetic_trial(tmp_path, s)
    (tmp_path / "frames" / "A" / "notes.txt").write_text("kept")
    trial = render_synthetic_trial(tmp_path, s.replace(duration_s=0.1))  # fewer frames
    img = cv2.imread(str(trial.frame_path(0, 1)), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint8 and img.shape == (48, 64)
    # The frames of the longer trial are gone; other files are left alone.
    names = sorted(p.name for p in (tmp_path / "frames" / "A").iterdir())
    assert names == ["frame_00000.png", "frame_00001.png", "notes.txt"]
