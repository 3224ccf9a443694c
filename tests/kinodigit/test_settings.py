"""The settings tree (``kinodigit.settings``): one nested structure, read from trial.toml, --set and printed.

Truth by construction: the tree's TOML reads back to the same tree, every
key is documented, and a value set in ``trial.toml``'s ``[settings]`` reaches
the stage that uses it (the three-camera joint path included, which before
issue 19 built its own default tracker settings).
"""

import csv
import dataclasses
import json
import shutil
import tomllib

import numpy as np
import pytest

from kinodigit import TrialError, load_truth, make_synthetic_trial, read_trial, write_seeds, write_trial
from kinodigit.cli import main
from kinodigit.simulated_operator import simulated_clicks
from kinodigit.settings import (
    ReconstructionSettings,
    RunSettings,
    apply_overrides,
    settings_diff,
    settings_from_dict,
    settings_to_dict,
    settings_to_toml,
)

from .conftest import SMALL


def _sections(obj, path=""):
    yield path, obj
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            yield from _sections(v, f"{path}.{f.name}" if path else f.name)


def test_the_tree_reads_back_from_its_toml():
    changed = apply_overrides(RunSettings(), ["tracking.template.min_score=0.8", "smoothing.method=gram",
                                              "tracking.tracklets.enabled=false", "body.release_landmark=r_hand"])
    for tree in (RunSettings(), changed):
        assert settings_from_dict(tomllib.loads(settings_to_toml(tree))) == tree
    assert settings_diff(changed, RunSettings()) == {
        "tracking": {"template": {"min_score": 0.8}, "tracklets": {"enabled": False}},
        "smoothing": {"method": "gram"}, "body": {"release_landmark": "r_hand"}}


def test_every_key_has_a_unit_or_meaning_in_the_printed_tree():
    text = settings_to_toml(RunSettings())
    keys = [line.split(" = ")[0] for line in text.splitlines() if " = " in line]
    commented = [line.split(" = ")[0] for line in text.splitlines() if " = " in line and "  # " in line]
    assert keys and keys == commented  # each key's line carries its description
    sections = list(_sections(RunSettings()))
    n_subsections = sum(dataclasses.is_dataclass(getattr(s, f.name)) for _, s in sections for f in dataclasses.fields(s))
    assert sum(len(dataclasses.fields(s)) for _, s in sections) - n_subsections == len(keys)  # sections are no keys


def test_times_are_per_second_where_the_frame_rate_is_known():
    names = [f"{p}.{f.name}" for p, s in _sections(RunSettings()) for f in dataclasses.fields(s)]
    assert not [n for n in names if "per_frame" in n]
    assert ReconstructionSettings(max_gap_s=0.1).max_gap_frames(100.0) == 10
    assert ReconstructionSettings(max_gap_s=0.1).max_gap_frames(50.0) == 5


@pytest.mark.parametrize("assignment, match", [
    ("tracking.template.min_scor=0.8", r"tracking\.template\.min_scor: unknown setting \(expected one of template_half_px"),
    ("tracking.template.min_score=high", r"tracking\.template\.min_score: expected a float, got 'high'"),
    ("tracking.rounds=1.5", r"tracking\.rounds: expected an int, got 1\.5"),
    ("tracking.template.min_score=0.2", r"tracking\.template\.lost_score: expected a value below min_score=0\.2"),
    ("smoothing.method=wiggle", r"smoothing\.method: expected one of butterworth, auto, gram, spline, quintic"),
    ("tracking=3", r"tracking: expected a table of settings, got 3"),
    ("min_score", r"--set 'min_score': expected section\.key=value"),
])
def test_bad_assignments_name_the_key(assignment, match):
    with pytest.raises(ValueError, match=match):
        apply_overrides(RunSettings(), [assignment])


TRIAL = ('format_version = 1\nname = "t"\nfps = 100\nlandmarks = ["a", "b"]\n[[cameras]]\nname = "A"\n'
         'frames = "f/A"\n')


