"""The simulated operator (kinodigit.simulated_operator): its clicks, corrections, scores and rounds of review."""

import shutil

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, vouched
from kinodigit import load_truth, read_seeds, read_trial, run_trial, write_seeds
from kinodigit.simulated_operator import (
    OperatorRounds,
    format_rounds,
    operator_corrections,
    operator_reclicks,
    operator_rounds,
    round_rows,
    score_round,
    simulated_clicks,
)

TRACKED, SEEDED, CORRECTED, PREDICTED = int(Status.TRACKED), int(Status.SEEDED), int(Status.CORRECTED), \
    int(Status.PREDICTED)


def test_simulated_clicks_statistics():
    C, T, K = 2, 5, 400
    pts = np.zeros((C, T, K, 2))
    vis = np.ones((C, T, K), dtype=bool)
    vis[0, :2, 0] = False  # first visible at frame 2
    vis[1, :, 1] = False  # never visible in camera 1
    seeds = simulated_clicks(pts, vis, click_sigma_px=0.5, seed=4)
    assert len(seeds) == 2 * K - 1
    assert [s.frame for s in seeds if s.camera == 0 and s.landmark == 0] == [2]
    err = np.array([[s.x_px, s.y_px] for s in seeds])
    # 799 clicks x 2 axes: the sample SD of 1598 normals is within ~4% (3 sigma) of 0.5 px
    assert_allclose(err.std(), 0.5, rtol=0.06)
    again = simulated_clicks(pts, vis, click_sigma_px=0.5, seed=4)
    assert again == seeds  # deterministic from the seed


def test_simulated_clicks_bad_shapes():
    with pytest.raises(ValueError, match="expected shapes"):
        simulated_clicks(np.zeros((2, 3, 2)), np.ones((2, 3), bool))


def test_operator_reclicks_only_long_gaps_in_view():
    truth = np.arange(2 * 12 * 1 * 2, dtype=float).reshape(2, 12, 1, 2)
    vis = np.ones((2, 12, 1), dtype=bool)
    vis[1, 6:, 0] = False  # hidden: no click however long the gap
    tracks = truth.copy()
    tracks[0, 2:4] = np.nan  # 2 frames: left to gap filling
    tracks[0, 6:10] = np.nan  # 4 frames: clicked at 6
    tracks[1, 5:] = np.nan  # in view at 5 only, then hidden: too short
    seeds = operator_reclicks(tracks, truth, vis, click_sigma_px=0.0, min_run=3)
    assert [(s.camera, s.frame) for s in seeds] == [(0, 6)]
    assert (seeds[0].x_px, seeds[0].y_px) == tuple(truth[0, 6, 0])  # zero noise: the true point


def _hand_case():
    """One camera, 8 frames, 2 landmarks; truth by construction: every sample's error is set by hand."""
    rng = np.random.default_rng(11)
    truth = rng.uniform(50.0, 400.0, (1, 8, 2, 2))
    vis = np.ones((1, 8, 2), bool)
    status = np.full((1, 8, 2), TRACKED, np.int8)
    offset = np.zeros((1, 8, 2, 2))
    offset[0, 1, 0] = (3.0, 0.0)  # tracked, 3 px off: corrected
    offset[0, 2, 0] = (0.0, -2.0)  # exactly 2 px: not wrong (strictly farther is)
    offset[0, 3, 0] = (1.2, 1.2)  # 1.70 px: fine
    offset[0, 4, 0] = (0.0, 5.0)
    status[0, 4, 0] = PREDICTED  # flagged, 5 px off: not vouched for, not corrected
    offset[0, 5, 0] = (4.0, 0.0)
    status[0, 5, 0] = SEEDED  # the operator's own click, 4 px off: never corrected
    offset[0, 6, 1] = (0.0, 9.0)
    vis[0, 6, 1] = False  # hidden but vouched for, 9 px off: a hidden gross error (estimated, when asked to)
    offset[0, 7, 1] = (-2.5, 0.0)
    status[0, 7, 1] = int(Status.ESTIMATED)  # the operator's own estimate, 2.5 px off: theirs, not a tracker error
    tracks = truth + offset
    tracks[0, 0, 1] = np.nan  # vouched for with no position: wrong, corrected
    return tracks, status, truth, vis


