import pytest

from calib import Status
from kinodigit import (
    CameraSource,
    Seed,
    TrialError,
    TrialSpec,
    read_seeds,
    read_trial,
    estimates_by_camera,
    seeds_by_camera,
    write_seeds,
    write_trial,
)

SPEC = TrialSpec(
    name="hammer, trial 2",
    fps=100.0,
    landmarks=("r_wrist", "l_wrist", "head_vertex"),  # not alphabetical: order must be kept
    cameras=(CameraSource("B", "frames/B"), CameraSource("A", "video/A.avi")),
)


def test_trial_round_trip_exact(tmp_path):
    write_trial(tmp_path, SPEC)
    assert read_trial(tmp_path) == SPEC


def test_seeds_round_trip_exact(tmp_path):
    seeds = [Seed(1, 4, 2, 10.125, 20.0000001), Seed(0, 0, 0, -0.5, 767.5)]
    write_seeds(tmp_path, seeds, SPEC)
    back = read_seeds(tmp_path, SPEC)
    assert sorted((s.camera, s.frame, s.landmark, s.x_px, s.y_px) for s in back) == sorted(
        (s.camera, s.frame, s.landmark, s.x_px, s.y_px) for s in seeds
    )


def test_seeds_with_corrections_round_trip_and_reach_the_tracker_as_key_frames(tmp_path):
    seeds = [Seed(1, 4, 2, 10.125, 20.5), Seed(1, 9, 2, 11.0, 21.0, status=int(Status.CORRECTED))]
    write_seeds(tmp_path, seeds, SPEC)
    assert (tmp_path / "seeds.csv").read_text().splitlines()[0].endswith(",status")
    back = read_seeds(tmp_path, SPEC)
    assert [(s.frame, s.status) for s in back] == [(4, int(Status.SEEDED)), (9, int(Status.CORRECTED))]
    assert seeds_by_camera(back, 2)[1] == {2: [(4, 10.125, 20.5), (9, 11.0, 21.0, int(Status.CORRECTED))]}
    write_seeds(tmp_path, seeds[:1], SPEC)  # seeds only: the documented five columns
    assert (tmp_path / "seeds.csv").read_text().splitlines()[0] == "camera,frame,landmark,x_px,y_px"
    with pytest.raises(ValueError, match="seeds: status: expected Status.SEEDED, Status.CORRECTED or Status.ESTIMATED, got 3"):
        write_seeds(tmp_path, [Seed(0, 0, 0, 1.0, 1.0, status=int(Status.TRACKED))], SPEC)


def test_estimated_clicks_round_trip_and_are_kept_from_the_tracker(tmp_path):
    seeds = [Seed(0, 3, 1, 50.5, 60.25), Seed(0, 7, 1, 55.0, 61.0, status=int(Status.ESTIMATED)),
             Seed(1, 7, 1, 12.0, 13.0, status=int(Status.ESTIMATED))]
    write_seeds(tmp_path, seeds, SPEC)
    assert (tmp_path / "seeds.csv").read_text().splitlines()[2] == "B,7,l_wrist,55.0,61.0,estimated"
    back = read_seeds(tmp_path, SPEC)
    assert [(s.camera, s.frame, s.landmark, s.x_px, s.y_px, s.status) for s in back] == [
        (s.camera, s.frame, s.landmark, s.x_px, s.y_px, s.status) for s in seeds]
    # an estimate never reaches the tracker as a key frame (it would give a template of what hides the landmark)
    assert seeds_by_camera(back, 2) == [{1: [(3, 50.5, 60.25)]}, {}]
    assert estimates_by_camera(back, 2) == [{1: [(7, 55.0, 61.0)]}, {1: [(7, 12.0, 13.0)]}]


def test_seeds_bom_and_windows_line_ends(tmp_path):
    (tmp_path / "seeds.csv").write_bytes(
        "\ufeffcamera,frame,landmark,x_px,y_px\r\nA,3,l_wrist,1.5,2.5\r\n\r\n".encode("utf-8")
    )
    (s,) = read_seeds(tmp_path, SPEC)
    assert (s.camera, s.frame, s.landmark, s.x_px, s.y_px) == (1, 3, 1, 1.5, 2.5)


TRIAL_OK = 'format_version = 1\nname = "t"\nfps = 100\nlandmarks = ["a", "b"]\n[[cameras]]\nname = "A"\nframes = "f/A"\n'


