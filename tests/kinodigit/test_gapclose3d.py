"""Tests of kinodigit.gapclose3d: identical markers through known cameras, hidden from every camera at once."""

import numpy as np
import pytest

from calib import Status, look_at_camera, project
from kinodigit.gapclose3d import GapCloseSettings, close_gaps_3d, link_tracklets
from vision import extract_template

SIZE = (640, 480)
T = 30


def _cameras(n=3):
    angles = np.deg2rad([0, 100, 220][:n])
    return [look_at_camera(f"C{i}", position_m=(6 * np.cos(a), 6 * np.sin(a), 1.2), target_m=(0, 0, 1),
                           image_size=SIZE, focal_px=1200) for i, a in enumerate(angles)]


def _render(points_px):
    """Grey frame with a white disk in a dark ring (identical markers) at every finite point."""
    img = np.full((SIZE[1], SIZE[0]), 0.45, np.float32)
    for x, y in points_px:
        if not (np.isfinite(x) and 8 <= x < SIZE[0] - 8 and 8 <= y < SIZE[1] - 8):
            continue
        i, j = int(y) - 8, int(x) - 8
        yy, xx = np.mgrid[i : i + 18, j : j + 18]
        r = np.hypot(xx - x, yy - y)
        patch = img[i : i + 18, j : j + 18]
        patch[...] = np.where(r <= 6.5, 0.05, patch)  # dark ring
        patch[...] = np.where(r <= 4.5, 0.95 - np.clip(r - 3.5, 0.0, 1.0) * 0.9, patch)  # white disk, soft edge
    return img


def _trial(X, hidden, cams):
    """Frames, tracker output (lost from the first hidden frame on) and seed templates for truth X (T, K, 3)."""
    xy_true = np.stack([project(X, c) for c in cams])  # (C, T, K, 2)
    shown = np.where(hidden[None, ..., None], np.nan, xy_true)
    frames = [[_render(shown[c, t]) for t in range(X.shape[0])] for c in range(len(cams))]
    st = np.full(xy_true.shape[:3], int(Status.TRACKED), np.int8)
    st[:, 0] = int(Status.SEEDED)
    xy = xy_true.copy()
    for k in range(X.shape[1]):
        hid = np.flatnonzero(hidden[:, k])
        if hid.size:  # the tracker lost it at the occlusion and never found it again
            st[:, hid[0]:, k] = int(Status.LOST)
            xy[:, hid[0]:, k] = np.nan
    templates = {(c, k): extract_template(frames[c][0], xy_true[c, 0, k], half_px=8)
                 for c in range(len(cams)) for k in range(X.shape[1])}
    keys = [{k: {0} for k in range(X.shape[1])} for _ in cams]
    return frames, xy, st, templates, keys, xy_true


def _body(K=4):
    t = np.arange(T)[:, None]
    base = np.array([[0.0, 0.0, 1.0], [0.3, 0.25, 1.2], [-0.35, 0.1, 0.7], [0.1, -0.3, 1.5]])[:K]
    drift = np.stack([0.02 * t, 0.005 * t, 0.002 * t], axis=-1)  # 2 m/s at 100 frames/s, the whole body
    return base[None] + drift


def test_a_landmark_hidden_from_every_camera_is_relinked_after_the_gap():
    cams = _cameras(3)
    X = _body()
    hidden = np.zeros(X.shape[:2], dtype=bool)
    hidden[10:18, 1] = True  # 8 frames out of every view
    frames, xy, st, templates, keys, xy_true = _trial(X, hidden, cams)
    out = close_gaps_3d(frames, xy, st, cams, keys, templates=templates)
    assert all(set(a) == {1} for a in out)  # only the lost landmark, in every camera
    for c, a in enumerate(out):
        rows = a[1]
        frames_c = [r[0] for r in rows]
        assert frames_c[0] == 18  # the first frame it is seen again
        assert np.all(np.diff(frames_c) >= 5)  # anchor_spacing apart
        for t, x, y, code in rows:
            assert code == Status.TRACKED
            # 0.3 px: sub-pixel NCC on a noise-free, symmetric 9 px disk is far better than this
            assert np.hypot(x - xy_true[c, t, 1, 0], y - xy_true[c, t, 1, 1]) < 0.3


