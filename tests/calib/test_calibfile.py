import pytest

from calib import CalibrationFileError, read_calibration, write_calibration


def test_round_trip_exact_and_ordered(tmp_path, cameras):
    order = [cameras[2], cameras[0], cameras[1]]  # not alphabetical: order must be kept
    path = write_calibration(tmp_path / "calibration.toml", order)
    back = read_calibration(path)
    assert back == tuple(order)  # exact float equality
    assert [c.name for c in back] == ["C", "A", "B"]


GOOD_CAMERA = """
[[cameras]]
name = "A"
image_size = [640, 480]
K = [[800.0, 0.0, 319.5], [0.0, 800.0, 239.5], [0.0, 0.0, 1.0]]
dist = [0.1, 0.0, 0.0, 0.0]
rvec = [0.0, 0.0, 0.0]
tvec = [0.0, 0.0, 10.0]
"""


def test_reads_bom_and_extra(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('\ufeffformat_version = 1\nunits = "m"\n[extra]\nnote = "lab"\n' + GOOD_CAMERA, encoding="utf-8")
    assert read_calibration(p)[0].tvec_m == (0.0, 0.0, 10.0)


@pytest.mark.parametrize(
    "text, match",
    [
        ('units = "m"\n' + GOOD_CAMERA, "missing keys format_version"),
        ('format_version = 2\nunits = "m"\n' + GOOD_CAMERA, "format_version 2 is not supported"),
        ('format_version = "1"\nunits = "m"\n' + GOOD_CAMERA, "format_version: expected an integer"),
        ('format_version = 1\nunits = "mm"\n' + GOOD_CAMERA, "units"),
        ('format_version = 1\nunits = "m"\ncameras = []\n', "cameras"),
        ('format_version = 1\nunits = "m"\nbogus = 1\n' + GOOD_CAMERA, "unknown top-level keys bogus"),
        ("format_version = 1\nunits = \n", "not valid TOML"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("image_size = [640, 480]", "image_size = [640]"), "camera 'A': image_size"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("[0.0, 800.0, 239.5]", "[0.0, 800.0]"), "K"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("[800.0, 0.0, 319.5]", "[800.0, 2.0, 319.5]"), "no skew"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("[800.0, 0.0, 319.5]", "[0.0, 0.0, 319.5]"), "positive focal"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("dist = [0.1, 0.0, 0.0, 0.0]", "dist = [0.1]"), "dist"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("tvec = [0.0, 0.0, 10.0]", 'tvec = [0.0, "x", 10.0]'), "tvec"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace("rvec = [0.0, 0.0, 0.0]\n", ""), "missing keys rvec"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA.replace('name = "A"', 'name = "A"\nfocal = 3'), "unknown keys focal"),
        ('format_version = 1\nunits = "m"\n' + GOOD_CAMERA + GOOD_CAMERA, "duplicate camera names A"),
    ],
)
def test_bad_files(tmp_path, text, match):
    p = tmp_path / "calibration.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(CalibrationFileError, match=match) as info:
        read_calibration(p)
    assert str(p) in str(info.value)  # the message names the file


def test_missing_file(tmp_path):
    with pytest.raises(CalibrationFileError, match="no such calibration file"):
        read_calibration(tmp_path / "nope.toml")


def test_write_rejects_non_cameras(tmp_path):
    with pytest.raises(TypeError, match="cameras"):
        write_calibration(tmp_path / "c.toml", ["A"])
    assert not any(tmp_path.iterdir())  # nothing half-written
