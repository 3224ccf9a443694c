"""Joint 3-D tracking (vision.multiview.joint): truth by construction.

Markers move on analytic 3-D paths and are drawn with their exact pixel
coverage (vision.synth.markers), far to near, then blurred (sigma 0.8 px,
symmetric: the centres stay where they are) in two cameras at right
angles; the true image positions are the projections of the paths.
"""

import math

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, look_at_camera, project
from vision.synth.markers import draw_marker
from vision import TrackerSettings
from vision.multiview import JointSettings, track_joint

T = 14
SIZE = (320, 240)


def _cameras():
    a = look_at_camera("A", position_m=(0.0, -4.0, 1.0), target_m=(0.0, 0.0, 1.0), image_size=SIZE, focal_px=400.0)
    b = look_at_camera("B", position_m=(4.0, 0.0, 1.0), target_m=(0.0, 0.0, 1.0), image_size=SIZE, focal_px=400.0)
    return [a, b]


def _paths():
    """(T, 3, 3) m: three markers, one turning, one rising, one at rest."""
    t = np.arange(T) / 100.0
    ang = 2.0 * math.pi * 0.8 * t
    p0 = np.stack([0.4 * np.cos(ang), 0.4 * np.sin(ang), np.full(T, 1.0)], axis=-1)
    p1 = np.stack([np.full(T, -0.3), np.full(T, 0.1), 0.7 + 1.5 * t], axis=-1)
    p2 = np.tile([0.2, -0.2, 1.3], (T, 1))
    return np.stack([p0, p1, p2], axis=1)


def _render(cameras, paths, hidden=()):
    """Frames (C lists of (H, W) float in [0, 1]) and true image points (C, T, K, 2).

    ``hidden``: (camera, frame, marker) triples not drawn (an occlusion).
    """
    truth = np.stack([project(paths, cam) for cam in cameras])
    frames = []
    for c, cam in enumerate(cameras):
        seq = []
        for t in range(T):
            img = np.full((SIZE[1], SIZE[0]), 120.0, np.float32)
            depth = np.linalg.norm(paths[t] - cam.center_m, axis=1)
            for k in np.argsort(-depth):  # far to near: the nearer marker hides the other
                if (c, t, int(k)) not in hidden:
                    img = draw_marker(img, truth[c, t, k], 7.0)
            seq.append(cv2.GaussianBlur(img, (0, 0), 0.8) / np.float32(255.0))  # a lens's mild blur
        frames.append(seq)
    return frames, truth


def _seeds(truth, frame=0):
    return [{k: [(frame, *truth[c, frame, k])] for k in range(truth.shape[2])} for c in range(truth.shape[0])]


def test_follows_every_marker_in_both_views():
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    res = track_joint(frames, cams, _seeds(truth), n_landmarks=3, fps=100.0)
    for c, r in enumerate(res.cameras):
        assert r.status[0].tolist() == [int(Status.SEEDED)] * 3
        assert (r.status[1:] == Status.TRACKED).all()
        # exact-coverage disks on a flat background, no noise: the centre of symmetry is within a few
        # hundredths of a pixel (vision.synth.markers measures < 5e-3 px for the drawing itself)
        assert_allclose(r.xy_px[1:], truth[c, 1:], atol=0.05)
        assert (r.sigma_px[1:] > 0).all()
    # the 3-D positions the sweep predicted from: two exact rays, so within a millimetre
    assert_allclose(res.points_m, paths, atol=1e-3)
    assert (res.n_views == 2).all()


def test_marker_hidden_in_one_view_is_lost_there_and_found_again_where_the_other_view_puts_it():
    cams, paths = _cameras(), _paths()
    hidden = {(0, t, 0) for t in range(5, 9)}  # marker 0 hidden from camera A in frames 5-8
    frames, truth = _render(cams, paths, hidden)
    res = track_joint(frames, cams, _seeds(truth), n_landmarks=3, fps=100.0)
    a = res.cameras[0]
    assert (a.status[5:9, 0] == Status.LOST).all()
    assert np.isnan(a.xy_px[5:9, 0]).all()  # never held at the last position
    assert (a.status[9:, 0] == Status.TRACKED).all()  # back at once: camera B kept its 3-D track
    assert_allclose(a.xy_px[9:, 0], truth[0, 9:, 0], atol=0.05)  # as in the unoccluded test
    assert (res.cameras[1].status[1:, 0] == Status.TRACKED).all()
    assert (res.n_views[5:9, 0] == 1).all()  # placed on B's ray meanwhile


