"""Tests of whole-trial tracking through the pipeline (vision.multiview.track_trial, resume) and kinodigit.cmd_track."""

import json

import numpy as np

from calib import Status
from kinodigit.cli import main
from kinodigit.pipeline import load_trial_inputs, track_inputs
from kinodigit.settings import RunSettings, settings_from_dict


def test_track_command_writes_tracks_and_summary_and_resumes(small_trial, capsys):
    assert main(["-q", "track", str(small_trial), "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("camera") and "wrote" in out
    summary = json.loads((small_trial / "out" / "track_summary.json").read_text())
    assert summary["format_version"] == 1 and set(summary["per_camera"]) == {"A", "B"}
    checkpoints = sorted((small_trial / "out" / ".tracking").glob("*-r0.npz"))
    assert [p.name for p in checkpoints] == ["00-A-r0.npz", "01-B-r0.npz"]
    assert not list((small_trial / "out" / ".cache").glob("*.raw"))  # the frame cache is removed after the run
    # a second run with the same inputs loads every camera instead of tracking it again
    inputs = load_trial_inputs(small_trial)
    stamps = {p.name: p.stat().st_mtime_ns for p in checkpoints}
    again = track_inputs(inputs, settings=RunSettings(), workers=1)
    assert {p.name: p.stat().st_mtime_ns for p in checkpoints} == stamps  # loaded, not re-made
    with np.load(checkpoints[0]) as first:
        assert np.array_equal(again.status[0] != Status.MISSING, first["status"] != Status.MISSING)


def test_changed_seeds_invalidate_the_saved_result(small_trial):
    inputs = load_trial_inputs(small_trial)
    a = track_inputs(inputs, settings=settings_from_dict({"tracking": {"rounds": 0}}), workers=1)
    with open(small_trial / "seeds.csv") as fh:
        lines = fh.read().splitlines()
    # drop one camera-A seed: camera A must be tracked again, and that landmark goes missing there
    head, rows = lines[0], lines[1:]
    dropped = next(r for r in rows if r.startswith("A,"))
    (small_trial / "seeds.csv").write_text("\n".join([head] + [r for r in rows if r != dropped]) + "\n")
    b = track_inputs(load_trial_inputs(small_trial), settings=settings_from_dict({"tracking": {"rounds": 0}}), workers=1)
    k = inputs.spec.landmarks.index(dropped.split(",")[2])
    assert (a.status[0, :, k] != Status.MISSING).any() and (b.status[0, :, k] == Status.MISSING).all()


def test_joint_method_tracks_a_three_camera_trial_saves_and_resumes(tmp_path):
    """The joint 3-D tracker on a three-camera trial: accurate where it vouches, saved, loaded again."""
    import dataclasses

    from kinodigit import load_truth, make_synthetic_trial, read_trial, write_seeds
    from kinodigit.simulated_operator import simulated_clicks

    from .conftest import SMALL

    folder = tmp_path / "trial3"
    make_synthetic_trial(folder, settings=dataclasses.replace(SMALL, n_cameras=3, angle_deg=120.0))
    truth = load_truth(folder)
    write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=1),
                read_trial(folder))
    a = track_inputs(load_trial_inputs(folder), settings=settings_from_dict({"tracking": {"method": "joint"}}), workers=1)
    saved = folder / "out" / ".tracking" / "joint.npz"
    assert saved.is_file() and a.timings_s.keys() == {"track joint", "tracklets"}
    conf = np.isin(a.status, (Status.SEEDED, Status.TRACKED)) & truth.visible
    assert conf.sum() > 0.5 * truth.visible.sum()
    tracked = (a.status == Status.TRACKED) & truth.visible
    err = np.linalg.norm(a.xy_px - truth.points2d_px, axis=-1)
    # no vouched-for sample on a wrong marker; on the synthetic markers the tracker is ~0.1 px RMS
    # (benchmarks/results/track_joint.md), 0.5 px leaves room for the small trial's 6 px markers
    assert err[tracked].max() < 2.0 and np.sqrt(np.mean(err[tracked] ** 2)) < 0.5
    stamp = saved.stat().st_mtime_ns
    b = track_inputs(load_trial_inputs(folder), settings=settings_from_dict({"tracking": {"method": "joint"}}), workers=1)
    assert saved.stat().st_mtime_ns == stamp  # loaded, not made again
    assert np.array_equal(a.status, b.status)


def test_unknown_tracking_method_is_refused():
    import pytest

    with pytest.raises(ValueError, match=r"tracking\.method: expected one of auto, template, joint, got 'magic'"):
        settings_from_dict({"tracking": {"method": "magic"}})


def test_tracklet_completion_adds_samples_on_the_right_markers(small_trial):
    """Two cameras, template tracker: the named tracklets fill lost samples, none on a wrong marker."""
    from kinodigit import load_truth

    truth = load_truth(small_trial)
    inputs = load_trial_inputs(small_trial)
    on = track_inputs(inputs, workers=1, resume=False)
    off = track_inputs(inputs, settings=settings_from_dict({"tracking": {"tracklets": {"enabled": False}}}), workers=1,
                       resume=False)
    assert "tracklets" in on.timings_s and "tracklets" not in off.timings_s

    def confident(tr):
        return np.isin(tr.status, (Status.SEEDED, Status.TRACKED)) & truth.visible

    assert confident(on).sum() > confident(off).sum()
    err = np.linalg.norm(on.xy_px - truth.points2d_px, axis=-1)
    filled = (on.status == Status.TRACKED) & ~np.isin(off.status, (Status.SEEDED, Status.TRACKED))
    assert filled.sum() >= 100
    # every filled sample is on its own marker: well under the 2 px of a gross error (issue 3); the
    # synthetic markers are centred to ~0.1 px (benchmarks/results/tracking.md)
    assert np.nanmax(err[filled]) < 2.0 and np.sqrt(np.nanmean(err[filled] ** 2)) < 0.3


def test_finished_result_is_loaded_whole_and_remade_when_an_input_changes(small_trial, monkeypatch):
    """kinodigit run after kinodigit track loads the finished tracks (completion included) instead of redoing them."""
    import vision.multiview.tracking as tracking

    inputs = load_trial_inputs(small_trial)
    a = track_inputs(inputs, settings=RunSettings(), workers=1)
    final = small_trial / "out" / ".tracking" / "trial.npz"
    assert final.is_file() and "loaded" not in a.timings_s

    def no_work(*args, **kwargs):
        raise AssertionError("the finished result should have been loaded")

    monkeypatch.setattr(tracking, "_track_trial", no_work)
    b = track_inputs(load_trial_inputs(small_trial), settings=RunSettings(), workers=1)
    assert "loaded" in b.timings_s
    for name in ("xy_px", "score", "sigma_px", "status", "fb_gap_px", "flagged"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=name != "status" and name != "flagged"), name
    assert b.agreement == a.agreement and b.rounds == a.rounds and b.skipped == a.skipped
    assert (a.sigma_factors is None) == (b.sigma_factors is None)
    assert [sum(len(v) for v in d.values()) for d in b.anchors] == [sum(len(v) for v in d.values()) for d in a.anchors]
    # another setting is another result: tracked again (here: refused by the patched function)
    other = settings_from_dict({"tracking": {"rounds": 1}})
    import pytest

    with pytest.raises(AssertionError, match="should have been loaded"):
        track_inputs(load_trial_inputs(small_trial), settings=other, workers=1)
