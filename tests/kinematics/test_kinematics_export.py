"""C3D and TRC written and read back with the same values; a hand-written TRC parsed."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import read_c3d, read_trc, write_c3d, write_trc


def _points():
    rng = np.random.default_rng(0)
    x = rng.uniform(-2, 2, (12, 4, 3))
    x[3, 1] = np.nan
    return x


def test_c3d_round_trip(tmp_path):
    x = _points()
    write_c3d(tmp_path / "a.c3d", x, fps=100.0, landmarks=["a", "b", "c", "d"])
    back = read_c3d(tmp_path / "a.c3d")
    # C3D holds float32: ~1e-7 relative of 2 m
    assert_allclose(back["points_m"], x, atol=1e-6, equal_nan=True)
    assert back["landmarks"] == ("a", "b", "c", "d") and back["fps"] == 100.0 and back["units"] == "m"


@pytest.mark.parametrize("axes, units", [("opensim", "m"), ("world", "mm")])
def test_trc_round_trip(tmp_path, axes, units):
    x = _points()
    write_trc(tmp_path / "a.trc", x, fps=50.0, landmarks=["a", "b", "c", "d"], axes=axes, units=units)
    back = read_trc(tmp_path / "a.trc", axes=axes)
    assert_allclose(back["points_m"], x, rtol=1e-12, atol=1e-12, equal_nan=True)  # repr() floats: exact
    assert back["landmarks"] == ("a", "b", "c", "d") and back["fps"] == 50.0
    assert_allclose(back["time_s"], np.arange(12) / 50.0)


def test_trc_opensim_axes_put_y_up(tmp_path):
    x = np.array([[[1.0, 2.0, 3.0]]])  # z = 3 m up
    write_trc(tmp_path / "a.trc", x, fps=10.0, landmarks=["m"])
    row = (tmp_path / "a.trc").read_text().splitlines()[6].split("\t")
    assert [float(v) for v in row[2:5]] == [1.0, 3.0, -2.0]  # X = x, Y = z, Z = -y


def test_parse_a_handwritten_trc(tmp_path):
    text = (
        "PathFileType\t4\t(X/Y/Z)\thand.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
        "60.0\t60.0\t2\t2\tmm\t60.0\t1\t2\n"
        "Frame#\tTime\tR.Hand\t\t\tL.Hand\n"
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
        "\n"
        "1\t0.0\t100\t1500\t-200\t\t\t\n"
        "2\t0.016667\t110\t1490\t-210\t5\t6\t7\n"
    )
    (tmp_path / "h.trc").write_text(text)
    back = read_trc(tmp_path / "h.trc", axes="world")
    assert back["landmarks"] == ("R.Hand", "L.Hand") and back["units"] == "mm"
    assert_allclose(back["points_m"][0, 0], [0.1, 1.5, -0.2])
    assert np.isnan(back["points_m"][0, 1]).all()
    assert_allclose(back["points_m"][1, 1], [0.005, 0.006, 0.007])


@pytest.mark.parametrize("call, match", [
    (lambda p: write_trc(p / "x.trc", np.zeros((2, 2, 3)), fps=10.0, landmarks=["a"]), "landmarks"),
    (lambda p: write_trc(p / "x.trc", np.zeros((2, 1, 3)), fps=10.0, landmarks=["a"], axes="yup"), "axes"),
    (lambda p: write_c3d(p / "x.c3d", np.zeros((2, 1, 2)), fps=10.0, landmarks=["a"]), "points_m"),
    (lambda p: read_c3d(p / "none.c3d"), "no C3D file"),
])
def test_bad_input(tmp_path, call, match):
    with pytest.raises(ValueError, match=match):
        call(tmp_path)
