"""The body's check of tracked samples (``vision.multiview.rigid_check``): truth by construction.

A right arm (shoulder, elbow, wrist, hand) swings in front of two cameras
at one height; its markers keep their distances exactly. Wrong samples are
made by moving one camera's track of a landmark onto another point, and
the check must flag exactly those.
"""

import numpy as np
import pytest

from calib import Status, look_at_camera, project
from kinematics import BodyModel, map_body
from vision.multiview import BodyCheckSettings, rigid_check, segment_lengths

NAMES = ["r_shoulder", "r_elbow", "r_wrist", "r_hand", "l_shoulder"]
SEGMENTS = map_body(BodyModel(), NAMES).rigid_bounds  # upper arm, forearm, hand, shoulders
T = 30
S, E, W, H, L = range(5)


def _arm():
    """(T, 5, 3) m: the arm swings about the shoulder; the left shoulder stays 0.4 m to its left."""
    t = np.arange(T) / 100.0
    a = 1.5 * t  # rad
    shoulder = np.array([0.0, 0.0, 1.5])
    d = np.stack([np.sin(a), np.zeros(T), -np.cos(a)], axis=-1)
    X = np.empty((T, 5, 3))
    X[:, S] = shoulder
    X[:, E] = shoulder + 0.30 * d
    X[:, W] = shoulder + 0.56 * d
    X[:, H] = shoulder + 0.65 * d
    X[:, L] = shoulder + np.array([0.0, 0.4, 0.0])
    return X


def _ghost(X):
    """(T, 3) m: another marker (on the chest, below the left shoulder), not one of the landmarks."""
    return X[:, L] + np.array([0.0, 0.0, -0.1])


CAMS = [look_at_camera(n, position_m=p, target_m=(0, 0, 1.2), image_size=(1000, 1000), focal_px=2000.0)
        for n, p in (("A", (0.0, -12.0, 1.2)), ("B", (12.0, 0.0, 1.2)))]


def _tracks():
    X = _arm()
    xy = np.stack([project(X.reshape(-1, 3), cam).reshape(T, 5, 2) for cam in CAMS])
    st = np.full((2, T, 5), int(Status.TRACKED), dtype=np.int8)
    st[:, 0] = int(Status.SEEDED)  # every landmark clicked at frame 0 in both cameras
    return X, xy, st


def test_right_tracks_are_not_flagged():
    _, xy, st = _tracks()
    assert not rigid_check(xy, st, CAMS, segments=SEGMENTS).any()


def test_a_wrong_camera_is_named_and_the_right_one_is_not():
    X, xy, st = _tracks()
    xy[1, 10:, H] = project(_ghost(X)[10:], CAMS[1])  # camera B's hand follows a chest marker
    flagged = rigid_check(xy, st, CAMS, segments=SEGMENTS)
    assert flagged[1, 10:, H].all()
    assert not flagged[0].any() and not flagged[1, :10].any() and not flagged[1, :, :H].any()


def test_two_cameras_on_one_wrong_marker_are_both_flagged():
    X, xy, st = _tracks()
    ghost = _ghost(X)
    for c, cam in enumerate(CAMS):
        xy[c, 12:, H] = project(ghost[12:], cam)
    flagged = rigid_check(xy, st, CAMS, segments=SEGMENTS)
    assert flagged[:, 12:, H].all() and not flagged[:, :12, H].any()
    assert not flagged[:, :, :H].any()  # the wrist it was measured against keeps its other segment


def test_a_wrong_sample_no_other_camera_sees_is_flagged():
    X, xy, st = _tracks()
    xy[1, 15:, H] = project(_ghost(X)[15:], CAMS[1])
    xy[0, 15:, H] = np.nan
    st[0, 15:, H] = int(Status.LOST)  # camera A lost the hand: nothing to triangulate it with
    flagged = rigid_check(xy, st, CAMS, segments=SEGMENTS)
    assert flagged[1, 15:, H].all() and flagged.sum() == T - 15


def test_one_marker_with_two_names_flags_both_and_clicks_never():
    X, xy, st = _tracks()
    xy[0, 20:, H] = xy[0, 20:, W] + 0.3  # camera A's hand on the wrist's marker, 0.42 px from it
    st[0, 22, W] = int(Status.CORRECTED)
    flagged = rigid_check(xy, st, CAMS, segments=SEGMENTS)
    assert flagged[0, 20:, H].all()
    assert flagged[0, 20:22, W].all() and not flagged[0, 22, W] and flagged[0, 23:, W].all()