def test_corrections_go_where_a_visible_vouched_for_non_click_is_more_than_2_px_off():
    tracks, status, truth, vis = _hand_case()
    fixes = operator_corrections(tracks, status, truth, vis, click_sigma_px=0.0)
    assert [(s.camera, s.frame, s.landmark) for s in fixes] == [(0, 0, 1), (0, 1, 0)]
    # asked to estimate hidden landmarks, the operator also puts an estimate where the hidden one was vouched for
    est = operator_corrections(tracks, status, truth, vis, click_sigma_px=0.0, estimate_sigma_px=0.0)
    assert [(s.frame, s.landmark, s.status) for s in est] == [
        (0, 1, int(Status.CORRECTED)), (1, 0, int(Status.CORRECTED)), (6, 1, int(Status.ESTIMATED))]
    assert (est[2].x_px, est[2].y_px) == tuple(truth[0, 6, 1])  # no noise asked for: the truth itself
    assert all(s.status == CORRECTED for s in fixes)
    for s in fixes:  # zero click noise: the true point
        assert (s.x_px, s.y_px) == tuple(truth[s.camera, s.frame, s.landmark])
    # a looser limit changes nothing here (the 2.5 px sample is the operator's estimate); a tighter one adds the
    # 2 px and 1.70 px samples
    assert [s.frame for s in operator_corrections(tracks, status, truth, vis, max_error_px=2.6,
                                                  click_sigma_px=0.0)] == [0, 1]
    assert [s.frame for s in operator_corrections(tracks, status, truth, vis, max_error_px=1.5,
                                                  click_sigma_px=0.0)] == [0, 1, 2, 3]
    before = (tracks.copy(), status.copy(), truth.copy(), vis.copy())
    operator_corrections(tracks, status, truth, vis, click_sigma_px=0.5, seed=2)
    for a, b in zip(before, (tracks, status, truth, vis)):
        np.testing.assert_array_equal(a, b)  # inputs untouched


def test_correction_noise_is_the_click_error():
    C, T, K = 2, 50, 20
    truth = np.zeros((C, T, K, 2))
    tracks = truth + 10.0  # every sample 14 px off
    status = np.full((C, T, K), TRACKED, np.int8)
    fixes = operator_corrections(tracks, status, truth, np.ones((C, T, K), bool), click_sigma_px=0.7, seed=5)
    assert len(fixes) == C * T * K
    err = np.array([[s.x_px, s.y_px] for s in fixes])
    # 4000 normals: the sample SD is within ~3.4 % (3 sigma) of 0.7 px, the mean within 0.04 px
    assert_allclose(err.std(), 0.7, rtol=0.04)
    assert abs(err.mean()) < 0.04
    assert operator_corrections(tracks, status, truth, np.ones((C, T, K), bool), click_sigma_px=0.7,
                                seed=5) == fixes  # deterministic from the seed


def test_score_round_by_hand():
    tracks, status, truth, vis = _hand_case()
    sc = score_round(tracks, status, truth, vis)
    # 15 visible: within 2 px and vouched for are frames 0, 2, 3, 6 and 7 of landmark 0 (tracked, exact or close)
    # and frames 1-5 of landmark 1: 10; wrong visible: (1,0) 3 px, (5,0) the 4 px click, (0,1) no position
    # ((7,1), 2.5 px off, is the operator's estimate: not a tracker error); hidden: (6,1)
    assert sc.coverage == 10 / 15
    assert (sc.gross_visible, sc.gross_hidden, sc.wrong_outside) == (3, 1, 4)
    clicked = np.zeros(vis.shape, bool)
    clicked[0, 1, 0] = clicked[0, 6, 1] = clicked[0, 3, 0] = True  # a wrong, a hidden wrong, a right sample
    assert score_round(tracks, status, truth, vis, clicked=clicked).wrong_outside == 2
    assert score_round(tracks, status, truth, vis, max_error_px=5.0).gross_visible == 1  # only the NaN one


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"tracks_px": np.zeros((1, 8, 2))}, ValueError, "expected shapes"),
    ({"status2d": np.zeros((1, 8, 3), np.int8)}, ValueError, "expected shapes"),
    ({"visible": np.ones((1, 8, 2), int)}, TypeError, "visible: expected a bool array"),
    ({"status2d": np.full((1, 8, 2), 3.0)}, TypeError, "status2d: expected an integer array"),
    ({"max_error_px": 0.0}, ValueError, "max_error_px: expected a finite number > 0"),
    ({"max_error_px": np.nan}, ValueError, "max_error_px"),
    ({"max_error_px": "2"}, TypeError, "max_error_px: expected a number"),
    ({"click_sigma_px": -0.1}, ValueError, "click_sigma_px: expected a finite number >= 0"),
    ({"click_sigma_px": True}, TypeError, "click_sigma_px: expected a number"),
])
def test_corrections_bad_input(kwargs, exc, match):
    tracks, status, truth, vis = _hand_case()
    args = {"tracks_px": tracks, "status2d": status, "points2d_px": truth, "visible": vis, **kwargs}
    with pytest.raises(exc, match=match):
        operator_corrections(**args)


