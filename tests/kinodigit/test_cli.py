"""The ``kinodigit`` command on good and bad trial folders (exit codes, messages, nothing half-written)."""

import json
import re
import shutil

import cv2
import numpy as np
import pytest

from calib import Status
from kinodigit.cli import main


def run_cli(args, capsys):
    code = main([*args])
    out, err = capsys.readouterr()
    return code, out, err


def test_run_writes_outputs(small_trial, capsys):
    code, out, err = run_cli(["-q", "run", str(small_trial)], capsys)
    assert code == 0, err
    for name in ("tracks2d.csv", "points3d.csv", "kinematics.csv", "summary.json"):
        assert (small_trial / "out" / name).is_file()
        assert f"wrote {small_trial / 'out' / name}" in out
    header = (small_trial / "out" / "tracks2d.csv").read_text().splitlines()[0]
    assert header == "camera,frame,landmark,x_px,y_px,score,sigma_px,status"
    header = (small_trial / "out" / "points3d.csv").read_text().splitlines()[0]
    assert header.startswith("frame,time_s,landmark,x_m,y_m,z_m,ray_gap_m,reproj_px,n_cameras,status")
    header = (small_trial / "out" / "kinematics.csv").read_text().splitlines()[0]
    assert header.startswith("frame,time_s,com_x_m,com_y_m,com_z_m,com_vx_m_s")


