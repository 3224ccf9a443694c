import numpy as np
import pytest
from numpy.testing import assert_array_equal

from calib import (
    CalibrationFileError,
    read_circle_clicks,
    read_control_clicks,
    read_control_points,
    write_circle_clicks,
    write_control_clicks,
    write_control_points,
)


def test_round_trips_exact(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(4, 3))
    write_control_points(tmp_path / "p.csv", ["a", "b", "c", "d"], pts)
    names, back = read_control_points(tmp_path / "p.csv")
    assert names == ("a", "b", "c", "d")
    assert_array_equal(back, pts)  # repr() floats round-trip exactly
    clicks = {"B": (("c", "a"), rng.normal(size=(2, 2))), "A": (("d",), rng.normal(size=(1, 2)))}
    write_control_clicks(tmp_path / "c.csv", clicks)
    got = read_control_clicks(tmp_path / "c.csv", points=names)
    assert list(got) == ["B", "A"]  # camera order kept, never sorted
    for cam in clicks:
        assert got[cam][0] == clicks[cam][0]
        assert_array_equal(got[cam][1], clicks[cam][1])
    rims = {"A": rng.normal(size=(6, 2))}
    write_circle_clicks(tmp_path / "r.csv", rims)
    assert_array_equal(read_circle_clicks(tmp_path / "r.csv")["A"], rims["A"])


@pytest.mark.parametrize(
    "reader, text, match",
    [
        (read_control_points, "point,x_m,y_m\n", "missing columns z_m"),
        (read_control_points, "point,x_m,y_m,z_m\n", "no control points"),
        (read_control_points, "point,x_m,y_m,z_m\na,1,2,3\na,1,2,3\n", "line 3: point 'a' is listed twice"),
        (read_control_points, "point,x_m,y_m,z_m\na,1,nan,3\n", "y_m: expected a finite number"),
        (read_control_points, "point,x_m,y_m,z_m\n,1,2,3\n", "point: expected a name"),
        (read_circle_clicks, "camera,x_px\n", "missing columns y_px"),
        (read_circle_clicks, "camera,x_px,y_px\nA,1,x\n", "line 2: y_px: expected a number"),
    ],
)
def test_bad_files(tmp_path, reader, text, match):
    path = tmp_path / "f.csv"
    path.write_text(text)
    with pytest.raises(CalibrationFileError, match=match):
        reader(path)


def test_missing_file(tmp_path):
    with pytest.raises(CalibrationFileError, match="no such file"):
        read_control_clicks(tmp_path / "none.csv")