def test_a_track_that_goes_wrong_stays_wrong_over_untested_frames():
    X, xy, st = _tracks()
    xy[1, 10:, H] = project(_ghost(X)[10:], CAMS[1])
    xy[:, 14:20, W] = np.nan  # the wrist, the hand's only partner, lost in both cameras
    st[:, 14:20, W] = int(Status.LOST)
    flagged = rigid_check(xy, st, CAMS, segments=SEGMENTS)
    assert flagged[1, 10:, H].all() and not flagged[0, :, H].any()


def test_segment_lengths_come_from_the_clicks():
    X, xy, st = _tracks()
    xy[:, 5:, H] = np.stack([project(_ghost(X)[5:], cam) for cam in CAMS])  # most of the hand's track is wrong
    seg = segment_lengths(xy, st, CAMS, segments=SEGMENTS)
    length, tol, max_m = seg[(W, H)]
    np.testing.assert_allclose(length, 0.09, atol=1e-6)  # the click frame's distance, exact projections
    assert max_m == 0.28
    np.testing.assert_allclose(tol, 0.02, atol=1e-6)  # exact tracks: no spread, the body's slack alone
    st[:, 0] = int(Status.TRACKED)  # no clicks: the median of the tracks, 1.0 m for a hand, is no hand
    assert np.isnan(segment_lengths(xy, st, CAMS, segments=SEGMENTS)[(W, H)][0])


def test_landmarks_without_standard_names_have_nothing_to_check():
    X, xy, st = _tracks()
    xy[1, 10:, H] = project(_ghost(X)[10:], CAMS[1])
    body = map_body(BodyModel(), ["a", "b", "c", "d", "e"])
    assert body.rigid_bounds == [] and any("no rigid pairs" in n for n in body.notes)
    assert not rigid_check(xy, st, CAMS, segments=body.rigid_bounds).any()
    assert rigid_check(xy, st, CAMS, segments=SEGMENTS)[1, 10:, H].any()  # the same error, with the body's names


def test_a_mapping_gives_other_names_the_same_check():
    X, xy, st = _tracks()
    xy[1, 10:, H] = project(_ghost(X)[10:], CAMS[1])
    names = ["RSHO", "RELB", "RWRI", "RFIN", "LSHO"]
    body = map_body(BodyModel(landmarks=dict(zip(NAMES, names))), names)
    assert body.rigid_bounds == SEGMENTS
    np.testing.assert_array_equal(rigid_check(xy, st, CAMS, segments=body.rigid_bounds),
                                  rigid_check(xy, st, CAMS, segments=SEGMENTS))


@pytest.mark.parametrize("change, match", [
    (lambda a: {**a, "xy_px": a["xy_px"][0]}, r"xy_px: expected shape \(C, T, K, 2\)"),
    (lambda a: {**a, "status": a["status"][:, :5]}, r"status: expected shape \(2, 30, 5\)"),
    (lambda a: {**a, "cameras": a["cameras"][:1]}, "cameras: expected 2"),
    (lambda a: {**a, "segments": [(0, 5, 0.3)]}, "segments: expected two different landmark indices below 5"),
    (lambda a: {**a, "segments": [(0, 1, -0.3)]}, "max_m > 0"),
])
def test_bad_input(change, match):
    _, xy, st = _tracks()
    args = {"xy_px": xy, "status": st, "cameras": CAMS, "segments": SEGMENTS}
    a = change(args)
    with pytest.raises(ValueError, match=match):
        rigid_check(a.pop("xy_px"), a.pop("status"), a.pop("cameras"), **a)


@pytest.mark.parametrize("kw, match", [
    ({"span_fraction": float("nan")}, "span_fraction: expected a finite number"),
    ({"same_px": True}, "same_px: expected a finite number"),
    ({"min_frames": 0}, "min_frames: expected a whole number >= 1"),
    ({"enabled": 1}, "enabled: expected true or false"),
])
def test_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        BodyCheckSettings(**kw)
    _, xy, st = _tracks()
    with pytest.raises(TypeError, match="settings: expected a BodyCheckSettings"):
        rigid_check(xy, st, CAMS, segments=SEGMENTS, settings={"same_px": 1.0})


def test_inputs_are_not_changed():
    X, xy, st = _tracks()
    xy[1, 10:, H] = project(_ghost(X)[10:], CAMS[1])
    xy0, st0 = xy.copy(), st.copy()
    rigid_check(xy, st, CAMS, segments=SEGMENTS)
    np.testing.assert_array_equal(xy, xy0)
    np.testing.assert_array_equal(st, st0)
