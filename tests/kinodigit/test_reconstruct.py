"""reconstruct(): sigma-scaled outlier views, covariance, smoother choices, summary and files."""

import csv
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, project
from kinematics import body_com, load_segment_table
from kinodigit.reconstruct import reconstruct, reconstruction_summary, write_reconstruction
from kinodigit.settings import RunSettings, settings_from_dict
from kinodigit import CameraSource, TrialSpec
from vision.synth import LANDMARKS, SynthSettings, body_motion, build_cameras, frame_times_s

SCENE = SynthSettings(n_cameras=3, angle_deg=120.0, image_size=(1024, 768), duration_s=0.4)


@pytest.fixture(scope="module")
def scene():
    cams = build_cameras(SCENE)
    t = frame_times_s(SCENE)
    X, V, A = body_motion(t)
    px = np.stack([project(X, c) for c in cams])  # every landmark in every view (no occlusion)
    return cams, X, V, A, px


def _run(scene, tracks, **kw):
    cams = scene[0]
    status = np.where(np.isfinite(tracks).all(-1), Status.TRACKED, Status.MISSING).astype(np.int8)
    return reconstruct(tracks, status, cams, fps=SCENE.fps, landmarks=LANDMARKS, **kw)


def test_sigma_scaled_outlier_view_is_rejected(scene):
    cams, X, _, _, px = scene
    tracks = px.copy()
    tracks[1, 10, 4] += (4.0, 3.0)  # a 5 px mistake in camera 1
    tracks[1, 20, 4] += (4.0, 3.0)  # the same, where the tracker says it is unsure
    sigma = np.full(px.shape[:-1], 0.2)
    sigma[1, 20, 4] = 5.0
    rec = _run(scene, tracks, sigma_px=sigma, settings=settings_from_dict({"reconstruction": {"max_gap_s": 0.0}}))
    assert rec.rejected[1, 10, 4] and not rec.rejected[:, 20, 4].any()
    assert rec.rejected.sum() == 1 and rec.n_used[10, 4] == 2
    assert_allclose(rec.raw_m[10, 4], X[10, 4], atol=1e-9)  # the two good views are exact
    summary = reconstruction_summary(rec)
    assert summary["outlier_views_rejected"] == 1


def test_covariance_is_carried_to_the_com(scene):
    cams, X, V, A, px = scene
    rng = np.random.default_rng(0)
    sig = 0.3
    tracks = px + rng.normal(0, sig, px.shape)
    rec = _run(scene, tracks, sigma_px=np.full(px.shape[:-1], sig), settings=settings_from_dict({"smoothing": {"method": "butterworth", "cutoff_hz": 12.0}}))
    s3 = np.sqrt(np.trace(rec.raw_cov_m2, axis1=-2, axis2=-1))
    err = np.linalg.norm(rec.raw_m - X, axis=-1)
    # raw 3-D error vs the propagated sigma over 1900 points: within 20 %
    assert 0.8 < np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(s3**2)) < 1.2
    assert rec.com_state_cov.shape == (len(X), 9, 9)
    com_sigma = np.sqrt(np.trace(rec.com_state_cov[:, :3, :3], axis1=-2, axis2=-1))
    assert np.all(com_sigma < np.median(s3))  # averaging over ~20 landmarks shrinks it


