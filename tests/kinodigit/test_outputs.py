import numpy as np
import pytest
from numpy.testing import assert_array_equal

from calib import Status
from kinodigit import (
    CameraSource,
    TrialError,
    TrialSpec,
    read_tracks2d,
    write_kinematics,
    write_tracks2d,
)

SPEC = TrialSpec("t", 50.0, ("b", "a"), (CameraSource("Y", "f/Y"), CameraSource("X", "f/X")))


def test_tracks2d_round_trip_exact(tmp_path):
    rng = np.random.default_rng(3)
    C, T, K = 2, 4, 2
    xy = rng.uniform(-0.5, 100, size=(C, T, K, 2))
    score = rng.uniform(0, 1, size=(C, T, K))
    sigma = rng.uniform(0, 1, size=(C, T, K))
    status = rng.integers(0, 7, size=(C, T, K)).astype(np.int8)
    lost = (status == Status.LOST) | (status == Status.MISSING)
    xy[lost] = np.nan
    path = write_tracks2d(tmp_path / "tracks2d.csv", SPEC, xy, score, sigma, status)
    back = read_tracks2d(path, SPEC, T)
    assert_array_equal(back[0], xy)  # repr floats: exact, NaN as empty cells
    assert_array_equal(back[1], score)
    assert_array_equal(back[2], sigma)
    assert_array_equal(back[3], status)


def test_tracks2d_bad_rows(tmp_path):
    p = tmp_path / "tracks2d.csv"
    p.write_text("camera,frame,landmark,x_px,y_px,score,sigma_px,status\nY,9,a,1,2,1,0.1,tracked\n")
    with pytest.raises(TrialError, match="line 2: frame 9 outside 0..3"):
        read_tracks2d(p, SPEC, 4)
    p.write_text("camera,frame,landmark,x_px,y_px,score,sigma_px,status\nY,0,a,1,2,1,0.1,great\n")
    with pytest.raises(TrialError, match="line 2: .*expected one of"):
        read_tracks2d(p, SPEC, 4)


def test_write_kinematics_checks_lengths(tmp_path):
    with pytest.raises(ValueError, match=r"columns\['com_x_m'\]: expected shape \(3,\)"):
        write_kinematics(tmp_path / "k.csv", time_s=np.arange(3) / 50, columns={"com_x_m": np.zeros(4)})
    assert not (tmp_path / "k.csv").exists()


def test_points3d_round_trip_and_export_command(small_trial, capsys):
    """points3d.csv written from a reconstruction, read back, and exported as C3D and TRC by the CLI."""
    from calib import read_calibration
    from kinematics import read_c3d, read_trc
    from kinodigit import load_truth, read_trial
    from kinodigit.cli import main
    from kinodigit.outputs import read_points3d
    from kinodigit.reconstruct import reconstruct, write_reconstruction

    truth = load_truth(small_trial)
    spec = read_trial(small_trial)
    cams = read_calibration(small_trial / "calibration.toml")
    tracks = np.where(truth.visible[..., None], truth.points2d_px, np.nan)
    status = np.where(truth.visible, Status.TRACKED, Status.MISSING).astype(np.int8)
    rec = reconstruct(tracks, status, cams, fps=spec.fps, landmarks=spec.landmarks)
    (small_trial / "out").mkdir(exist_ok=True)
    write_reconstruction(small_trial / "out", spec, rec)
    back = read_points3d(small_trial / "out" / "points3d.csv", spec.landmarks)
    assert_array_equal(back["raw_m"], rec.raw_m)  # repr floats: exact, NaN as empty cells
    assert_array_equal(back["smooth_m"], rec.points_m)
    for fmt in ("c3d", "trc"):
        assert main(["-q", "export", str(small_trial), "--format", fmt]) == 0
    c3d = read_c3d(small_trial / "out" / "points3d.c3d")
    np.testing.assert_allclose(c3d["points_m"], rec.points_m, atol=1e-6)  # float32 in C3D
    trc = read_trc(small_trial / "out" / "points3d.trc")
    np.testing.assert_allclose(trc["points_m"], rec.points_m, atol=1e-12)
    assert trc["landmarks"] == tuple(spec.landmarks)


def test_export_without_points3d_is_an_input_error(small_trial, capsys):
    from kinodigit.cli import main

    assert main(["-q", "export", str(small_trial), "--format", "trc"]) == 2
    assert "points3d.csv: not found" in capsys.readouterr().err
