"""The benchmark's simple trackers (``kinodigit.bench.trackers``) on a marker moving on a known path."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status
from kinodigit.bench.trackers import run_csrt, run_hold, run_skimage
from vision import ArrayFrames

T, H, W = 12, 120, 160
STEP = np.array([2.3, 1.1])  # px per frame
START = np.array([40.2, 50.7])


def _frames():
    """A bright Gaussian disk (sigma 3 px) on a textured background, moving STEP px per frame from START."""
    rng = np.random.default_rng(5)
    background = 0.3 + 0.05 * rng.standard_normal((H, W))
    yy, xx = np.mgrid[:H, :W]
    out = []
    for t in range(T):
        x, y = START + t * STEP
        out.append(background + 0.6 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 3.0**2)))
    return ArrayFrames(np.clip(np.stack(out), 0, 1)), START + np.arange(T)[:, None] * STEP


@pytest.mark.parametrize("fn, kw, tol_px", [
    # NCC with a 3x3 quadratic peak fit: biased towards whole pixels, by up to 0.35 px on this 3 px disk
    (run_skimage, {"half_px": 8, "radius_px": 6}, 0.5),
    (run_csrt, {"half_px": 8}, 1.0),  # CSRT boxes are whole pixels: within a pixel
])
def test_trackers_follow_a_moving_marker(fn, kw, tol_px):
    frames, truth = _frames()
    xy, st, sig = fn(frames, {0: [(2, *truth[2])]}, 2, **kw)
    assert xy.shape == (T, 2, 2) and st.shape == (T, 2) and np.isnan(sig).all()
    assert (st[:2, 0] == Status.MISSING).all() and st[2, 0] == Status.SEEDED and (st[3:, 0] == Status.TRACKED).all()
    assert (st[:, 1] == Status.MISSING).all() and np.isnan(xy[:, 1]).all()  # a landmark without a click
    assert_allclose(xy[2:, 0], truth[2:], atol=tol_px)


def test_hold_holds_the_click_and_clicks_may_carry_a_status():
    frames, truth = _frames()
    xy, st, _ = run_hold(frames, {0: [(5, 10.0, 20.0, int(Status.CORRECTED)), (3, *truth[3])]}, 1)
    assert_allclose(xy[3:, 0], np.broadcast_to(truth[3], (T - 3, 2)))  # the earliest click, held
    assert st[3, 0] == Status.SEEDED and (st[4:, 0] == Status.TRACKED).all() and np.isnan(xy[:3, 0]).all()
