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