@pytest.mark.parametrize("settings", [
    RunSettings(),
    settings_from_dict({"smoothing": {"method": "butterworth", "cutoff_hz": 15.0}}),
    settings_from_dict({"smoothing": {"method": "auto"}}),
    settings_from_dict({"smoothing": {"method": "gram", "gram_window": 7, "gram_polyorder": 3}}),
    settings_from_dict({"smoothing": {"method": "spline"}}),
    settings_from_dict({"smoothing": {"method": "butterworth", "cutoff_hz": 15.0, "space": "2d"}}),
    settings_from_dict({"body": {"model": "dempster"}, "reconstruction": {"triangulation": "linear"}}),
], ids=["quintic", "butterworth", "auto", "gram", "spline", "2d", "dempster-linear"])
def test_every_smoother_gives_the_com_of_exact_data(scene, settings):
    cams, X, V, A, px = scene
    rec = _run(scene, px, settings=settings)
    table = load_segment_table(sex="male", model=settings.body.model or "deleva")  # empty: the default model
    com = body_com(X, LANDMARKS, table)
    # smoothing exact data of a smooth turn moves the CoM by well under a millimetre (measured < 0.3 mm)
    assert np.nanmax(np.linalg.norm(rec.com_m - com, axis=-1)) < 2e-3
    assert np.isfinite(rec.com_m).all() and rec.smoother


def test_files_and_summary(scene, tmp_path):
    cams, X, _, _, px = scene
    rng = np.random.default_rng(1)
    tracks = px + rng.normal(0, 0.2, px.shape)
    tracks[0, 5:8, 3] = np.nan  # seen by two cameras only there
    tracks[:, 12:14, 2] = np.nan  # lost in every view: filled
    rec = _run(scene, tracks, settings=settings_from_dict({"body": {"release_landmark": "r_hand"}}))
    assert (rec.status3d[12:14, 2] == Status.INTERPOLATED).all() and rec.interpolated[12:14, 2].all()
    spec = TrialSpec(name="t", fps=SCENE.fps, landmarks=tuple(LANDMARKS),
                     cameras=tuple(CameraSource(c.name, "frames/" + c.name) for c in cams))
    paths = write_reconstruction(tmp_path, spec, rec)
    rows = list(csv.DictReader(paths[0].read_text().splitlines()))
    for col in ("sigma_m", "cov_xx_m2", "cov_yz_m2", "sigma_s_m", "sigma_v_m_s", "sigma_a_m_s2", "n_used", "chi2", "consistent"):
        assert col in rows[0]
    r = next(r for r in rows if r["frame"] == "12" and r["landmark"] == LANDMARKS[2])
    assert r["status"] == "interpolated" and float(r["sigma_m"]) > 0
    # the state covariance is kept in float32: its sigmas are written with float32's shortest digits, and read
    # back they are the float32 numbers exactly
    assert rec.state_cov.dtype == np.float32
    s_s = np.sqrt(np.trace(rec.state_cov[..., :3, :3], axis1=-2, axis2=-1))
    t, k = 12, 2
    digits = r["sigma_s_m"].split("e")[0].replace(".", "").lstrip("0")
    assert np.float32(r["sigma_s_m"]) == s_s[t, k] and len(digits) <= 9  # float64's repr would give 16-17
    kin = list(csv.DictReader(paths[1].read_text().splitlines()))
    assert {"com_sigma_m", "com_at_m_s2", "com_an_m_s2", "com_radius_m", "r_knee_deg", "r_knee_sigma_deg"} <= set(kin[0])
    from kinematics import joint_angle
    k = [LANDMARKS.index(n) for n in ("r_hip", "r_knee", "r_ankle")]
    true_knee = joint_angle(X[:, k[0]], X[:, k[1]], X[:, k[2]])[0]
    got = np.array([float(r["r_knee_deg"]) for r in kin])
    sig = np.array([float(r["r_knee_sigma_deg"]) for r in kin])
    # 0.2 px noise: the knee angle within a degree, and its propagated sigma of that order
    assert np.nanmax(np.abs(got - true_knee)[5:-5]) < 1.0 and 0.0 < np.median(sig) < 1.0
    summary = json.loads(json.dumps(reconstruction_summary(rec)))
    assert summary["smoother"]["method"] == "quintic spline"
    assert "r_forearm" in summary["segment_lengths"] and summary["release"]["frame"] >= 0