def test_score_round_bad_clicked():
    tracks, status, truth, vis = _hand_case()
    with pytest.raises(ValueError, match="clicked: expected a bool array of shape"):
        score_round(tracks, status, truth, vis, clicked=np.zeros((1, 8), bool))


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"rounds": -1}, ValueError, "rounds: expected a whole number >= 0"),
    ({"rounds": True}, ValueError, "rounds"),
    ({"click_sigma_px": -1.0}, ValueError, "click_sigma_px"),
    ({"max_error_px": -2.0}, ValueError, "max_error_px"),
    ({"coverage_target": 1.5}, ValueError, r"coverage_target: expected a share in \(0, 1\]"),
    ({"coverage_target": 0.0}, ValueError, "coverage_target"),
    ({"seed": "1"}, TypeError, "seed: expected an int"),
])
def test_operator_rounds_bad_input(tmp_path, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        operator_rounds(tmp_path, **kwargs)  # checked before the folder is read


@pytest.fixture(scope="module")
def reviewed(small_trial_template, tmp_path_factory):
    folder = tmp_path_factory.mktemp("operator") / "trial"
    shutil.copytree(small_trial_template, folder)
    return folder, operator_rounds(folder, rounds=2, click_sigma_px=0.5, seed=1)


def test_rounds_record_is_consistent(reviewed):
    folder, res = reviewed
    assert isinstance(res, OperatorRounds)
    truth = load_truth(folder)
    assert res.full_manual_clicks == int(truth.visible.sum())
    r0 = res.rounds[0]
    # round 0: one click per landmark and camera where it is ever visible, no correction
    assert (r0.round, r0.corrections, r0.wrong_outside_before) == (0, 0, None)
    assert r0.new_seeds == int(truth.visible.any(axis=1).sum())
    total = 0
    for n, r in enumerate(res.rounds):
        total += r.new_seeds + r.corrections
        assert r.round == n and r.clicks == total
        assert r.clicks_share == total / res.full_manual_clicks
    assert len(res.rounds) == 3 or res.converged  # it stops early only when done
    # seeds.csv holds the last run's clicks: one per camera, frame and landmark (a later click replaces one)
    spec = read_trial(folder)
    on_file = sorted((s.camera, s.frame, s.landmark, s.status) for s in read_seeds(folder, spec))
    assert on_file == sorted((s.camera, s.frame, s.landmark, s.status) for s in res.seeds)
    assert len(on_file) <= total
    # the last round's figures are the last run's, recomputed here from its arrays
    run = res.last_run
    err = np.linalg.norm(run.tracks_px - truth.points2d_px, axis=-1)
    ok = vouched(run.status2d)
    last = res.rounds[-1]
    assert last.coverage == float((truth.visible & ok & (err <= 2.0)).sum()) / res.full_manual_clicks
    wrong = ok & ~(err <= 2.0)
    assert (last.gross_visible, last.gross_hidden) == ((wrong & truth.visible).sum(), (wrong & ~truth.visible).sum())
    rows = round_rows(res)
    assert [row["clicks_pct"] for row in rows] == [100.0 * r.clicks_share for r in res.rounds]
    assert "coverage %" in format_rounds(res) and str(res.full_manual_clicks) in format_rounds(res)


@pytest.mark.xfail(strict=True, reason=(
    "measured on the small trial: round 1's re-clicks (10) and correction (1) leave 1 wrong vouched-for sample "
    "outside them, 0 before: the re-click at camera 1, frame 16 of landmark 22 (in view for one frame after an "
    "occlusion) tracks frame 17 2.51 px off. The correction alone raises nothing (the next test). A new seed "
    "adds vouched-for samples, so a round with re-clicks can add wrong ones"))
def test_review_rounds_do_not_raise_wrong_samples_elsewhere(reviewed):
    """Every review round (re-clicks and corrections) against the run before, away from the round's clicks."""
    _, res = reviewed
    for r in res.rounds[1:]:
        assert r.wrong_outside <= r.wrong_outside_before, res.rounds


@pytest.fixture(scope="module")
def first_run(small_trial_template, tmp_path_factory):
    folder = tmp_path_factory.mktemp("first") / "trial"
    shutil.copytree(small_trial_template, folder)
    return folder, operator_rounds(folder, rounds=0, click_sigma_px=0.5, seed=1)


@pytest.mark.parametrize("max_error_px", [2.0, 1.0])
def test_a_correction_fixes_its_sample_and_never_raises_wrong_samples_elsewhere(first_run, tmp_path, max_error_px):
    """Issue 20, item 3: corrections alone, from the first run; the wrong vouched-for samples away from them."""
    template, res = first_run
    folder = tmp_path / "trial"
    shutil.copytree(template, folder)
    truth = load_truth(folder)
    run0 = res.last_run
    fixes = operator_corrections(run0.tracks_px, run0.status2d, truth.points2d_px, truth.visible,
                                 max_error_px=max_error_px, click_sigma_px=0.5, seed=3)
    assert fixes, "the first run has no wrong sample to correct"
    clicked = np.zeros(truth.visible.shape, bool)
    for s in fixes:
        clicked[s.camera, s.frame, s.landmark] = True
    kw = {"clicked": clicked, "max_error_px": max_error_px}
    before = score_round(run0.tracks_px, run0.status2d, truth.points2d_px, truth.visible, **kw)
    write_seeds(folder, [*res.seeds, *fixes], read_trial(folder))
    run1 = run_trial(folder)
    after = score_round(run1.tracks_px, run1.status2d, truth.points2d_px, truth.visible, **kw)
    for s in fixes:  # the corrected sample is the click (within the click noise of the truth)
        assert run1.status2d[s.camera, s.frame, s.landmark] == CORRECTED
        assert np.linalg.norm(run1.tracks_px[s.camera, s.frame, s.landmark] - (s.x_px, s.y_px)) < 1e-6
    assert after.wrong_outside <= before.wrong_outside, (len(fixes), before, after)
