"""``kinodigit bench`` on a reduced matrix: the report, its CSV files and its figures come from the run."""

import csv
import math
import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinodigit.bench import METHODS, QUICK_OPTIONS, Scenario, operator_sigma_px, run_bench, scenario_matrix

TINY = {**QUICK_OPTIONS, "duration_s": 0.15, "image_size": (640, 480)}


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    scenarios = [Scenario("base", "base", "", tuple(sorted(TINY.items()))),
                 Scenario("noise_sigma=6.0", "noise_sigma", 6.0, tuple(sorted({**TINY, "noise_sigma": 6.0}.items()))),
                 Scenario("calibration=estimated", "calibration", "estimated", tuple(sorted(TINY.items())),
                          "estimated")]
    results, report = run_bench(out, scenarios=scenarios, command="pytest reduced matrix", operator_rounds=1)
    return results, report, out


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_matrices():
    full = scenario_matrix()
    assert full[0].name == "base" and len({s.name for s in full}) == len(full) == 13
    assert {s.factor for s in full} >= {"angle_deg", "distance_m", "noise_sigma", "blur_sigma_px", "k1", "fps",
                                        "n_cameras", "calibration", "limb_girth"}
    assert all(dict(s.options)["noise_sigma"] in (1.0, 3.0, 6.0) for s in full)
    assert [s.synth_settings().angle_deg for s in full if s.factor == "angle_deg"] == [30.0, 60.0, 120.0]


def test_operator_error_follows_the_paper():
    # 2 mm on a 520 mm wide digitizer image (10.4 mm film x 50) as the 95th percentile of the radial error
    assert_allclose(operator_sigma_px(520.0), 2.0 / math.sqrt(-2 * math.log(0.05)), rtol=1e-12)


def test_report_files_and_numbers_come_from_the_run(bench):
    results, report, out = bench
    assert report == out / "report.html" and report.stat().st_size > 20_000
    rows = _csv(out / "scenarios.csv")
    assert [(r["scenario"], r["method"]) for r in rows] == [(res.scenario.name, m) for res in results for m in METHODS]
    for r in rows:
        res = next(x for x in results if x.scenario.name == r["scenario"])
        for col in ("3d_mm_rms", "com_mm_rms", "2d_px_rms", "segment_sd_mm"):
            v = res.metrics[r["method"]][col]
            if math.isfinite(v):
                assert float(r[col]) == v  # exact: the CSV writes repr of the float
            else:
                assert r[col] == ""
    for name in ("fig_noise", "fig_landmarks", "fig_stick", "fig_residual", "fig_reprojection", "calibration",
                 "timings"):
        assert (out / f"{name}.csv").stat().st_size > 0
    cal = _csv(out / "calibration.csv")
    # the DLT from 16 control-point clicks sits at its Cramer-Rao bound, 1.0-1.1 % RMS of the camera distance
    # (benchmarks/results/calibration.md): one draw is above 3.5 % with a chance of about 1e-3
    assert [c["camera"] for c in cal] == ["A", "B"] and all(float(c["centre_error_pct"]) < 3.5 for c in cal)


def test_the_manual_baseline_has_the_operator_error_it_was_given(bench):
    """Truth by construction: manual clicks are truth + N(0, sigma) per axis, so their radial RMS is sigma * sqrt(2)."""
    results, _, _ = bench
    for res in results:
        m = res.metrics["manual"]
        sig = operator_sigma_px(640.0)
        assert_allclose(m["operator_sigma_px"], sig)
        # ~650 clicks: the RMS of a chi distribution with 2 degrees of freedom is within a few % of sqrt(2) sigma
        assert_allclose(m["2d_px_rms"], math.sqrt(2) * sig, rtol=0.08)
        assert m["clicks"] > 10 * res.metrics["ours"]["clicks"]  # every visible sample, against one per landmark
        assert res.metrics["ours"]["2d_px_rms"] < m["2d_px_rms"]  # the tracker beats the paper's operator


