"""``kinodigit calibrate --method board|wand`` and ``kinodigit calibrate-lens`` on rendered boards and a wand.

Truth by construction: the boards and the wand are rendered through known cameras (``vision.synth``), the
commands run as a user runs them, and what they write is compared with the cameras that made the images.
"""

import json

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calib import look_at_camera, parse_board_spec, project, read_calibration
from kinodigit.cli import main
from vision.synth import board_to_camera, render_checkerboards, render_wand, rig_board_poses, wand_motion

BOARD = parse_board_spec("checkerboard:8x5:0.05")  # odd + even: one corner order whatever the turn


def _cameras():
    """Two cameras 1.5 m from a board's volume, 480x360 px, barrel distortion."""
    return [look_at_camera(n, position_m=p, target_m=(0, 0, 1.0), image_size=(480, 360), focal_px=420,
                           dist=(k1, 0.0, 0, 0, 0)) for n, p, k1 in (("A", (0.6, -1.4, 1.2), -0.15),
                                                                      ("B", (-0.7, -1.3, 1.0), -0.08))]


def _write_trial(folder, cams):
    folder.mkdir(parents=True, exist_ok=True)
    lines = ['format_version = 1', 'name = "rig"', 'fps = 50.0', 'landmarks = ["a", "b"]']
    for c in cams:
        lines += ["", "[[cameras]]", f'name = "{c.name}"', f'frames = "frames/{c.name}"']
        (folder / "frames" / c.name).mkdir(parents=True, exist_ok=True)
    (folder / "trial.toml").write_text("\n".join(lines) + "\n")


def _relative_errors(est, truth):
    """Camera 1's pose relative to camera 0 against truth: centre error over the baseline, rotation error (deg)."""
    def rel(cams):
        R0, c0 = cams[0].R, cams[0].center_m
        return cams[1].R @ R0.T, R0 @ (cams[1].center_m - c0)
    (Re, ce), (Rt, ct) = rel(est), rel(truth)
    return float(np.linalg.norm(ce - ct) / np.linalg.norm(ct)), float(np.degrees(Rotation.from_matrix(Re @ Rt.T)
                                                                                    .magnitude()))


@pytest.fixture(scope="module")
def board_trial(tmp_path_factory):
    """A trial whose calibration/board/<camera>/ holds 20 synchronised frames of a checkerboard."""
    folder = tmp_path_factory.mktemp("board") / "trial"
    cams = _cameras()
    _write_trial(folder, cams)
    size = tuple(np.ptp(BOARD.object_points_m[:, :2], axis=0))
    poses = rig_board_poses(cams, 20, board_size_m=size, centre_m=(0, 0, 1.0), spread_m=0.25, seed=2, margin_px=15,
                            max_tilt_deg=50)  # tilted boards: the focal length is seen
    for cam in cams:
        images, _ = render_checkerboards(cam, [board_to_camera(cam, r, t) for r, t in poses],
                                         inner_corners=BOARD.inner_corners, square_m=BOARD.square_m, supersample=2,
                                         noise_sigma=1.0, seed=3)
        d = folder / "calibration" / "board" / cam.name
        d.mkdir(parents=True)
        for k, img in enumerate(images):
            cv2.imwrite(str(d / f"f{k:03d}.png"), img)
    return folder, cams, poses