def test_seeds_later_than_the_first_frame_are_tracked_both_ways():
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    res = track_joint(frames, cams, _seeds(truth, frame=7), n_landmarks=3, fps=100.0)
    for c, r in enumerate(res.cameras):
        assert r.status[7].tolist() == [int(Status.SEEDED)] * 3
        assert (np.delete(r.status, 7, axis=0) == Status.TRACKED).all()
        assert_allclose(np.delete(r.xy_px, 7, axis=0), np.delete(truth[c], 7, axis=0), atol=0.05)


def test_bad_seeds_are_skipped_and_listed_and_the_rest_tracked():
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    seeds = _seeds(truth)
    seeds[1][2] = [(0, 500.0, 20.0)]  # outside the 320x240 image
    res = track_joint(frames, cams, seeds, n_landmarks=3, fps=100.0)
    assert any("landmark 2" in m and "outside" in m for m in res.cameras[1].skipped)
    assert (res.cameras[1].status[:, 2] == Status.MISSING).all()
    # marker 2 is still followed in camera A alone, in 2-D
    assert (res.cameras[0].status[1:, 2] == Status.TRACKED).all()
    assert (res.cameras[1].status[1:, :2] == Status.TRACKED).all()


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        ("one_camera", ValueError, "two or more calib.Camera"),
        ("frame_counts", ValueError, "same number"),
        ("image_size", ValueError, "its calibration"),
        ("n_landmarks", ValueError, "n_landmarks"),
        ("settings", TypeError, "JointSettings"),
        ("tracker", TypeError, "tracker: expected a TrackerSettings"),
    ],
)
def test_bad_inputs_are_refused_with_a_message(change, error, match):
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    seeds = _seeds(truth)
    kw = {"n_landmarks": 3, "fps": 100.0}
    if change == "one_camera":
        cams, frames, seeds = cams[:1], frames[:1], seeds[:1]
    elif change == "frame_counts":
        frames = [frames[0], frames[1][:-1]]
    elif change == "image_size":
        frames = [frames[0], [f[:-2] for f in frames[1]]]
    elif change == "n_landmarks":
        kw["n_landmarks"] = 0
    elif change == "settings":
        kw["settings"] = {"gate_px": 3}
    elif change == "tracker":
        kw["tracker"] = {"min_score": 0.5}
    with pytest.raises(error, match=match):
        track_joint(frames, cams, seeds, **kw)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"gate_px": 0.0}, "gate_px"),
        ({"gate_px": 10.0, "max_gate_px": 5.0}, "max_gate_px"),
        ({"ambiguity_lr": 1.0}, "ambiguity_lr"),
        ({"history_frames": 1}, "history_frames"),
        ({"consistency_px": -1.0}, "consistency_px"),
        ({"require_partner": 1}, "require_partner: expected True or False"),
    ],
)
def test_settings_are_validated(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        JointSettings(**kw)


def test_markers_crossing_in_one_view_keep_their_identities():
    """Two markers pass each other in camera A's view (same ray, different depths); B sees them apart."""
    cams = _cameras()
    t = np.arange(T) / 100.0
    # both move along x at depth 0.5 m apart from A's view; they cross at frame 7 in A (x equal)
    p0 = np.stack([-0.21 + 3.0 * t, np.full(T, -0.25), np.full(T, 1.0)], axis=-1)
    p1 = np.stack([0.21 - 3.0 * t, np.full(T, 0.25), np.full(T, 1.0)], axis=-1)
    paths = np.stack([p0, p1], axis=1)
    frames, truth = _render(cams, paths)
    res = track_joint(frames, cams, _seeds(truth), n_landmarks=2, fps=100.0)
    for c, r in enumerate(res.cameras):
        ok = np.isin(r.status, (Status.SEEDED, Status.TRACKED))
        err = np.linalg.norm(r.xy_px - truth[c], axis=-1)
        assert (err[ok] < 0.5).all()  # no vouched-for sample on the other marker (they are 10+ px apart off the crossing)
    # in B they never meet: followed throughout
    assert (res.cameras[1].status[1:] == Status.TRACKED).all()
    # in A the one behind is not vouched for while the front one covers it
    depth = np.linalg.norm(paths - cams[0].center_m, axis=-1)
    a = res.cameras[0]
    close = np.linalg.norm(truth[0, :, 0] - truth[0, :, 1], axis=-1) < 3.0
    behind = np.argmax(depth, axis=1)
    assert close.any()
    assert all(a.status[f, behind[f]] != Status.TRACKED for f in np.flatnonzero(close))


def test_a_later_click_off_the_marker_is_kept_as_clicked():
    """A second click 3 px off the marker, inconsistent with camera B's match: the click stays SEEDED, where it was."""
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    seeds = _seeds(truth)
    # a second click for marker 0 in camera A at frame 9, deliberately 3 px off: a click is never overruled
    x, y = truth[0, 9, 0]
    seeds[0][0].append((9, x + 3.0, y))
    res = track_joint(frames, cams, seeds, n_landmarks=3, fps=100.0)
    a = res.cameras[0]
    assert a.status[9, 0] == Status.SEEDED
    assert_allclose(a.xy_px[9, 0], (x + 3.0, y))  # the click itself is the seeded sample


def test_score_thresholds_are_validated():
    with pytest.raises(ValueError, match="candidate_score <= min_score"):
        JointSettings(min_score=0.7, candidate_score=0.8)
    with pytest.raises(ValueError, match="min_score"):
        JointSettings(min_score=1.5)


def test_a_fresh_click_run_is_held_against_a_view_that_contradicts_it():
    """Camera B's click for marker 0 is on marker 2 (a wrong click): camera A's own run from its click is kept."""
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    seeds = _seeds(truth)
    seeds[1][0] = [(0, *truth[1, 0, 2])]  # B: landmark 0 clicked on marker 2
    del seeds[1][2]
    res = track_joint(frames, cams, seeds, n_landmarks=3, fps=100.0)
    a = res.cameras[0]
    fresh = slice(1, 1 + round(JointSettings().max_single_view_s * 100.0))  # frames at the test's 100 frames/s
    # the two views never agree in 3-D; A's run from its click is not dropped for B's (nor B's click)
    assert (a.status[fresh, 0] == Status.TRACKED).all()
    assert_allclose(a.xy_px[fresh, 0], truth[0, fresh, 0], atol=0.05)  # as in the unoccluded test
    assert res.cameras[1].status[0, 0] == Status.SEEDED


def test_a_click_on_a_partly_hidden_marker_stays_where_it_was_made():
    """A click on marker 1 in frame 4 where a flat occluder covers the right of its ring: the centre of symmetry
    is pulled 0.13 px left (symmetry 0.85, measured), so the click is not moved there."""
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    x, y = truth[0, 4, 1]
    frames[0][4] = frames[0][4].copy()
    frames[0][4][int(y) - 10 : int(y) + 11, int(round(x)) + 5 : int(round(x)) + 14] = 0.5  # a limb over its right side
    seeds = _seeds(truth)
    click = (x + 0.3, y - 0.2)
    seeds[0][1] = [(4, *click)]
    seeds[1][1] = [(0, *(truth[1, 0, 1] + (0.4, -0.3)))]
    res = track_joint(frames, cams, seeds, n_landmarks=3, fps=100.0)
    a = res.cameras[0]
    assert a.status[4, 1] == Status.SEEDED
    assert_allclose(a.xy_px[4, 1], click, rtol=0, atol=1e-9)  # the click itself
    # a click on a whole marker is moved to the marker's centre (as vision.track_camera does)
    b = res.cameras[1]
    assert b.status[0, 1] == Status.SEEDED
    assert_allclose(b.xy_px[0, 1], truth[1, 0, 1], atol=0.05)


def test_a_marker_hidden_in_part_from_its_click_on_is_flagged_in_a_marker_session():
    """A flat bar covers the right half of marker 0 in camera A in every frame: it is never symmetric there."""
    cams, paths = _cameras(), _paths()
    frames, truth = _render(cams, paths)
    for t in range(T):
        x, y = np.round(truth[0, t, 0]).astype(int)
        frames[0][t] = frames[0][t].copy()
        frames[0][t][y - 10 : y + 11, x + 1 : x + 14] = 0.5
    session = TrackerSettings(marker_session_share=0.6)  # 2 of the 3 are whole markers
    res = track_joint(frames, cams, _seeds(truth), n_landmarks=3, fps=100.0, tracker=session)
    a = res.cameras[0]
    assert not (a.status[1:, 0] == Status.TRACKED).any()  # flagged (or lost): never vouched for
    assert (a.status[1:, 1:] == Status.TRACKED).all()
    assert (res.cameras[1].status[1:] == Status.TRACKED).all()  # camera B sees all three whole