def test_a_two_camera_trial_is_relinked_too():
    cams = _cameras(2)
    X = _body()
    hidden = np.zeros(X.shape[:2], dtype=bool)
    hidden[8:14, 2] = True
    frames, xy, st, templates, keys, xy_true = _trial(X, hidden, cams)
    out = close_gaps_3d(frames, xy, st, cams, keys, templates=templates)
    for c, a in enumerate(out):
        assert set(a) == {2}
        assert a[2][0][0] == 14
        t, x, y, _ = a[2][0]
        assert np.hypot(x - xy_true[c, t, 2, 0], y - xy_true[c, t, 2, 1]) < 0.3  # as above


def _crossing():
    """Landmarks 1 and 2 move towards each other and pass (2 cm apart) in the middle of their common gap."""
    X = _body()
    t = np.arange(T)
    X[:, 1] = np.stack([-0.3 + 0.03 * (t - 5), 0.0 * t + 0.1, 0.0 * t + 1.0], axis=-1)  # +x
    X[:, 2] = np.stack([0.3 - 0.03 * (t - 5), 0.0 * t + 0.12, 0.0 * t + 1.02], axis=-1)  # -x, meets it at t = 15
    return X


def test_landmarks_crossing_during_the_gap_are_not_swapped():
    cams = _cameras(3)
    X = _crossing()
    hidden = np.zeros(X.shape[:2], dtype=bool)
    hidden[11:20, 1:3] = True  # both hidden while they pass each other
    frames, xy, st, templates, keys, _ = _trial(X, hidden, cams)
    out = close_gaps_3d(frames, xy, st, cams, keys, templates=templates)
    # either extrapolation reaches the crossing at mid-gap: which tracklet is which cannot be told
    assert all(not a for a in out)


def test_only_the_unambiguous_one_of_two_lost_landmarks_is_linked():
    cams = _cameras(3)
    X = _crossing()
    hidden = np.zeros(X.shape[:2], dtype=bool)
    hidden[11:20, 1:3] = True
    hidden[11:17, 3] = True  # a third one, far from the crossing
    frames, xy, st, templates, keys, xy_true = _trial(X, hidden, cams)
    out = close_gaps_3d(frames, xy, st, cams, keys, templates=templates)
    assert all(set(a) == {3} for a in out)
    for c, a in enumerate(out):
        for t, x, y, _ in a[3]:
            assert np.hypot(x - xy_true[c, t, 3, 0], y - xy_true[c, t, 3, 1]) < 0.3  # as above


def test_link_tracklets_stops_where_two_points_could_continue_a_tracklet():
    t = np.arange(8)[:, None]
    a = np.c_[0.05 * t, 0 * t, 0 * t + 1.0]
    pts = [a[i][None] for i in range(8)]
    pts[5] = np.vstack([pts[5], pts[5] + [0.01, 0.0, 0.0]])  # two candidates 1 cm apart at frame 5
    tracks = link_tracklets(pts)
    assert [tr[0][0] for tr in tracks] == [0]
    assert [f for f, _ in tracks[0]] == [0, 1, 2, 3, 4]  # ended before the ambiguous frame


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"min_score": 0.0}, "min_score: expected a positive number"),
    ({"max_gap": 0}, "max_gap: expected an integer >= 1"),
    ({"min_length": 2.5}, "min_length: expected an integer >= 1"),
    ({"ratio": float("nan")}, "ratio: expected a positive number"),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GapCloseSettings(**kwargs)


def test_bad_inputs_are_refused():
    cams = _cameras(2)
    xy = np.zeros((2, 3, 1, 2))
    st = np.zeros((2, 3, 1), np.int8)
    with pytest.raises(ValueError, match="frames: expected one frame source per camera"):
        close_gaps_3d([[]], xy, st, cams, [{}, {}], templates={})
    with pytest.raises(ValueError, match="status: expected shape"):
        close_gaps_3d([[], []], xy, st[:, :2], cams, [{}, {}], templates={})
