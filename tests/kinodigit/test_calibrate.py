"""``kinodigit calibrate`` on the small synthetic trial: outputs, figures, and bad input."""

import json

import numpy as np
import pytest

from calib import (
    read_calibration,
    read_circle_clicks,
    read_control_clicks,
    read_control_points,
)
from kinodigit.calibrate import calibrate_trial
from kinodigit.cli import main
from kinodigit.trial import TrialError, read_trial


def test_synthetic_trial_has_calibration_inputs(small_trial):
    names, pts = read_control_points(small_trial / "control_points.csv")
    truth_names, truth_pts = read_control_points(small_trial / "truth" / "control_points.csv")
    assert names == truth_names
    np.testing.assert_allclose(pts, truth_pts, atol=1e-9)  # truth CSV is written with 9 decimals
    clicks = read_control_clicks(small_trial / "control_clicks.csv", points=names)
    true_clicks = read_control_clicks(small_trial / "truth" / "control_clicks.csv")
    assert list(clicks) == ["A", "B"]
    for cam, (n, xy) in clicks.items():
        tn, txy = true_clicks[cam]
        idx = [tn.index(p) for p in n]
        d = xy - txy[idx]
        # simulated operator: 0.5 px per axis around the truth (18 points: loose 3-sigma band)
        assert 0.25 < np.sqrt(np.mean(d**2)) < 0.8
    rims = read_circle_clicks(small_trial / "circle_clicks.csv")
    assert list(rims) == ["A", "B"] and all(12 <= len(v) <= 20 for v in rims.values())


