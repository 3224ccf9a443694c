"""Tests of vision.multiview: cross-camera checks and anchors, on points projected through known cameras."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from calib import Status, look_at_camera, project
from vision.multiview import MultiviewSettings, crosscheck, find_anchors, verify_runs
from vision import extract_template

SIZE = (320, 240)


def _cameras(n=3):
    angles = np.deg2rad([0, 120, 240][:n])
    return [look_at_camera(f"C{i}", position_m=(8 * np.cos(a), 8 * np.sin(a), 1.0), target_m=(0, 0, 1),
                           image_size=SIZE, focal_px=400) for i, a in enumerate(angles)]


def _scene(T=12, K=3):
    t = np.arange(T)[:, None]
    base = np.array([[0.0, 0.0, 1.0], [0.4, 0.1, 1.3], [-0.3, 0.2, 0.8]])[:K]
    return base[None] + np.stack([0.02 * t, 0.01 * t, 0 * t], axis=-1)  # (T, K, 3)


def test_a_swapped_run_is_flagged_whole_and_the_right_camera_is_not():
    cams = _cameras(2)
    X = _scene(T=20)
    xy = np.stack([project(X, c) for c in cams])  # (C, T, K, 2)
    st = np.full(xy.shape[:3], int(Status.TRACKED), np.int8)
    st[:, 0] = int(Status.SEEDED)
    # camera 0 lost landmark 1 at frame 8 and "re-acquired" landmark 2's marker from frame 10 on
    st[0, 8:10, 1] = int(Status.LOST)
    xy[0, 8:10, 1] = np.nan
    xy[0, 10:, 1] = xy[0, 10:, 2]
    flagged = verify_runs(xy, st, np.full(st.shape, 0.1), cams)
    assert flagged[0, 10:, 1].all()  # the wrong run, whole
    assert not flagged[0, :8, 1].any() and not flagged[1].any()  # the earlier run and the other camera are kept
    assert not flagged[:, :, [0, 2]].any()


def test_agreeing_views_are_not_flagged_and_clicks_never_are():
    cams = _cameras(3)
    X = _scene()
    xy = np.stack([project(X, c) for c in cams])
    st = np.full(xy.shape[:3], int(Status.SEEDED), np.int8)
    assert not crosscheck(xy, st, np.full(st.shape, 0.2), cams).any()
    xy[2, 5, 0] += (12.0, 0.0)  # a mis-click: contradicted, but verify_runs only flags tracked samples
    assert crosscheck(xy, st, np.full(st.shape, 0.2), cams)[2, 5, 0]
    assert not verify_runs(xy, st, np.full(st.shape, 0.2), cams).any()


def _render(points_px, size=SIZE, radius=4.0):
    yy, xx = np.mgrid[0 : size[1], 0 : size[0]]
    img = np.full((size[1], size[0]), 0.3, np.float32)
    for x, y in points_px:
        if np.isfinite(x):
            r = np.hypot(xx - x, yy - y)
            img = np.maximum(img, np.clip(radius + 0.5 - r, 0, 1).astype(np.float32) * 0.9)
    return img


def test_find_anchors_places_a_lost_landmark_where_two_other_cameras_see_it():
    cams = _cameras(3)
    X = _scene()
    xy = np.stack([project(X, c) for c in cams])
    frames = [[_render(xy[c, t]) for t in range(X.shape[0])] for c in range(3)]
    st = np.full(xy.shape[:3], int(Status.TRACKED), np.int8)
    st[:, 0] = int(Status.SEEDED)
    lost = xy.copy()
    lost[0, 6:, 1] = np.nan
    st[0, 6:, 1] = int(Status.LOST)
    templates = {(c, k): extract_template(frames[c][0], xy[c, 0, k], half_px=7) for c in range(3) for k in range(3)}
    keys = [{k: {0} for k in range(3)} for _ in range(3)]
    anchors = find_anchors(frames, lost, st, cams, keys, templates=templates, fps=100.0,
                           settings=MultiviewSettings(anchor_spacing=5))
    assert set(anchors[0]) == {1} and not anchors[1] and not anchors[2]
    rows = anchors[0][1]
    assert [r[0] for r in rows] == [6, 11]  # at least anchor_spacing apart
    for t, x, y, code in rows:
        assert code == Status.TRACKED
        assert np.hypot(x - xy[0, t, 1, 0], y - xy[0, t, 1, 1]) < 0.2  # sub-pixel NCC on a clean disk


@pytest.mark.parametrize(
    "kwargs, match",
    [({"min_px": 0}, r"min_px: expected a positive number"), ({"anchor_spacing": 0}, r"anchor_spacing: expected an integer >= 1")],
)
def test_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MultiviewSettings(**kwargs)


def test_shapes_are_checked():
    cams = _cameras(2)
    with pytest.raises(ValueError, match=r"status: expected shape \(2, 3, 1\)"):
        crosscheck(np.zeros((2, 3, 1, 2)), np.zeros((2, 3)), 0.1, cams)
    with pytest.raises(ValueError, match=r"cameras: expected 3 calib.Camera"):
        verify_runs(np.zeros((3, 3, 1, 2)), np.zeros((3, 3, 1)), 0.1, cams)
    assert_array_equal(crosscheck(np.full((2, 1, 1, 2), np.nan), np.zeros((2, 1, 1)), 0.1, cams), False)
