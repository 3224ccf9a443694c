"""kinodigit.alignment, kinodigit sync and trial.toml's time_offset_s: frames aligned in space and time in a trial."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status
from kinodigit import CameraSource, TrialError, TrialSpec, load_truth, make_synthetic_trial, read_trial, write_seeds
from kinodigit.alignment import align_in_time, common_times, register_inputs
from kinodigit.cli import main
from kinodigit.simulated_operator import simulated_clicks
from kinodigit.pipeline import load_trial_inputs
from kinodigit.settings import apply_overrides
from kinodigit.tracks_io import read_tracks2d, read_tracks2d_aligned, write_tracks2d_aligned
from kinodigit.trial import write_trial
from vision.synth import SynthSettings

SPEC = TrialSpec(name="t", fps=100.0, landmarks=("a", "b"),
                 cameras=(CameraSource("A", "f/A"), CameraSource("B", "f/B", time_offset_s=0.0043),
                          CameraSource("C", "f/C", time_offset_s=-0.25, fps=50.0)))

TRIAL_OK = """format_version = 1
name = "t"
fps = 100
landmarks = ["a", "b"]
[[cameras]]
name = "A"
frames = "f/A"
"""


def test_time_offsets_and_frame_rates_round_trip(tmp_path):
    write_trial(tmp_path, SPEC)
    assert read_trial(tmp_path) == SPEC
    text = (tmp_path / "trial.toml").read_text()
    assert text.count("time_offset_s") == 2 and text.count("fps") == 2  # zeros and the trial's rate: not written
    assert read_trial(tmp_path).camera_fps == (100.0, 100.0, 50.0) and not read_trial(tmp_path).synchronised


@pytest.mark.parametrize("line, match", [
    ("time_offset_s = \"late\"", "camera 'A': time_offset_s: expected a time in seconds"),
    ("time_offset_s = nan", "camera 'A': time_offset_s: expected a time in seconds"),
    ("time_offset_s = 7200.0", r"camera 'A': time_offset_s: expected a time in seconds within \+-3600 s"),
    ("fps = 0", "camera 'A': fps: expected a positive number of frames per second, got 0"),
    ("offset = 0.1", "camera 'A': unknown key 'offset' "),
])
def test_bad_camera_tables(tmp_path, line, match):
    (tmp_path / "trial.toml").write_text(TRIAL_OK + line + "\n")
    with pytest.raises(TrialError, match=match) as info:
        read_trial(tmp_path)
    assert "trial.toml" in str(info.value)


def test_common_times_and_resampling_to_them():
    spec = dataclasses.replace(SPEC, cameras=SPEC.cameras[:2])
    times = common_times(spec, 20)
    assert_allclose(times, np.arange(20) / 100.0, rtol=0, atol=0)
    # camera B is 4.3 ms late: its frame k shows the landmark at k / 100 + 0.0043; a landmark moving as a cubic in
    # time is resampled exactly (the 4-point cubic) at the common times, where B has samples on both sides
    t_b = np.arange(20) / 100.0 + 0.0043

    def path(t):
        return np.stack([300 + 2e4 * t**3, 200 - 500 * t], axis=-1)

    xy = np.full((2, 20, 2, 2), np.nan)
    xy[0, :, 0], xy[1, :, 0] = path(times), path(t_b)
    xy[:, :, 1] = 50.0
    status = np.full((2, 20, 2), int(Status.TRACKED), np.int8)
    status[1, 10, 1] = int(Status.PREDICTED)  # not vouched for: left out, and not bridged
    sigma = np.full((2, 20, 2), 0.1)
    out, out_sigma, out_status = align_in_time(xy, sigma, status, spec, times)
    inside = slice(1, 20)  # B's first sample is at 4.3 ms: common time 0 is before it
    assert_allclose(out[1, inside, 0], path(times[inside]), rtol=0, atol=1e-9)
    assert np.isnan(out[1, 0]).all() and out_status[1, 0, 0] == Status.MISSING
    assert np.isnan(out[1, 10:12, 1]).all()  # the common times that would bridge B's predicted frame 10
    assert_allclose(out[0], xy[0], rtol=0, atol=0)  # camera A is the clock: its samples as they are
    # an interpolation between four samples averages: less noise than a sample (at a run's ends, fewer nodes: more)
    assert (out_sigma[1, 2:18, 0] < 0.1).all() and (out_sigma[1, 2:18, 0] > 0.05).all()


def test_aligned_tracks_round_trip(tmp_path):
    spec = dataclasses.replace(SPEC, cameras=SPEC.cameras[:2])
    rng = np.random.default_rng(0)
    t = np.arange(5) / 100.0
    xy = rng.uniform(0, 500, (2, 5, 2, 2))
    xy[0, 1] = np.nan
    sigma = rng.uniform(0.01, 1, (2, 5, 2))
    status = rng.integers(0, 6, (2, 5, 2)).astype(np.int8)
    path = write_tracks2d_aligned(tmp_path / "a.csv", spec, t, xy, sigma, status)
    t2, xy2, s2, st2 = read_tracks2d_aligned(path, spec)
    assert_allclose(t2, t, rtol=0, atol=0)
    assert_allclose(xy2, xy, rtol=0, atol=0, equal_nan=True)  # repr-exact floats
    assert_allclose(s2, sigma, rtol=0, atol=0)
    assert (st2 == status).all()


@pytest.fixture(scope="module")
def late_jittered_trial(tmp_path_factory):
    """A short trial whose frames move in the scanner and whose camera B is 0.4 frames (4 ms) late, run once."""
    folder = tmp_path_factory.mktemp("aligned") / "trial"
    s = SynthSettings(image_size=(512, 384), fps=100.0, duration_s=0.3, turn_duration_s=0.4, seed=23,
                      scan_shift_px=1.0, scan_rotation_deg=0.15, scan_exposure=0.02, time_offsets_s=(0.0, 0.004))
    make_synthetic_trial(folder, settings=s)
    truth = load_truth(folder)
    write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=23),
                read_trial(folder))
    assert main(["--quiet", "run", str(folder)]) == 0
    return folder


def test_run_registers_moving_frames_and_reports_them(late_jittered_trial):
    folder = late_jittered_trial
    summary = json.loads((folder / "out" / "summary.json").read_text())
    reg = summary["alignment"]["registration"]
    with np.load(folder / "truth" / "truth.npz") as z:
        true_shift = z["scan_params"][..., 2:]
    for c, cam in enumerate(("A", "B")):
        assert reg[cam]["applied"] and reg[cam]["moving"] and reg[cam]["reference"] == "image"
        shift = np.stack([reg[cam]["per_frame"]["shift_x_px"], reg[cam]["per_frame"]["shift_y_px"]], axis=-1)
        # against the calibration image (the renderer's unmoved camera): a few hundredths of a pixel
        assert_allclose(shift, true_shift[c], rtol=0, atol=0.05)
        assert len(reg[cam]["per_frame"]["residual_px"]) == 31
    # tracks2d.csv is in the frames as they are: vouched-for samples where the truth says the landmarks appear
    spec = read_trial(folder)
    xy, _, _, status = read_tracks2d(folder / "out" / "tracks2d.csv", spec, 31)
    err = np.linalg.norm(xy - load_truth(folder).points2d_px, axis=-1)[(status == Status.TRACKED)]
    assert np.median(err) < 0.1  # sub-pixel tracking in the moving frames (the registration undone)
    assert (folder / "out" / "tracks2d_aligned.csv").is_file()


def test_sync_finds_the_late_camera_and_keeps_the_old_trial_toml(late_jittered_trial, tmp_path, capsys):
    folder = tmp_path / "trial"
    shutil.copytree(late_jittered_trial, folder)
    old = (folder / "trial.toml").read_bytes()
    assert main(["--quiet", "sync", "--dry-run", str(folder)]) == 0
    assert (folder / "trial.toml").read_bytes() == old
    assert main(["--quiet", "sync", str(folder)]) == 0
    assert "pair A-B" in capsys.readouterr().out
    assert (folder / "trial.previous.toml").read_bytes() == old
    spec = read_trial(folder)
    assert spec.time_offsets_s[0] == 0.0
    assert abs(spec.time_offsets_s[1] - 0.004) < 0.0005  # the acceptance: within 0.5 ms of 4 ms
    # run then triangulates at the common times, and its 3-D points are nearer the truth than without the offset
    truth = load_truth(folder)

    def median_error_mm():
        from kinodigit.outputs import read_points3d

        raw = read_points3d(folder / "out" / "points3d.csv", spec.landmarks)["raw_m"]
        return float(np.nanmedian(1000 * np.linalg.norm(raw - truth.positions_m, axis=-1)))

    before = median_error_mm()
    assert main(["--quiet", "run", str(folder)]) == 0
    after = json.loads((folder / "out" / "summary.json").read_text())
    assert after["alignment"]["time"]["time_offset_s"]["B"] == spec.time_offsets_s[1]
    assert not after["alignment"]["time"]["synchronised"]
    # a 4 ms offset at the athlete's speeds is a few mm; after sync the median is the still trial's (< 1 mm)
    assert median_error_mm() < 0.5 * before


@pytest.mark.parametrize("extra, match", [
    ([], r"out/tracks2d.csv: no tracks \(expected out/tracks2d.csv: run kinodigit track"),
    (["--set", "sync.max_offset_s=-1"], "max_offset_s: expected a positive number of seconds, got -1"),
])
def test_sync_bad_input_one_line_exit_2(small_trial, capsys, extra, match):
    import re

    old = (small_trial / "trial.toml").read_bytes()
    assert main(["--quiet", "sync", *extra, str(small_trial)]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err) and err.count("\n") == 1, err
    assert (small_trial / "trial.toml").read_bytes() == old and not (small_trial / "trial.previous.toml").exists()


def test_registration_off_by_a_setting(small_trial):
    inputs = load_trial_inputs(small_trial)
    off = apply_overrides(inputs.spec.settings, ["registration.enabled=false"])
    regs = register_inputs(inputs, settings=off)
    assert [r.registration for r in regs] == [None, None] and not any(r.applied for r in regs)
    on = register_inputs(inputs, settings=inputs.spec.settings)
    assert all(r.registration is not None and not r.applied for r in on)  # a still trial: measured, not moving
    # 31 frames: a screen of 12 spread over the trial found no motion, and the rest were not registered
    assert all("12 frames spread over the trial" in r.note for r in on)
    assert all(r.registration.n_frames == inputs.n_frames and not r.registration.shift_px.any() for r in on)
