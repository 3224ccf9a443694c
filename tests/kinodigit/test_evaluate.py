import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinodigit import error_stats
from kinodigit.demo import simulated_clicks


def test_error_stats_by_hand():
    st = error_stats([1.0, 2.0, 2.0, np.nan, 7.0])
    assert_allclose(st.rms, np.sqrt((1 + 4 + 4 + 49) / 4), rtol=1e-15)  # exact arithmetic
    assert st.max == 7.0 and st.n == 4
    assert np.isnan(error_stats([np.nan]).rms) and error_stats([]).n == 0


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
    from kinodigit.demo import operator_reclicks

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
