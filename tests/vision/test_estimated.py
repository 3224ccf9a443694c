import numpy as np
import pytest

from calib import Status
from vision import apply_estimates

S, C, T_, P, L, E = (int(Status.SEEDED), int(Status.CORRECTED), int(Status.TRACKED), int(Status.PREDICTED),
                     int(Status.LOST), int(Status.ESTIMATED))


def _tracks(status_row, x_row):
    st = np.array(status_row, np.int8)[:, None]
    xy = np.zeros((len(x_row), 1, 2))
    xy[:, 0, 0] = x_row
    xy[st[:, 0] == L] = np.nan
    return xy, np.full(st.shape, 0.2), np.full(st.shape, 0.95), st


def test_a_run_that_disagrees_is_flagged_out_to_the_next_click_and_the_first_sample_not_vouched_for():
    # frames 0..9: a click at 1, a tracked run 2..6 (on the occluder: 20 px from the estimate at frame 4),
    # lost at 7, a correction at 8, tracked at 9
    xy, sig, sc, st = _tracks([T_, S, T_, T_, T_, T_, T_, L, C, T_], [0, 1, 2, 3, 4, 5, 6, 0, 8, 9])
    before = (xy.copy(), sig.copy(), sc.copy(), st.copy())
    out = apply_estimates(xy, sig, sc, st, {0: [(4, 24.0, 0.0)]}, estimated_sigma_px=3.0)
    assert out.status[:, 0].tolist() == [T_, S, P, P, E, P, P, L, C, T_]
    assert out.flagged[:, 0].tolist() == [False, False, True, True, False, True, True, False, False, False]
    assert out.xy_px[4, 0].tolist() == [24.0, 0.0] and out.sigma_px[4, 0] == 3.0 and np.isnan(out.score[4, 0])
    (cut,) = out.cuts
    assert (cut.landmark, cut.frame, cut.first, cut.last) == (0, 4, 2, 6)
    np.testing.assert_allclose(cut.distance_px, 20.0, rtol=1e-12)  # exact geometry: |24 - 4|
    # the flagged samples keep the tracker's positions for review; nothing given is changed
    np.testing.assert_array_equal(out.xy_px[[2, 3, 5, 6], 0, 0], [2, 3, 5, 6])
    for a, b in zip(before, (xy, sig, sc, st)):
        np.testing.assert_array_equal(a, b)


def test_a_run_that_agrees_within_three_combined_sigmas_stays_vouched_for():
    # 3 * hypot(3, 0.2) = 9.02 px: a run 9.0 px away agrees, one 9.1 px away does not
    xy, sig, sc, st = _tracks([S, T_, T_, T_], [0, 1, 2, 3])
    keep = apply_estimates(xy, sig, sc, st, {0: [(2, 11.0, 0.0)]}, estimated_sigma_px=3.0)
    assert keep.status[:, 0].tolist() == [S, T_, E, T_] and keep.cuts == ()
    cut = apply_estimates(xy, sig, sc, st, {0: [(2, 11.1, 0.0)]}, estimated_sigma_px=3.0)
    assert cut.status[:, 0].tolist() == [S, P, E, P]


def test_an_estimate_where_the_tracker_has_nothing_fills_that_frame_only():
    xy, sig, sc, st = _tracks([S, T_, L, L, T_], [0, 1, 0, 0, 4])
    out = apply_estimates(xy, sig, sc, st, {0: [(3, 3.0, 0.5)]}, estimated_sigma_px=2.5)
    assert out.status[:, 0].tolist() == [S, T_, L, E, T_] and out.sigma_px[3, 0] == 2.5 and out.cuts == ()


@pytest.mark.parametrize("kwargs, estimates, exc, match", [
    ({}, [(0, 1.0, 1.0)], TypeError, "estimates: expected a mapping"),
    ({}, {5: [(0, 1.0, 1.0)]}, ValueError, "estimates: unknown landmark 5"),
    ({}, {0: [(0, 1.0)]}, ValueError, r"estimates\[0\]: expected \(frame, x_px, y_px\)"),
    ({}, {0: [(9, 1.0, 1.0)]}, ValueError, r"estimates\[0\]: frame 9 is not a frame index 0..3"),
    ({}, {0: [(1.5, 1.0, 1.0)]}, ValueError, "frame 1.5 is not a frame index"),
    ({}, {0: [(1, np.nan, 1.0)]}, ValueError, r"frame 1: expected a finite"),
    ({}, {0: [(0, 1.0, 1.0)]}, ValueError, "frame 0 holds a click"),
    ({"estimated_sigma_px": 0.0}, {0: [(1, 1.0, 1.0)]}, ValueError, "estimated_sigma_px: expected a positive"),
    ({"estimated_sigma_px": True}, {0: [(1, 1.0, 1.0)]}, ValueError, "estimated_sigma_px: expected a positive"),
])
def test_bad_estimates(kwargs, estimates, exc, match):
    xy, sig, sc, st = _tracks([S, T_, T_, T_], [0, 1, 2, 3])
    with pytest.raises(exc, match=match):
        apply_estimates(xy, sig, sc, st, estimates, **kwargs)


@pytest.mark.parametrize("which, match", [
    ("xy", r"xy_px: expected shape \(T, K, 2\)"), ("sigma", r"sigma_px: expected shape \(4, 1\)"),
    ("status", "status: expected an integer array"),
])
def test_bad_track_arrays(which, match):
    xy, sig, sc, st = _tracks([S, T_, T_, T_], [0, 1, 2, 3])
    if which == "xy":
        xy = xy[..., 0]
    elif which == "sigma":
        sig = sig[:2]
    else:
        st = st.astype(float)
    with pytest.raises((ValueError, TypeError), match=match):
        apply_estimates(xy, sig, sc, st, {0: [(1, 1.0, 1.0)]})