def test_paper_processing_shares_our_tracks_but_not_our_3d(bench):
    results, _, _ = bench
    base = results[0]
    assert base.metrics["paper"]["2d_px_rms"] == base.metrics["ours"]["2d_px_rms"]
    assert base.metrics["paper"]["3d_mm_rms"] != base.metrics["ours"]["3d_mm_rms"]
    assert np.all(np.isfinite(base.per_landmark_mm["ours"]) | np.isnan(base.per_landmark_mm["ours"]))


def test_tracker_baselines_run_on_the_same_clicks(bench):
    results, _, _ = bench
    for res in results:
        ours = res.metrics["ours"]
        for m in ("skimage", "csrt"):
            b = res.metrics[m]
            assert b["clicks"] == ours["clicks"]
            # neither simple tracker ever doubts: it follows every seeded landmark to the end of the trial (nothing
            # lost in view but the landmarks never clicked), and with identical markers it ends on wrong ones: more
            # vouched-for samples far off, and a larger error, than ours
            assert b["lost_fraction"] <= ours["lost_fraction"] + 0.05
            assert b["unflagged_gross"] > ours["unflagged_gross"] and b["2d_px_rms"] > 2 * ours["2d_px_rms"]
            assert np.isfinite(res.per_landmark_mm[m]).any()
    # both rendered with the same noise stream: the baselines' rows differ from ours and from each other
    assert len({res.metrics[m]["2d_px_rms"] for m in ("ours", "skimage", "csrt") for res in results[:1]}) == 3


def test_the_operator_rounds_go_into_the_report(bench):
    """``operator.csv`` and the report's table hold the simulated operator's rounds on a copy of the first trial."""
    from kinodigit import load_truth
    from kinodigit.simulated_operator import ROUND_COLUMNS

    results, report, out = bench
    rows = _csv(out / "operator.csv")
    assert list(rows[0]) == list(ROUND_COLUMNS) and 1 <= len(rows) <= 2  # round 0, and one review round at most
    full = int(load_truth(out / "trials" / "base-operator").visible.sum())
    assert rows[0]["round"] == "0" and rows[0]["wrong_outside_before"] == ""
    assert int(rows[0]["clicks"]) == results[0].clicks  # the scenario's own clicks: same sigma and seed
    for r in rows:
        assert float(r["clicks_pct"]) == 100.0 * int(r["clicks"]) / full
    text = report.read_text(encoding="utf-8")
    assert "Simulated operator (base)" in text and f"over the {full} of a fully manual digitization" in text
    assert (out / "trials" / "base" / "seeds.csv").read_text() != "" and (out / "trials" / "base-operator").is_dir()


@pytest.mark.parametrize("rounds", [-1, True, 1.5])
def test_run_bench_bad_operator_rounds(tmp_path, rounds):
    with pytest.raises(ValueError, match="operator_rounds: expected a whole number >= 0"):
        run_bench(tmp_path, scenarios=[Scenario("a", "base", "", ())], operator_rounds=rounds)


def test_quick_runs_the_tracker_baselines_on_its_first_scenario_only(tmp_path, monkeypatch):
    import kinodigit.bench.run as run_mod

    seen = []

    def fake(sc, folder, *, progress=None, trackers=True):
        seen.append((sc.name, trackers))
        if len(seen) == 2:
            raise RuntimeError("stop")  # the flags are what this test wants, not a report
        return None

    monkeypatch.setattr(run_mod, "run_scenario", fake)
    two = [Scenario("a", "base", "", ()), Scenario("b", "noise_sigma", 6.0, ())]
    for quick, expected in ((True, [("a", True), ("b", False)]), (False, [("a", True), ("b", True)])):
        seen.clear()
        with pytest.raises(RuntimeError, match="stop"):
            run_mod.run_bench(tmp_path, quick=quick, scenarios=two)
        assert seen == expected


def test_report_renders_in_chromium_with_every_plot(bench, chromium_page):
    _, report, out = bench
    page, errors = chromium_page
    page.goto(report.as_uri())
    page.wait_for_load_state("load")
    imgs = page.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.alt])")
    assert len(imgs) >= 5 and all(c and w > 100 for c, w, _ in imgs), imgs
    assert page.locator("table").count() >= 3
    shots = Path(os.environ.get("KINODIGIT_SCREENSHOT_DIR", out))
    shots.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(shots / "bench-report.png"), full_page=True)
    assert errors == []
