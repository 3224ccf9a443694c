"""Re-anchoring from a landmark's own 3-D motion (``vision.multiview.find_anchors_3d``): truth by construction.

Two cameras see a marker moving on a straight line; the trackers lost it
in both at frames 8-10 (while it is plainly in view). Its 3-D track before
and after the gap says where it must be, so the function must find it there
in both cameras, and only there: a look-alike marker outside the reachable
sphere is not taken, and one inside it (two places the landmark could be)
means no anchor at all.
"""

import numpy as np
import pytest

from calib import Status, look_at_camera, project
from vision import extract_template
from vision.multiview import MultiviewSettings, find_anchors_3d

T, GAP = 20, range(8, 11)
CAMS = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(320, 240), focal_px=800.0)
        for n, p in (("A", (0.0, -5.0, 1.2)), ("B", (5.0, 0.0, 1.2)))]


def _path():
    t = np.arange(T) / 100.0
    return np.c_[-0.2 + 0.5 * t, 0.1 + 0.2 * t, 1.0 + 0.1 * t]  # (T, 3) m: 0.55 m/s, straight


def _render(points_per_frame):
    """(C, T, H, W) float32: grey background with a little texture, a bright disk with a dark ring per point."""
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:240, 0:320]
    out = np.empty((2, T, 240, 320), np.float32)
    for c, cam in enumerate(CAMS):
        base = 0.45 + 0.03 * rng.standard_normal((240, 320))
        for t in range(T):
            img = base.copy()
            for X in points_per_frame[t]:
                x, y = project(X, cam)
                r = np.hypot(xx - x, yy - y)
                img[r < 6.0] = 0.1
                img[r < 4.0] = 0.95
            out[c, t] = img
    return out


def _lost_in_the_gap(X):
    xy = np.stack([project(X, cam) for cam in CAMS])[:, :, None, :]  # (C, T, 1, 2)
    st = np.full((2, T, 1), int(Status.TRACKED), np.int8)
    st[:, 0] = int(Status.SEEDED)
    xy[:, list(GAP)] = np.nan
    st[:, list(GAP)] = int(Status.LOST)
    return xy, st


def _anchors(decoy_offset_m=None):
    X = _path()
    pts = [[X[t]] + ([X[t] + decoy_offset_m] if decoy_offset_m is not None else []) for t in range(T)]
    frames = _render(pts)
    xy, st = _lost_in_the_gap(X)
    templates = {(c, 0): extract_template(frames[c, 0], tuple(project(X[0], CAMS[c])), half_px=8) for c in range(2)}
    keys = [{0: {0}} for _ in range(2)]
    return X, find_anchors_3d(frames, xy, st, CAMS, keys, templates=templates, fps=100.0,
                              settings=MultiviewSettings())


def test_a_marker_lost_by_every_camera_is_found_where_its_motion_puts_it():
    X, out = _anchors()
    for c, cam in enumerate(CAMS):
        (row,) = out[c][0]  # one anchor per gap: the next ones are within anchor_spacing of it
        t, x, y, status = row
        assert t == GAP[0] and status == int(Status.TRACKED)
        # the marker's template match on exact disks: sub-pixel (the disks are drawn without anti-aliasing)
        assert np.hypot(x - project(X[t], cam)[0], y - project(X[t], cam)[1]) < 0.5


def test_a_look_alike_beyond_the_reach_of_its_motion_is_not_taken():
    X, out = _anchors(decoy_offset_m=np.array([0.0, 0.0, 0.3]))  # 0.3 m above: beyond 0.1 m + 50 m/s^2 * t^2 / 2
    for c, cam in enumerate(CAMS):
        (row,) = out[c][0]
        assert np.hypot(row[1] - project(X[row[0]], cam)[0], row[2] - project(X[row[0]], cam)[1]) < 0.5


def test_two_places_it_could_be_give_no_anchor():
    _, out = _anchors(decoy_offset_m=np.array([0.0, 0.0, 0.09]))  # 9 cm: inside the 0.1 m sphere, two clusters
    assert out == [{}, {}]


@pytest.mark.parametrize("fps, found", [(100.0, True), (10.0, False)])
def test_the_reach_grows_with_the_time_in_seconds_not_frames(fps, found):
    """At 10 frames/s a three-frame gap is 0.3 s: the sphere (0.1 m + 50 m/s^2 t^2 / 2) is past max_reach_m."""
    X = _path()
    frames = _render([[X[t]] for t in range(T)])
    xy, st = _lost_in_the_gap(X)
    templates = {(c, 0): extract_template(frames[c, 0], tuple(project(X[0], CAMS[c])), half_px=8) for c in range(2)}
    out = find_anchors_3d(frames, xy, st, CAMS, [{0: {0}}, {0: {0}}], templates=templates, fps=fps,
                          settings=MultiviewSettings(max_reach_m=0.2))
    assert bool(out[0]) == found