def test_trial_settings_round_trip_and_bad_keys_name_their_line(tmp_path):
    (tmp_path / "trial.toml").write_text(TRIAL + '[settings.tracking.template]\nmin_score = 0.8\n'
                                                 '[settings.smoothing]\ncutoff_hz = 6\n')
    spec = read_trial(tmp_path)
    assert spec.settings.tracking.template.min_score == 0.8 and spec.settings.smoothing.cutoff_hz == 6.0
    write_trial(tmp_path, spec)
    assert read_trial(tmp_path) == spec
    (tmp_path / "trial.toml").write_text(TRIAL + '[settings.tracking.template]\nmin_score = 0.8\nsearch_px = 3\n')
    with pytest.raises(TrialError, match=r"trial\.toml: line 10: \[settings\.tracking\.template\] search_px: unknown "
                                         r"setting"):
        read_trial(tmp_path)
    (tmp_path / "trial.toml").write_text(TRIAL + '[settings.smoothing]\ncutoff_hz = "low"\n')
    with pytest.raises(TrialError, match=r"line 9: \[settings\.smoothing\] cutoff_hz: expected a float, got 'low'"):
        read_trial(tmp_path)


def test_the_settings_command_prints_the_tree_of_a_trial(tmp_path, capsys):
    (tmp_path / "trial.toml").write_text(TRIAL + '[settings.tracking]\nrounds = 1\n')
    assert main(["settings", str(tmp_path), "--changed", "--set", "smoothing.method=gram"]) == 0
    assert tomllib.loads(capsys.readouterr().out) == {"tracking": {"rounds": 1}, "smoothing": {"method": "gram"}}
    assert main(["settings", str(tmp_path), "--set", "smoothing.metod=gram"]) == 2
    assert "smoothing.metod: unknown setting" in capsys.readouterr().err


def test_a_template_setting_in_trial_toml_reaches_the_joint_tracker_of_three_cameras(tmp_path):
    """With three cameras the default method is joint: the trial's tracker settings must reach it (issue 19's bug)."""
    folder = tmp_path / "trial3"
    make_synthetic_trial(folder, settings=dataclasses.replace(SMALL, n_cameras=3, angle_deg=120.0, duration_s=0.1))
    truth = load_truth(folder)
    write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=1),
                read_trial(folder))
    with open(folder / "trial.toml", "a", encoding="utf-8") as fh:
        fh.write("\n[settings.tracking.template]\nseed_sigma_px = 0.9\n")  # a key that `kinodigit settings` prints
    assert main(["-q", "track", str(folder), "--workers", "1", "--set", "tracking.tracklets.enabled=false"]) == 0
    summary = json.loads((folder / "out" / "track_summary.json").read_text())
    assert summary["settings"]["tracking"]["template"]["seed_sigma_px"] == 0.9
    assert summary["settings"]["tracking"]["method"] == "auto" and summary["settings"]["tracking"]["tracklets"] == \
        {**settings_to_dict(RunSettings())["tracking"]["tracklets"], "enabled": False}
    with open(folder / "out" / "tracks2d.csv", encoding="utf-8") as fh:
        seeded = [float(r["sigma_px"]) for r in csv.DictReader(fh) if r["status"] == "seeded"]
    # the joint tracker gives its clicks the tracker's seed sigma: 0.9 here, 0.5 had the default reached it
    assert seeded and np.allclose(seeded, 0.9)


def test_run_records_the_tree_it_used(small_trial):
    shutil.rmtree(small_trial / "out", ignore_errors=True)
    assert main(["-q", "run", str(small_trial), "--smoother", "gram", "--set", "smoothing.gram_window=7",
                 "--set", "tracking.rounds=0"]) == 0
    used = json.loads((small_trial / "out" / "summary.json").read_text())["settings"]
    assert used["smoothing"]["method"] == "gram" and used["smoothing"]["gram_window"] == 7
    assert used["tracking"]["rounds"] == 0 and used == settings_to_dict(
        apply_overrides(RunSettings(), ["smoothing.method=gram", "smoothing.gram_window=7", "tracking.rounds=0"]))