@pytest.mark.parametrize(
    "text, match",
    [
        (TRIAL_OK.replace("fps = 100\n", ""), "missing keys fps"),
        (TRIAL_OK.replace("format_version = 1\n", ""), "missing keys format_version"),
        (TRIAL_OK.replace("format_version = 1", "format_version = 9"), "format_version 9 is not supported"),
        (TRIAL_OK.replace("fps = 100", 'fps = "fast"'), "fps: expected a positive number"),
        (TRIAL_OK.replace("fps = 100", "fps = -5"), "fps: expected a positive number"),
        (TRIAL_OK.replace('["a", "b"]', '["a", "a"]'), "landmarks: duplicate names a"),
        (TRIAL_OK.replace('["a", "b"]', "[]"), "landmarks: expected a non-empty list"),
        (TRIAL_OK.replace('frames = "f/A"', "frames = 3"), "camera 'A': frames"),
        (TRIAL_OK.replace('frames = "f/A"\n', ""), r"cameras\[0\]: expected keys name and frames"),
        (TRIAL_OK + '[[cameras]]\nname = "A"\nframes = "f/B"\n', "cameras: duplicate names A"),
        ("name = ", "not valid TOML"),
    ],
)
def test_bad_trial_toml(tmp_path, text, match):
    (tmp_path / "trial.toml").write_text(text, encoding="utf-8")
    with pytest.raises(TrialError, match=match) as info:
        read_trial(tmp_path)
    assert "trial.toml" in str(info.value)  # the message names the file


def test_missing_trial_toml(tmp_path):
    with pytest.raises(TrialError, match="no such file"):
        read_trial(tmp_path)


HEADER = "camera,frame,landmark,x_px,y_px\n"


@pytest.mark.parametrize(
    "text, match",
    [
        (HEADER + "C,0,r_wrist,1,2\n", r"line 2: camera 'C' is not in trial.toml \(expected one of B, A\)"),
        (HEADER + "A,0,r_wrist,1,2\nA,0,nose,1,2\n", "line 3: landmark 'nose' is not in trial.toml"),
        (HEADER + "A,x,r_wrist,1,2\n", "line 2: frame: expected a whole number"),
        (HEADER + "A,-1,r_wrist,1,2\n", "line 2: frame: expected a frame index >= 0"),
        (HEADER + "A,0,r_wrist,nan,2\n", "line 2: x_px: expected a finite number"),
        (HEADER + "A,0,r_wrist,1,inf\n", "line 2: y_px: expected a finite number"),
        (HEADER + "A,0,r_wrist,1,2\nA,0,r_wrist,3,4\n", r"line 3: a second click .* \(first on line 2\)"),
        (HEADER + "A,0,r_wrist,1\n", "line 2: expected 5 fields, got 4"),
        ("camera,frame,landmark,x,y\n", "missing columns x_px, y_px"),
        ("", "empty file"),
        (HEADER, "no seeds"),
        ("camera,frame,landmark,x_px,y_px,status\nA,0,r_wrist,1,2,tracked\n",
         "line 2: status: expected seeded, corrected, estimated \\(or empty\\), got 'tracked'"),
    ],
)
def test_bad_seeds(tmp_path, text, match):
    (tmp_path / "seeds.csv").write_text(text, encoding="utf-8")
    with pytest.raises(TrialError, match=match) as info:
        read_seeds(tmp_path, SPEC)
    assert "seeds.csv" in str(info.value)


def test_a_body_table_round_trips_and_the_default_writes_none(tmp_path):
    from kinematics import BodyModel

    write_trial(tmp_path, SPEC)
    assert "[body" not in (tmp_path / "trial.toml").read_text()  # the default model: no table
    spec = TrialSpec(SPEC.name, SPEC.fps, ("RWRA", "l_wrist", "vertex"), SPEC.cameras,
                     BodyModel(model="dempster", sex="female", landmarks={"r_wrist": "RWRA", "head_vertex": "vertex"}))
    write_trial(tmp_path, spec)
    assert read_trial(tmp_path) == spec
    none = TrialSpec(SPEC.name, SPEC.fps, ("nose", "tail"), SPEC.cameras, BodyModel(model="none"))
    write_trial(tmp_path, none)
    assert read_trial(tmp_path) == none and 'model = "none"' in (tmp_path / "trial.toml").read_text()


@pytest.mark.parametrize("block, match", [
    ('[body]\nmodel = "giraffe"\n', r"trial\.toml: line 9: \[body\] model: expected one of deleva, dempster, none"),
    ('[body]\ncolour = "red"\n', r"trial\.toml: line 9: \[body\] colour: unknown key"),
    ('[body]\nlandmarks = 3\n', r"trial\.toml: \[body\] landmarks: expected a table of model name = trial name"),
    ('[body.landmarks]\nr_wrist = "a"\nchin = "c"\n', r"line 10: \[body\.landmarks\] chin: 'c' is not among the "
                                                       r"trial's landmarks \(expected one of a, b\)"),
    ('[body]\nlandmarks = { r_wrist = "a", l_wrist = "a" }\n', r"line 9: \[body\.landmarks\] l_wrist: r_wrist and "
                                                              r"l_wrist both map to 'a'"),
    ('[body]\nmodel = "none"\n[body.landmarks]\nr_wrist = "a"\n', r"line 11: \[body\.landmarks\] r_wrist: model = "
                                                                 r"\"none\" assumes no anatomy"),
])
def test_bad_body_tables_name_their_line(tmp_path, block, match):
    (tmp_path / "trial.toml").write_text(TRIAL_OK + block)
    with pytest.raises(TrialError, match=match):
        read_trial(tmp_path)
