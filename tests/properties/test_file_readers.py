"""Property tests (hypothesis): the file readers raise only their documented error on any bytes.

Each reader gets arbitrary bytes, and mutations of a valid file (a slice cut
out, bytes inserted, a byte changed), which reach past the first line. The
only exception allowed is the reader's documented one (``TrialError`` or
``CalibrationFileError``, both ``ValueError``s with a message naming the
file). ``derandomize=True``: the examples are the same on every run.
"""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calib import CalibrationFileError, read_calibration, read_circle_clicks, read_control_clicks, read_control_points
from kinodigit import TrialError, TrialSpec, read_seeds, read_tracks2d, read_trial
from kinodigit.review import ReviewStore
from kinodigit.trial import CameraSource

SETTINGS = settings(derandomize=True, max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
SPEC = TrialSpec(name="t", fps=100.0, landmarks=("a", "b"),
                 cameras=(CameraSource("A", "frames/A"), CameraSource("B", "frames/B")))

VALID = {
    "trial.toml": 'format_version = 1\nname = "t"\nfps = 100.0\nlandmarks = ["a", "b"]\n'
                  '[[cameras]]\nname = "A"\nframes = "frames/A"\n[[cameras]]\nname = "B"\nframes = "frames/B"\n',
    "seeds.csv": "camera,frame,landmark,x_px,y_px,status\nA,0,a,10.5,20.25,seeded\nB,3,b,1,2,corrected\n",
    "calibration.toml": 'format_version = 1\nunits = "m"\npixel_origin = "center of top-left pixel"\n'
                        '[[cameras]]\nname = "A"\nimage_size = [640, 480]\n'
                        'K = [[800.0, 0.0, 319.5], [0.0, 800.0, 239.5], [0.0, 0.0, 1.0]]\n'
                        'dist = [-0.1, 0.0, 0.0, 0.0, 0.0]\nrvec = [0.1, 0.2, 0.3]\ntvec = [0.0, 0.0, 10.0]\n',
    "tracks2d.csv": "camera,frame,landmark,x_px,y_px,score,sigma_px,status\nA,0,a,1.5,2.5,0.9,0.1,tracked\n"
                    "B,1,b,,,,,lost\n",
    "control_points.csv": "point,x_m,y_m,z_m\nP0,0,0,0\nP1,1,0,0.5\n",
    "control_clicks.csv": "camera,point,x_px,y_px\nA,P0,10,20\nA,P1,30,40\n",
    "circle_clicks.csv": "camera,x_px,y_px\nA,10,20\nA,30,40\n",
    "edits.json": '{"format_version": 1, "units": "px", "next_n": 2, "edits": [{"n": 1, "kind": "click", '
                  '"camera": "A", "frame": 0, "landmark": "a", "before": null, '
                  '"after": {"x_px": 1.0, "y_px": 2.0, "status": "seeded"}}]}\n',
}


def _read(name: str, folder: Path):
    path = folder / name
    if name == "trial.toml":
        return read_trial(folder)
    if name == "seeds.csv":
        return read_seeds(folder, SPEC)
    if name == "calibration.toml":
        return read_calibration(path)
    if name == "tracks2d.csv":
        return read_tracks2d(path, SPEC, 5)
    if name == "control_points.csv":
        return read_control_points(path)
    if name == "control_clicks.csv":
        return read_control_clicks(path)
    if name == "circle_clicks.csv":
        return read_circle_clicks(path)
    if name == "edits.json":
        return ReviewStore(folder, SPEC, n_frames=5, image_sizes=[(64, 48), (64, 48)])
    raise AssertionError(name)


ERRORS = {"calibration.toml": CalibrationFileError, "control_points.csv": CalibrationFileError,
          "control_clicks.csv": CalibrationFileError, "circle_clicks.csv": CalibrationFileError}


def _mutated(valid: bytes):
    n = len(valid)
    cut = st.tuples(st.integers(0, n), st.integers(0, 40)).map(lambda a: valid[:a[0]] + valid[a[0] + a[1]:])
    insert = st.tuples(st.integers(0, n), st.binary(min_size=1, max_size=12)).map(
        lambda a: valid[:a[0]] + a[1] + valid[a[0]:])
    change = st.tuples(st.integers(0, max(n - 1, 0)), st.integers(0, 255)).map(
        lambda a: valid[:a[0]] + bytes([a[1]]) + valid[a[0] + 1:])
    text = st.tuples(st.integers(0, n), st.text(alphabet=",\n\r\"'=[]{}.-+e0123456789nainf ", max_size=10)).map(
        lambda a: valid[:a[0]] + a[1].encode() + valid[a[0]:])
    return st.one_of(cut, insert, change, text, st.binary(max_size=200))


#: What each valid file holds, read back: one fact per file that a wrong reader would get wrong.
HOLDS = {
    "trial.toml": lambda r: (r.name, r.fps, r.landmarks, r.camera_names) == ("t", 100.0, ("a", "b"), ("A", "B")),
    "seeds.csv": lambda r: [(s.camera, s.frame, s.landmark, s.x_px, s.y_px, s.status) for s in r]
                           == [(0, 0, 0, 10.5, 20.25, 1), (1, 3, 1, 1.0, 2.0, 2)],
    "calibration.toml": lambda r: len(r) == 1 and (r[0].name, r[0].fx_px, r[0].image_size) == ("A", 800.0, (640, 480)),
    "tracks2d.csv": lambda r: r[0][0, 0, 0].tolist() == [1.5, 2.5] and r[3][1, 1, 1] == 6 and r[3][0, 4, 0] == 0,
    "control_points.csv": lambda r: list(r[0]) == ["P0", "P1"] and r[1][1].tolist() == [1.0, 0.0, 0.5],
    "control_clicks.csv": lambda r: sorted(r) == ["A"] and r["A"][0] == ("P0", "P1") and r["A"][1][1].tolist() == [30.0, 40.0],
    "circle_clicks.csv": lambda r: sorted(r) == ["A"] and r["A"].tolist() == [[10.0, 20.0], [30.0, 40.0]],
    "edits.json": lambda r: [(e.n, e.kind, e.before, (e.after.x_px, e.after.y_px)) for e in r.edits()]
                            == [(1, "click", None, (1.0, 2.0))],
}


@pytest.mark.parametrize("name", list(VALID))
def test_valid_files_read(name, tmp_path):
    (tmp_path / name).write_text(VALID[name])
    if name == "edits.json":  # the log's last click stands only where seeds.csv holds it (saved after the log)
        (tmp_path / "seeds.csv").write_text("camera,frame,landmark,x_px,y_px\nA,0,a,1.0,2.0\n")
    assert HOLDS[name](_read(name, tmp_path))


@pytest.mark.parametrize("name", list(VALID))
def test_any_bytes_give_the_documented_error_or_a_result(name, tmp_path_factory):
    error = ERRORS.get(name, TrialError)
    valid = VALID[name].encode()

    @SETTINGS
    @given(data=_mutated(valid))
    def check(data):
        folder = tmp_path_factory.mktemp("fuzz")
        (folder / name).write_bytes(data)
        try:
            _read(name, folder)
        except error as exc:
            assert name in str(exc)  # the message names the file
    check()