def test_bad_sigma_shape(scene):
    with pytest.raises(ValueError, match="sigma_px"):
        _run(scene, scene[4], sigma_px=np.ones((2, 3)))
    with pytest.raises(ValueError, match="release_landmark"):
        _run(scene, scene[4], settings=settings_from_dict({"body": {"release_landmark": "javelin"}}))


def test_two_disagreeing_views_are_dropped_and_bridged(scene):
    cams, X, _, _, px = scene
    tracks = px.copy()
    tracks[2, 8:13, 6] = np.nan  # landmark 6 seen by two cameras in frames 8-12
    tracks[1, 10, 6] += (0.0, 6.0)  # and wrong in one of them at frame 10 (across the epipolar line:
    # the cameras are level, so a horizontal error would be undetectable with two views)
    rec = _run(scene, tracks, sigma_px=np.full(px.shape[:-1], 0.2), settings=settings_from_dict({"reconstruction": {"max_gap_s": 0.03}}))
    assert rec.status3d[10, 6] == Status.INTERPOLATED and rec.interpolated[10, 6]
    assert_allclose(rec.raw_m[10, 6], X[10, 6], atol=1e-3)  # the cubic bridge of a smooth 10 ms gap
    kept = _run(scene, tracks, sigma_px=np.full(px.shape[:-1], 0.2), settings=settings_from_dict({"reconstruction": {"drop_inconsistent": False}}))
    assert not kept.consistent[10, 6] and np.linalg.norm(kept.raw_m[10, 6] - X[10, 6]) > 0.01


def test_underestimated_sigma_is_found_and_rescaled(scene):
    cams, X, _, _, px = scene
    rng = np.random.default_rng(4)
    tracks = px + rng.normal(0, 0.6, px.shape)
    claimed = np.full(px.shape[:-1], 0.2)  # 3x too small
    rec = _run(scene, tracks, sigma_px=claimed, settings=settings_from_dict({"reconstruction": {"max_gap_s": 0.0}}))
    assert any("scaled by" in n for n in rec.notes)
    assert rec.rejected.sum() < 0.01 * rec.rejected[0].size  # not a flood of false rejections
    s3 = np.sqrt(np.trace(rec.raw_cov_m2, axis1=-2, axis2=-1))
    err = np.linalg.norm(rec.raw_m - X, axis=-1)
    # the rescaled covariance describes the real error again (within 25 %)
    assert 0.75 < np.sqrt(np.nanmean(err**2)) / np.sqrt(np.nanmean(s3**2)) < 1.25


def test_triangulating_in_chunks_changes_nothing(scene, monkeypatch):
    """Long trials are triangulated a chunk of points at a time (bounded memory): the same result."""
    import importlib

    R = importlib.import_module("kinodigit.reconstruct")
    rng = np.random.default_rng(3)
    tracks = scene[4] + rng.normal(0.0, 0.3, scene[4].shape)
    tracks[1, 10, 4] += (4.0, 3.0)  # an outlier view, rejected in whichever chunk it falls
    whole = _run(scene, tracks, sigma_px=np.full(tracks.shape[:-1], 0.3))
    monkeypatch.setattr(R, "_TRIANGULATE_CHUNK", 97)  # chunks that split frames
    chunked = _run(scene, tracks, sigma_px=np.full(tracks.shape[:-1], 0.3))
    np.testing.assert_array_equal(chunked.rejected, whole.rejected)
    for name, rtol in (("raw_m", 1e-9), ("points_m", 1e-9), ("reproj_px", 1e-6), ("raw_cov_m2", 1e-6)):
        a, b = getattr(chunked, name), getattr(whole, name)
        # the same arithmetic on shorter arrays: round-off, and the robust refinement stopping one
        # iteration apart at its convergence tolerance (1e-9 m in position, ~1e-7 in its covariance)
        assert_allclose(a, b, rtol=rtol, atol=rtol * 1e-3 * np.nanmax(np.abs(b)), err_msg=name)