def test_board_method_writes_the_rig(board_trial, capsys):
    folder, cams, poses = board_trial
    code = main(["-q", "calibrate", str(folder), "--method", "board", "--board", str(BOARD)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "camera A: board" in out
    est = read_calibration(folder / "calibration.toml")
    assert [c.name for c in est] == ["A", "B"]
    centre, rot = _relative_errors(est, cams)
    # 20 rendered boards of 40 corners, residuals 0.13 px RMS: measured 0.26 % of the baseline and 0.20 deg, the
    # free principal points (1 px off, 1/420 rad) dominating; tests/calib/test_rig_board.py has the acceptance
    # bounds at the noise they assume. Twice the measured: a wrong rig (a swapped corner order, a lost scale) is
    # degrees and per cent off
    assert centre < 6e-3 and rot < 0.4
    for e, t in zip(est, cams):
        assert abs(e.fx_px / t.fx_px - 1) < 5e-3  # the lenses estimated with the poses
        assert abs(e.dist[0] - t.dist[0]) < 0.02
    report = json.loads((folder / "out" / "calibration_report.json").read_text())
    assert report["format_version"] == 1 and report["method"] == "board"
    rig = report["rig"]
    # scale from the board: the corners triangulated through the written cameras, one square apart
    assert abs(rig["spacing_check"]["scale_error_percent"]) < 0.2
    assert rig["frames_used"] == 20 and len(rig["worst_views"]) > 0
    text = (folder / "out" / "calibration_report.txt").read_text()
    assert "triangulation check" in text and "world frame" in text


def test_board_method_bad_input(board_trial, tmp_path, capsys):
    folder, cams, _ = board_trial
    with pytest.raises(SystemExit) as exit_:  # argparse refuses the specification
        main(["-q", "calibrate", str(folder), "--method", "board", "--board", "checkerboard:8-5:0.05"])
    assert exit_.value.code == 2 and "expected COLSxROWS" in capsys.readouterr().err
    code = main(["-q", "calibrate", str(folder), "--method", "board", "--board", "checkerboard:7x5:0.05"])
    assert code == 2 and "looks the same after a half turn" in capsys.readouterr().err
    code = main(["-q", "calibrate", str(folder), "--method", "board"])
    assert code == 2 and "--method board needs --board SPEC" in capsys.readouterr().err
    # a board of another size is never found, and the message says how boards are counted
    code = main(["-q", "calibrate", str(folder), "--method", "board", "--board", "checkerboard:9x6:0.05", "--board-step", "5"])
    err = capsys.readouterr().err
    assert code == 2 and "camera 'A': the board checkerboard:9x6:0.05 was never found" in err
    assert "inner corners" in err
    empty = tmp_path / "empty"
    _write_trial(empty, cams)
    code = main(["-q", "calibrate", str(empty), "--method", "board", "--board", str(BOARD)])
    assert code == 2 and "calibration/board" in capsys.readouterr().err


def test_calibrate_lens_then_board_with_the_lens_held(board_trial, tmp_path, capsys):
    folder, cams, _ = board_trial
    lens = tmp_path / "A.toml"
    code = main(["-q", "calibrate-lens", str(folder / "calibration" / "board" / "A"), "--board", str(BOARD),
                 "--out", str(lens), "--camera", "A", "--principal-point", "centre"])
    out, err = capsys.readouterr()
    assert code == 0, err
    (got,) = read_calibration(lens)
    assert "format_version = 1" in lens.read_text()  # the format of calibration.toml, versioned
    # 20 views of a 40-corner board, one camera: the focal length within 1 % (the bound on real lenses;
    # measured 0.6 %), k1 within 0.02, the centre held
    assert abs(got.fx_px / cams[0].fx_px - 1) < 1e-2 and abs(got.dist[0] - cams[0].dist[0]) < 0.02
    assert (got.cx_px, got.cy_px) == (239.5, 179.5)
    # the board method holds a given lens
    code = main(["-q", "calibrate", str(folder), "--method", "board", "--board", str(BOARD), "--lens", f"A={lens}"])
    assert code == 0, capsys.readouterr().err
    est = read_calibration(folder / "calibration.toml")
    np.testing.assert_allclose(est[0].K, got.K)  # held as given
    assert est[0].dist == got.dist
    # bad input
    code = main(["-q", "calibrate-lens", str(tmp_path / "nowhere"), "--board", str(BOARD)])
    assert code == 2 and "no such file or folder" in capsys.readouterr().err
    code = main(["-q", "calibrate", str(folder), "--method", "board", "--board", str(BOARD), "--lens", f"Z={lens}"])
    assert code == 2 and "camera 'Z' is not in trial.toml" in capsys.readouterr().err


WAND_M = 0.4


@pytest.fixture(scope="module")
def wand_trial(tmp_path_factory):
    """A trial with a wand rendered through three cameras, the lenses known, its ends clicked every 25 frames.

    The wand points at a camera now and then (its ends a few pixels apart there): the tracker loses it and a
    user clicks it again where it is clear, as here (the first frame of every 25 with the ends 25 px apart).
    """
    folder = tmp_path_factory.mktemp("wand") / "trial"
    cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1.0), image_size=(480, 360), focal_px=420)
            for n, p in (("A", (3.0, -1.5, 1.4)), ("B", (-2.8, -2.0, 1.2)), ("C", (0.3, 3.2, 1.8)))]
    _write_trial(folder, cams)
    ends = wand_motion(150, centre_m=(0, 0, 1.0), extent_m=(0.6, 0.6, 0.4), length_m=WAND_M, turns=1.0, seed=3)
    rows = ["camera,frame,end,x_px,y_px"]
    for cam in cams:
        frames = render_wand(cam, ends, marker_radius_m=0.03, seed=1)  # ~3.5 px markers
        d = folder / "calibration" / "wand" / cam.name
        d.mkdir(parents=True)
        for k, img in enumerate(frames):
            cv2.imwrite(str(d / f"f{k:03d}.png"), img)
        px = project(ends.reshape(-1, 3), cam).reshape(-1, 2, 2)
        sep = np.linalg.norm(px[:, 0] - px[:, 1], axis=-1)
        for t0 in range(0, len(ends), 25):
            t = t0 + int(np.argmax(sep[t0:t0 + 25] > 25))
            for e, xy in zip("ab", px[t]):
                rows.append(f"{cam.name},{t},{e},{xy[0] + 0.3:.3f},{xy[1] - 0.2:.3f}")  # a click 0.4 px off
    (folder / "calibration" / "wand_seeds.csv").write_text("\n".join(rows) + "\n")
    lenses = [c.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0)) for c in cams]
    from calib import write_calibration

    write_calibration(folder / "calibration.toml", lenses)
    return folder, cams, ends


