"""The pipeline on the small synthetic trial: stages after tracking by construction, the whole run measured."""

import json

import numpy as np
from numpy.testing import assert_allclose

from calib import Status, read_calibration
from kinematics import body_com, load_segment_table
from kinodigit import (
    evaluate_run,
    load_truth,
    read_trial,
    reconstruct,
    run_trial,
    write_outputs,
)
from kinodigit.settings import settings_from_dict


def test_reconstruct_from_true_projections(small_trial_template):
    """True 2-D points in, true 3-D out: triangulation exact, smoothing and derivatives close."""
    folder = small_trial_template
    truth = load_truth(folder)
    spec = read_trial(folder)
    cameras = read_calibration(folder / "calibration.toml")
    tracks = np.where(truth.visible[..., None], truth.points2d_px, np.nan)
    status = np.where(truth.visible, Status.TRACKED, Status.MISSING).astype(np.int8)
    rec = reconstruct(tracks, status, cameras, fps=spec.fps, landmarks=spec.landmarks,
                      settings=settings_from_dict({"reconstruction": {"max_gap_s": 0.0}}))
    seen2 = truth.visible.sum(axis=0) >= 2
    # exact projections through exact cameras: triangulation is exact to rounding (acceptance: 1e-6 m)
    assert_allclose(rec.raw_m[seen2], truth.positions_m[seen2], atol=1e-6)
    assert np.isnan(rec.raw_m[~seen2]).all()
    assert (rec.status3d[seen2] == Status.TRACKED).all() and (rec.status3d[~seen2] == Status.MISSING).all()
    assert np.nanmax(rec.ray_gap_m) < 1e-6 and np.nanmax(rec.reproj_px) < 1e-6


def test_reconstruct_gap_filling_and_com(small_trial_template):
    """Occlusion gaps filled (and flagged), then the CoM chain: smoothing of exact data costs little."""
    folder = small_trial_template
    truth = load_truth(folder)
    spec = read_trial(folder)
    cameras = read_calibration(folder / "calibration.toml")
    status = np.full(truth.visible.shape, Status.TRACKED, dtype=np.int8)
    tracks = truth.points2d_px.copy()
    tracks[0, 10:13, 4] = np.nan  # navel unseen by camera A for 3 frames
    status[0, 10:13, 4] = Status.LOST
    rec = reconstruct(tracks, status, cameras, fps=spec.fps, landmarks=spec.landmarks,
                      settings=settings_from_dict({"reconstruction": {"max_gap_s": 0.05}, "smoothing": {"cutoff_hz": 15.0}}))
    assert (rec.status3d[10:13, 4] == Status.INTERPOLATED).all()
    # cubic through 2+2 neighbours of a smooth 0.03 s gap: sub-millimetre
    assert_allclose(rec.raw_m[10:13, 4], truth.positions_m[10:13, 4], atol=1e-3)
    table = load_segment_table(sex="male")
    com_true = body_com(truth.positions_m, spec.landmarks, table)
    err_mm = 1000 * np.linalg.norm(rec.com_m - com_true, axis=-1)
    # a 15 Hz low-pass of a smooth turn moves the CoM by millimetres at most (measured ~0.3 mm)
    assert err_mm.max() < 3.0


def test_run_small_trial_end_to_end(small_trial):
    result = run_trial(small_trial)
    truth = load_truth(small_trial)
    ev = evaluate_run(result, truth)
    assert ev["rows"]["3-D smoothed (mm)"].n > 0
    good = np.isin(result.status2d, [Status.SEEDED, Status.TRACKED])
    err = np.linalg.norm(result.tracks_px - truth.points2d_px, axis=-1)[good]
    # measured 0.28 on this 0.3 s trial (2026-12-13); a tracker that loses more than a third regressed
    assert ev["lost_fraction"] < 0.35
    # samples the tracker calls good are close to the truth: the median within a pixel, and at most one more
    # than 2 px off (the gross-error bound of issue 3; measured 1 on this trial at 5ba816c: issue 20 is to
    # bring it to 0)
    assert np.median(err) < 1.0 and ev["unflagged_gross"] <= 1
    paths = write_outputs(small_trial, result)
    assert [p.name for p in paths] == ["tracks2d.csv", "tracks2d_aligned.csv", "points3d.csv", "kinematics.csv",
                                        "summary.json"]
    summary = json.loads((small_trial / "out" / "summary.json").read_text())
    assert summary["format_version"] == 1 and sum(summary["status_counts_2d"].values()) == good.size


def test_a_click_on_a_hidden_landmark_marked_estimated_is_a_position_not_a_template(small_trial):
    from kinodigit import Seed, read_tracks2d, write_seeds
    from kinodigit.simulated_operator import simulated_clicks

    truth = load_truth(small_trial)
    spec = read_trial(small_trial)
    # the first camera and landmark (trial order) hidden for a run of >= 4 frames with visible frames on both sides;
    # the operator clicks it in the middle of that run, where they cannot see it
    pick = None
    for c in range(truth.visible.shape[0]):
        for k in range(truth.visible.shape[2]):
            v = truth.visible[c, :, k]
            d = np.diff(np.r_[1, v.astype(np.int8), 1])
            for start, stop in zip(np.flatnonzero(d == -1), np.flatnonzero(d == 1)):
                if stop - start >= 4 and start > 0 and stop < v.size and pick is None:
                    pick = c, k, int((start + stop) // 2)
    assert pick is not None, "the small trial has no landmark hidden mid-trial"
    c, k, f = pick
    seeds = [s for s in simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=1)
             if (s.camera, s.landmark) != (c, k)]
    x, y = truth.points2d_px[c, f, k]
    seeds.append(Seed(c, f, k, float(x), float(y), status=int(Status.ESTIMATED)))
    write_seeds(small_trial, seeds, spec)
    result = run_trial(small_trial)
    st = result.status2d[c, :, k]
    assert st[f] == Status.ESTIMATED
    assert_allclose(result.tracks_px[c, f, k], (x, y), rtol=0, atol=1e-9)  # the estimate itself, as clicked
    assert result.sigma_px[c, f, k] == result.settings.tracking.template.estimated_sigma_px
    # the tracker followed nothing from the click: every other vouched-for sample of that landmark there is right.
    # Measured at d21cf5d (the pick is r_hip, camera 0, frame 18): the same click as a seed gave 6 vouched-for
    # samples 2-8.8 px off (the tracker followed what hides the hip); as an estimate, none
    err = np.linalg.norm(result.tracks_px[c, :, k] - truth.points2d_px[c, :, k], axis=-1)
    others = np.isin(st, [Status.SEEDED, Status.CORRECTED, Status.TRACKED])
    assert not (others & ~(err <= 2.0)).any(), err[others]
    # the estimate reaches 3-D with its status where another camera sees the landmark
    if np.isin(result.status2d[:, f, k], [Status.SEEDED, Status.CORRECTED, Status.TRACKED]).any():
        assert result.recon.status3d[f, k] == Status.ESTIMATED
    write_outputs(small_trial, result)
    _, _, _, back = read_tracks2d(small_trial / "out" / "tracks2d.csv", spec, result.tracks_px.shape[1])
    assert back[c, f, k] == Status.ESTIMATED