def _rewrite(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def _break_missing_key(trial):
    _rewrite(trial / "trial.toml", "fps = 100.0\n", "")
    return "trial.toml: missing keys fps"


def _break_seed_camera(trial):
    with open(trial / "seeds.csv", "a") as fh:
        fh.write("Z,0,chin,10.0,10.0\n")
    return "seeds.csv: line .*: camera 'Z' is not in trial.toml"


def _break_seed_landmark(trial):
    with open(trial / "seeds.csv", "a") as fh:
        fh.write("A,0,nose,10.0,10.0\n")
    return "seeds.csv: line .*: landmark 'nose' is not in trial.toml"


def _break_seed_outside(trial):
    with open(trial / "seeds.csv", "a") as fh:
        fh.write("B,3,chin,600.0,10.0\n")
    return r"seeds.csv: line .*: camera 'B', frame 3, landmark 'chin': seed skipped: \(600.0, 10.0\) px is outside the 512x384 image"


def _break_empty_folder(trial):
    shutil.rmtree(trial / "frames" / "B")
    (trial / "frames" / "B").mkdir()
    return "frames/B"


def _break_non_image(trial):
    (trial / "frames" / "A" / "notes.txt").write_text("film roll 3\n")
    return "notes.txt"


def _break_unreadable_video(trial):
    (trial / "video.avi").write_bytes(b"this is not a video" * 100)
    _rewrite(trial / "trial.toml", 'frames = "frames/B"', 'frames = "video.avi"')
    return "video.avi"


def _break_frame_count(trial):
    files = sorted((trial / "frames" / "B").iterdir())
    files[-1].unlink()
    return "different numbers of frames"


def _break_damaged_frame(trial):
    (trial / "frames" / "A" / "frame_00005.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 20)
    return r"camera 'A': frame 5 skipped: .*frame_00005.png"


def _break_calibration(trial):
    _rewrite(trial / "calibration.toml", 'units = "m"', 'units = "mm"')
    return "calibration.toml: units"


def _break_frame_size(trial):
    path = trial / "frames" / "A" / "frame_00002.png"
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(path), img[:-2])
    return r"camera 'A': frame 2 skipped: .*frame_00002.png"


BREAKS = [
    _break_missing_key, _break_seed_camera, _break_seed_landmark, _break_empty_folder,
    _break_non_image, _break_unreadable_video, _break_frame_count, _break_calibration,
]
def _break_missing_frame_file(trial):
    (trial / "frames" / "B" / "frame_00004.png").unlink()
    return r"camera 'B': frame 4 skipped: .*frame 4 is missing \(no file numbered 4"


SKIPS = [_break_seed_outside, _break_damaged_frame, _break_frame_size, _break_missing_frame_file]


@pytest.mark.parametrize("breaker", SKIPS, ids=[b.__name__[7:] for b in SKIPS])
def test_bad_seed_or_frame_is_skipped_named_and_the_run_goes_on(small_trial, capsys, breaker):
    pattern = breaker(small_trial)
    code, out, err = run_cli(["-q", "run", str(small_trial)], capsys)
    assert code == 3, err  # finished, with something skipped
    summary = json.loads((small_trial / "out" / "summary.json").read_text())
    assert any(re.search(pattern, msg) for msg in summary["skipped"]), summary["skipped"]
    assert (small_trial / "out" / "points3d.csv").exists()
    told = [line for line in err.splitlines() if line.startswith("kinodigit: skipped: ")]
    assert [line.removeprefix("kinodigit: skipped: ") for line in told] == summary["skipped"]


@pytest.mark.parametrize("breaker", BREAKS, ids=[b.__name__[7:] for b in BREAKS])
def test_bad_input_one_line_exit_2_nothing_written(small_trial, capsys, breaker):
    pattern = breaker(small_trial)
    code, out, err = run_cli(["-q", "run", str(small_trial)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # one line
    assert lines[0].startswith("kinodigit: error: ")
    import re

    assert re.search(pattern, lines[0]), lines[0]
    assert not (small_trial / "out").exists()  # nothing written, not even the folder


def test_failed_run_keeps_previous_outputs(small_trial, capsys):
    assert run_cli(["-q", "run", str(small_trial)], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in (small_trial / "out").iterdir() if p.is_file()}
    _break_seed_landmark(small_trial)
    assert run_cli(["-q", "run", str(small_trial)], capsys)[0] == 2
    after = {p.name: p.read_bytes() for p in (small_trial / "out").iterdir() if p.is_file()}
    assert after == before  # untouched, no temporary files left


def test_synth_refuses_non_empty_folder(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("a user's file")
    code, out, err = run_cli(["synth", str(tmp_path)], capsys)
    assert code == 2 and "exists and is not an empty folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_bad_option_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["synth", str(tmp_path / "t"), "--cameras", "1"])
    assert info.value.code == 2
    assert "n_cameras" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_synth_looks_are_a_thin_mapping(tmp_path, capsys):
    code, out, err = run_cli(["synth", str(tmp_path / "t"), "--look", "markerless", "--image-size", "64", "48",
                              "--duration-s", "0.02", "--codec", "FFV1", "--grain", "0.05"], capsys)
    assert code == 0, err
    with np.load(tmp_path / "t" / "truth" / "truth.npz", allow_pickle=False) as z:
        assert z["kind"].tolist() == ["feature"] * 23
    assert (tmp_path / "t" / "frames" / "A.avi").is_file() and "frames/A.avi" in (tmp_path / "t" / "trial.toml").read_text()
    code, out, err = run_cli(["synth", str(tmp_path / "b"), "--look", "blur", "--exposure-s", "0.002", "--marker-kind",
                              "disc", "--vary-markers", "--background", "crowd", "--limb-girth", "1.2", "--image-size",
                              "64", "48", "--duration-s", "0.02"], capsys)
    assert code == 0, err
    s = json.loads((tmp_path / "b" / "truth" / "settings.json").read_text())
    assert (s["exposure_s"], s["marker_kind"], s["marker_kinds_vary"], s["background"], s["limb_girth"]) == (
        0.002, "disc", True, "crowd", 1.2)
    from kinodigit.cli import build_parser

    assert build_parser().parse_args(["demo", "--click-sigma-px", "operator"]).click_sigma_px == "operator"
    for bad, name in ((["--look", "sepia"], "look"), (["--marker-kind", "square"], "marker_kind"),
                      (["--jpeg-quality", "101"], "jpeg_quality")):
        with pytest.raises(SystemExit) as info:
            main(["synth", str(tmp_path / "u"), *bad])
        assert info.value.code == 2 and name in capsys.readouterr().err
    assert not (tmp_path / "u").exists()


def test_synth_replaces_only_its_own_trials(small_trial, capsys):
    code, out, err = run_cli(["synth", str(small_trial), "--image-size", "64", "48", "--duration-s", "0.02"], capsys)
    assert code == 2 and "--replace" in err  # refused without --replace, and says how
    code, out, err = run_cli(["synth", str(small_trial), "--replace", "--image-size", "64", "48", "--duration-s",
                              "0.02"], capsys)
    assert code == 0, err
    assert len(list((small_trial / "frames" / "A").iterdir())) == 3  # the new, shorter trial
    assert not (small_trial / "seeds.csv").exists()  # replaced as a whole
    assert not list(small_trial.parent.glob(".trial.*"))  # no staging folders left


def test_bench_operator_rounds_option():
    from kinodigit.cli import build_parser

    assert build_parser().parse_args(["bench"]).operator_rounds == 1
    assert build_parser().parse_args(["bench", "--operator-rounds", "4"]).operator_rounds == 4
    for bad in ("-1", "two"):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["bench", "--operator-rounds", bad])


def test_demo_prints_measured_table(tmp_path, capsys):
    code, out, err = run_cli(["-q", "demo", str(tmp_path / "demo"), "--image-size", "384", "288",
                              "--duration-s", "0.15", "--review-rounds", "1"], capsys)
    assert code == 0, err
    for row in ("2-D vouched-for (px)", "2-D flagged (px)", "unflagged 2-D errors > 2 px", "3-D smoothed (mm)", "CoM (mm)", "velocity (m/s)", "acceleration (m/s^2)",
                "lost 2-D samples (fraction)", "track joint", "render synthetic trial", "clicks:",
                "simulated operator, per round:", "coverage %", "gross vis."):
        assert row in out
    assert (tmp_path / "demo" / "out" / "kinematics.csv").is_file()
    # the figures are measured: the printed 2-D RMS is the one recomputed from out/tracks2d.csv and the truth
    import re

    from kinodigit import load_truth, read_tracks2d, read_trial

    rms = float(re.search(r"2-D vouched-for \(px\)\s+([0-9.]+)", out).group(1))
    truth = load_truth(tmp_path / "demo")
    xy, _, _, status = read_tracks2d(tmp_path / "demo" / "out" / "tracks2d.csv", read_trial(tmp_path / "demo"),
                                     len(truth.time_s))
    vouched = np.isin(status, [Status.SEEDED, Status.CORRECTED, Status.TRACKED])
    err = np.linalg.norm(xy - truth.points2d_px, axis=-1)[truth.visible & vouched]
    assert abs(rms - np.sqrt(np.nanmean(err**2))) <= 0.0005  # printed with 3 decimals