def test_cli_calibrate_dlt(small_trial, capsys):
    before = (small_trial / "calibration.toml").read_bytes()
    code = main(["-q", "calibrate", str(small_trial)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "camera A: dlt+refine" in out and "worst point" in out
    assert (small_trial / "calibration.previous.toml").read_bytes() == before  # nothing computed is lost
    truth = read_calibration(small_trial / "truth" / "cameras.toml")
    est = read_calibration(small_trial / "calibration.toml")
    assert [c.name for c in est] == ["A", "B"]
    for t, e in zip(truth, est):
        # 50 m with a 512 px image (the points span ~380 px), 18 clicks at 0.5 px: the depth-focal
        # trade-off leaves a few per cent of the distance (Monte Carlo in benchmarks/bench_calibration.py)
        assert np.linalg.norm(e.center_m - t.center_m) < 0.1 * np.linalg.norm(t.center_m)
        assert abs(e.fx_px / t.fx_px - 1) < 0.1
    report = json.loads((small_trial / "out" / "calibration_report.json").read_text())
    assert report["format_version"] == 1 and report["method"] == "dlt"
    cam = report["cameras"][0]
    assert len(cam["points"]) == 18 and cam["worst_point"] in {p["point"] for p in cam["points"]}
    assert "rim_rms_px" in cam["checks"]["circle"]
    text = (small_trial / "out" / "calibration_report.txt").read_text()
    assert "camera B (dlt+refine)" in text and "leave-one-out" in text


def test_pnp_and_circle_with_true_intrinsics(small_trial):
    truth = read_calibration(small_trial / "truth" / "cameras.toml")
    res = calibrate_trial(small_trial, method="pnp", leave_one_out_check=False)
    for t, e in zip(truth, res.cameras):
        # known intrinsics: PnP centre within 0.5 % of 50 m
        assert np.linalg.norm(e.center_m - t.center_m) < 0.005 * np.linalg.norm(t.center_m)
    res = calibrate_trial(small_trial, method="circle", rim_image="none")
    for t, e, r in zip(truth, res.cameras, res.reports):
        # the circle fixes height and distance (not the azimuth); at 50 m in a 512 px image the
        # ellipse is 270 x 8 px, so 16 clicks at 0.5 px leave ~1 % scale error (RMS)
        assert abs(np.linalg.norm(e.center_m) / np.linalg.norm(t.center_m) - 1) < 0.05
        assert abs(e.center_m[2] - t.center_m[2]) < 0.2
        assert r.checks["circle"]["rim_source"] == "clicks"
        assert r.method == "circle+common"  # control_clicks.csv relates the cameras
    # the two cameras related by the control clicks (positions unused): their distance apart as in truth,
    # within the circle's scale error (~1 % at 50 m with 16 clicks, see above)
    gap = np.linalg.norm(res.cameras[0].center_m - res.cameras[1].center_m)
    assert abs(gap / np.linalg.norm(truth[0].center_m - truth[1].center_m) - 1) < 0.05
    assert not any("circle only" in w for w in res.warnings)
    lines = (small_trial / "control_clicks.csv").read_text().splitlines()
    (small_trial / "control_clicks.csv").write_text("\n".join(lines[:1] + [x for x in lines[1:] if x.startswith("A,")]
                                                               + [x for x in lines[1:] if x.startswith("B,")][:2]) + "\n")
    res = calibrate_trial(small_trial, method="circle", rim_image="none")
    # too few common points: each camera posed alone, and the report says why
    assert any("2 points in common with camera 'A', need 4" in w for w in res.warnings)
    assert any("circle only" in w for w in res.warnings) and res.reports[0].method == "circle"
    (small_trial / "control_clicks.csv").unlink()
    res = calibrate_trial(small_trial, method="circle", rim_image="none")
    assert any("circle only" in w for w in res.warnings) and res.reports[0].method == "circle"


def test_circle_with_rim_found_in_the_image(small_trial):
    truth = read_calibration(small_trial / "truth" / "cameras.toml")
    auto = calibrate_trial(small_trial, method="circle")  # calibration_images/<camera>.png are there
    frame0 = calibrate_trial(small_trial, method="circle", rim_image="frame0")
    for k, t in enumerate(truth):
        fig = auto.reports[k].checks["circle"]
        assert fig["rim_source"].endswith(f"calibration_images/{t.name}.png")
        assert fig["rim_points_found"] > 100 and fig["rim_edge_rms_px"] < 0.5
        assert frame0.reports[k].checks["circle"]["rim_source"].endswith("frame 0")
        err = [abs(np.linalg.norm(r.cameras[k].center_m) / np.linalg.norm(t.center_m) - 1) for r in (auto, frame0)]
        # the 8 px tall ellipse: ~150 edge points instead of 16 clicks; measured 0.6-0.7 % against 0.8-1.1 %
        # from the clicks (the benchmark's Monte Carlo at 20 and 50 m: benchmarks/results/calibration.md)
        assert err[0] < 0.01 and err[1] < 0.015
    text = auto.report_text()
    assert "circle rim points found" in text
    with pytest.raises(TrialError, match="nowhere/A.png: no such file"):
        calibrate_trial(small_trial, method="circle", rim_image=str(small_trial / "nowhere"))


def _append(path, line):
    with open(path, "a") as fh:
        fh.write(line)


@pytest.mark.parametrize(
    "breakit, match",
    [
        (lambda t: _append(t / "control_clicks.csv", "A,Q99,10.0,10.0\n"), "point 'Q99' is not in control_points.csv"),
        (lambda t: _append(t / "control_clicks.csv", "Z,P01,10.0,10.0\n"), "cameras Z are not in trial.toml"),
        (lambda t: _append(t / "control_clicks.csv", "A,P01,10.0,10.0\n"), "clicked twice"),
        (lambda t: _append(t / "control_points.csv", "P99,1.0,abc,0.0\n"), "y_m: expected a number"),
        (lambda t: (t / "control_clicks.csv").write_text(
            "camera,point,x_px,y_px\n" + "".join(f"A,P0{k},{100 + k},{100 + 2 * k}\n" for k in range(5))),
         "at least 6 control points"),
        (lambda t: (t / "circle_clicks.csv").write_text("camera,x_px,y_px\nA,1,2\nA,3,4\nB,1,1\n"), "at least 5 points"),
    ],
)
def test_bad_input_exits_2(small_trial, capsys, breakit, match):
    breakit(small_trial)
    method = "circle" if "at least 5 points" in match else "auto"
    before = (small_trial / "calibration.toml").read_bytes()
    code = main(["-q", "calibrate", str(small_trial), "--method", method])
    _, err = capsys.readouterr()
    assert code == 2
    import re

    assert re.search(match, err), err
    assert (small_trial / "calibration.toml").read_bytes() == before  # nothing written on failure
    assert not (small_trial / "calibration.previous.toml").exists()


def test_missing_inputs(small_trial):
    (small_trial / "control_points.csv").unlink()
    (small_trial / "circle_clicks.csv").unlink()
    with pytest.raises(TrialError, match="circle_clicks.csv: no such file"):
        calibrate_trial(small_trial)
    with pytest.raises(TrialError, match="method dlt needs control_points.csv"):
        calibrate_trial(small_trial, method="dlt")
    with pytest.raises(TrialError, match="method"):
        calibrate_trial(small_trial, method="magic")


def test_checkerboard_then_pnp(small_trial, capsys):
    import cv2

    from vision.synth import checkerboard_poses, render_checkerboards

    truth = read_calibration(small_trial / "truth" / "cameras.toml")
    # the trial's 6400 px lens sees a 1 cm-square board 2 m away as ~320 px wide; both cameras have the
    # same lens, so one set of 5 views serves both
    poses = checkerboard_poses(truth[0], 5, distance_m=2.0, square_m=0.01, seed=2)
    images, _ = render_checkerboards(truth[0], poses, supersample=1, square_m=0.01, seed=2)
    for cam in truth:
        d = small_trial / "boards" / cam.name
        d.mkdir(parents=True)
        for k, img in enumerate(images):
            cv2.imwrite(str(d / f"v{k}.png"), img)
    code = main(["-q", "calibrate", str(small_trial), "--checkerboard", str(small_trial / "boards"),
                 "--square-m", "0.01", "--no-leave-one-out"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "camera A: pnp" in out
    report = json.loads((small_trial / "out" / "calibration_report.json").read_text())
    assert report["method"] == "pnp" and "rms_px" in report["cameras"][0]["checks"]["lens"]
    with pytest.raises(TrialError, match="no such folder"):
        calibrate_trial(small_trial, checkerboard=small_trial / "nowhere")


def test_bundle_with_tracks(small_trial, capsys):
    from kinodigit import load_truth
    from kinodigit.tracks_io import write_tracks2d

    truth = load_truth(small_trial)
    spec = read_trial(small_trial)
    rng = np.random.default_rng(4)
    xy = truth.points2d_px + rng.normal(0, 0.3, truth.points2d_px.shape)
    shape = xy.shape[:3]
    (small_trial / "out").mkdir(exist_ok=True)
    write_tracks2d(small_trial / "out" / "tracks2d.csv", spec, xy, np.ones(shape), np.full(shape, 0.3),
                   np.full(shape, 3, np.int8))
    res = calibrate_trial(small_trial, method="pnp", bundle=True, bundle_every=10, leave_one_out_check=False)
    for r in res.reports:
        b = r.checks["bundle"]
        assert r.method == "pnp+bundle"
        assert b["rms_after_px"] <= b["rms_before_px"] + 1e-9  # least squares never worsens its own cost much
        assert b["observations"] > 18
    truth_cams = read_calibration(small_trial / "truth" / "cameras.toml")
    for t, e in zip(truth_cams, res.cameras):
        # known intrinsics, 50 m: within 0.5 % of the distance (as PnP alone)
        assert np.linalg.norm(e.center_m - t.center_m) < 0.005 * np.linalg.norm(t.center_m)
    colmap = calibrate_trial(small_trial, method="pnp", bundle=True, bundle_every=10, leave_one_out_check=False,
                             bundle_engine="pycolmap")
    for t, e, r in zip(truth_cams, colmap.cameras, colmap.reports):
        assert r.checks["bundle"]["engine"] == "pycolmap"
        assert np.linalg.norm(e.center_m - t.center_m) < 0.005 * np.linalg.norm(t.center_m)  # as scipy's
    with pytest.raises(TrialError, match="needs control points"):
        calibrate_trial(small_trial, method="circle", bundle=True)
    (small_trial / "out" / "tracks2d.csv").unlink()
    with pytest.raises(TrialError, match="run kinodigit run first"):
        calibrate_trial(small_trial, method="pnp", bundle=True)


def test_use_circle_in_dlt(small_trial, capsys):
    code = main(["-q", "calibrate", str(small_trial), "--use-circle", "--no-leave-one-out"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "camera A: dlt+refine+circle" in out
    truth = read_calibration(small_trial / "truth" / "cameras.toml")
    est = read_calibration(small_trial / "calibration.toml")
    for t, e in zip(truth, est):
        # as test_cli_calibrate_dlt, with 20 rim clicks more
        assert np.linalg.norm(e.center_m - t.center_m) < 0.1 * np.linalg.norm(t.center_m)
