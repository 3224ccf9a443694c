"""``kinodigit report TRIAL``: the report of a run, from its output files only."""

import csv
import shutil

import numpy as np

from kinematics import load_segment_table
import pytest
from numpy.testing import assert_allclose

from kinodigit.cli import main
from kinodigit.trial_report import read_run_outputs


@pytest.fixture(scope="module")
def run_trial_folder(small_trial_template, tmp_path_factory):
    dest = tmp_path_factory.mktemp("report") / "trial"
    shutil.copytree(small_trial_template, dest)
    shutil.rmtree(dest / "truth")  # a real trial has no truth: the report must not need it
    assert main(["-q", "run", str(dest)]) == 0
    return dest


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_report_is_written_from_the_outputs(run_trial_folder, capsys):
    folder = run_trial_folder
    assert main(["report", str(folder)]) == 0
    assert "report.html" in capsys.readouterr().out
    html = (folder / "out" / "report.html").read_text()
    r = read_run_outputs(folder)
    # whether the run has a centre of mass, from points3d.csv alone: a frame where every landmark of the
    # de Leva table has a smoothed position
    needed = set(load_segment_table(sex="male").landmarks)
    frames = {}
    for x in _csv(folder / "out" / "points3d.csv"):
        if x["landmark"] in needed and x["xs_m"]:
            frames.setdefault(x["frame"], set()).add(x["landmark"])
    have_com = any(v == needed for v in frames.values())
    assert html.count("<img ") == (6 if have_com else 3) and "Rigid segment lengths" in html
    assert ("No centre of mass" in html) == (not have_com)
    # the per-landmark table against the points3d.csv columns read independently
    rows = {x["landmark"]: x for x in _csv(folder / "out" / "report_points.csv")}
    p3 = _csv(folder / "out" / "points3d.csv")
    for name in ("l_knee", "r_ankle"):
        gaps = [float(x["ray_gap_m"]) for x in p3 if x["landmark"] == name and x["ray_gap_m"]]
        assert_allclose(float(rows[name]["ray_gap_median_mm"]), 1000 * np.median(gaps), rtol=1e-12)
    tr = {(x["camera"], x["landmark"]): x for x in _csv(folder / "out" / "report_tracks.csv")}
    t2 = _csv(folder / "out" / "tracks2d.csv")
    mine = [x["status"] for x in t2 if x["camera"] == "A" and x["landmark"] == "l_knee" and x["status"] != "missing"]
    assert float(tr[("A", "l_knee")]["lost"]) == mine.count("lost") / len(mine)  # exact: the same count
    com = _csv(folder / "out" / "report_com.csv")
    assert len(com) == r["com_m"].shape[0]


def test_report_of_a_trial_that_was_not_run(small_trial, capsys):
    assert main(["report", str(small_trial)]) == 2
    assert "points3d.csv: not found (run `kinodigit run` on the trial first)" in capsys.readouterr().err


def test_trial_report_renders_in_chromium(run_trial_folder, chromium_page):
    page, errors = chromium_page
    main(["report", str(run_trial_folder)])
    page.goto((run_trial_folder / "out" / "report.html").as_uri())
    imgs = page.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth])")
    assert len(imgs) >= 3 and all(c and w > 100 for c, w in imgs)
    page.screenshot(path=str(run_trial_folder / "out" / "report.png"), full_page=True)
    assert errors == []
