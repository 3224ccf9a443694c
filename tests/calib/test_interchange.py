import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    CalibrationFileError,
    Camera,
    dlt_project,
    project,
    read_anipose_calibration,
    read_dlt_coefficients,
    read_opencv_yaml,
    undistort_points,
    write_anipose_calibration,
    write_dlt_coefficients,
    write_opencv_yaml,
)


@pytest.mark.parametrize("convention", ["bottom-left", "dltdv8", "kinodigit"])
def test_dlt_file_round_trip(tmp_path, cameras, scene_points, convention):
    path = write_dlt_coefficients(tmp_path / "dlt.csv", cameras, convention=convention)
    rows = path.read_text().splitlines()
    assert len(rows) == 11 and all(len(r.split(",")) == 3 for r in rows)  # 11 rows, one column per camera
    back = read_dlt_coefficients(path, names=[c.name for c in cameras], image_sizes=[c.image_size for c in cameras],
                                 convention=convention, dists=[c.dist for c in cameras])
    for c, b in zip(cameras, back):
        # acceptance: round trip reproduces projections within 1e-6 px
        assert_allclose(project(scene_points, b), project(scene_points, c), atol=1e-6)
    plain = read_dlt_coefficients(path, names=["A", "B", "C"], image_sizes=[c.image_size for c in cameras],
                                  convention=convention)
    # without distortion the DLT maps to ideal pixels
    assert_allclose(project(scene_points, plain[0]), undistort_points(project(scene_points, cameras[0]), cameras[0]),
                    atol=1e-6)


def test_bottom_left_values(tmp_path):
    cam = Camera("A", (640, 480), 1000.0, 1000.0, 319.5, 239.5, (), (0.0, 0.0, 0.0), (0.0, 0.0, 10.0))
    path = write_dlt_coefficients(tmp_path / "d.csv", [cam])
    L = np.loadtxt(path, delimiter=",")
    # the optical axis point: kinodigit (319.5, 239.5) is (320.5, 240.5) from the bottom-left, 1-based
    assert_allclose(dlt_project([[0.0, 0.0, 0.0]], L), [[320.5, 240.5]], atol=1e-9)


def test_anipose_round_trip(tmp_path, cameras, scene_points):
    path = write_anipose_calibration(tmp_path / "calibration.toml", cameras, length_unit_m=0.001, error_px=0.3)
    text = path.read_text()
    assert "[cam_0]" in text and "[metadata]" in text
    back = read_anipose_calibration(path, length_unit_m=0.001)
    assert [c.name for c in back] == [c.name for c in cameras]
    for c, b in zip(cameras, back):
        assert_allclose(project(scene_points, b), project(scene_points, c), atol=1e-6)  # acceptance: 1e-6 px


def test_opencv_yaml_round_trip(tmp_path, cameras, scene_points):
    for c in cameras:
        path = write_opencv_yaml(tmp_path / f"{c.name}.yml", c)
        assert path.read_text().startswith("%YAML")
        b = read_opencv_yaml(path)
        assert b.name == c.name and b.image_size == c.image_size
        assert_allclose(project(scene_points, b), project(scene_points, c), atol=1e-6)  # acceptance: 1e-6 px


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda p: (p.write_text("1,2\n" * 10), read_dlt_coefficients(p, names=["A", "B"], image_sizes=[(9, 9)] * 2)),
         "expected 11 rows"),
        (lambda p: (p.write_text("1\n" * 11), read_dlt_coefficients(p, names=["A", "B"], image_sizes=[(9, 9)] * 2)),
         "expected 2 columns"),
        (lambda p: (p.write_text("[cam_0]\nname = 'A'\n"), read_anipose_calibration(p)), "missing keys"),
        (lambda p: (p.write_text("%YAML:1.0\n---\nimage_width: 10\n"), read_opencv_yaml(p)), "camera_matrix"),
        (lambda p: read_opencv_yaml(p.parent / "nope.yml"), "no such"),
    ],
)
def test_bad_files(tmp_path, make, match):
    with pytest.raises(CalibrationFileError, match=match):
        make(tmp_path / "f.txt")


def test_zero_focal_length_refused(tmp_path):
    (tmp_path / "f.yml").write_text(
        "%YAML:1.0\n---\nimage_width: 10\nimage_height: 10\ncamera_matrix: !!opencv-matrix\n"
        "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 0., 0., 5., 0., 0., 5., 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n"
    )
    with pytest.raises(CalibrationFileError, match="positive focal"):
        read_opencv_yaml(tmp_path / "f.yml")