def test_wand_method_tracks_and_calibrates(wand_trial, capsys):
    folder, cams, ends = wand_trial
    code = main(["-q", "calibrate", str(folder), "--method", "wand", "--wand-m", str(WAND_M)])
    out, err = capsys.readouterr()
    assert code == 0, err
    est = read_calibration(folder / "calibration.toml")
    centre, rot = _relative_errors(est, cams)
    # ~120 tracked frames in 480x360 images (marker centroids ~0.02 px): measured 0.013 % and 0.010 deg (the
    # acceptance: 0.1 %, 0.05 deg)
    assert centre < 1e-3 and rot < 0.05
    # the scale from the wand: camera distances within 0.5 %
    d = [np.linalg.norm(c[1].center_m - c[2].center_m) for c in (est, cams)]
    assert abs(d[0] / d[1] - 1) < 5e-3
    report = json.loads((folder / "out" / "calibration_report.json").read_text())
    assert report["method"] == "wand"
    assert report["rig"]["length_spread_percent"] < 0.5  # the check: its spread over the frames
    assert "wand 0.4 m" in (folder / "out" / "calibration_report.txt").read_text()


def test_wand_method_bad_input(wand_trial, tmp_path, capsys):
    folder, cams, _ = wand_trial
    code = main(["-q", "calibrate", str(folder), "--method", "wand"])
    assert code == 2 and "--method wand needs --wand-m LENGTH" in capsys.readouterr().err
    empty = tmp_path / "empty"
    _write_trial(empty, cams)
    code = main(["-q", "calibrate", str(empty), "--method", "wand", "--wand-m", "0.4"])
    assert code == 2 and "method wand needs the lenses of cameras A, B, C" in capsys.readouterr().err
    from calib import write_calibration

    write_calibration(empty / "calibration.toml", cams)
    code = main(["-q", "calibrate", str(empty), "--method", "wand", "--wand-m", "0.4"])
    assert code == 2 and "wand_points.csv: no such file, nor" in capsys.readouterr().err
    (empty / "calibration").mkdir()
    (empty / "calibration" / "wand_points.csv").write_text("camera,frame,end,x_px,y_px\nA,0,c,1,2\n")
    code = main(["-q", "calibrate", str(empty), "--method", "wand", "--wand-m", "0.4"])
    assert code == 2 and "line 2: end: expected a or b" in capsys.readouterr().err
