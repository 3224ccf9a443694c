"""Marker detection and tracklet linking (vision.tracklets), naming and completion (vision.multiview.naming, .completion)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, look_at_camera, project
from vision import ArrayFrames, Tracklet, detect_markers, extend_runs, link_tracklets
from vision.multiview import TrackletSettings, complete_tracks, lost_regions, name_tracklets


def _disk_image(centres, *, size=(120, 160), radius=4.0, noise=0.0, rng=None):
    """White disks with a dark ring on grey (like the synthetic markers), anti-aliased by supersampling."""
    h, w = size
    ss = 4
    yy, xx = (np.mgrid[0 : h * ss, 0 : w * ss] + 0.5) / ss - 0.5
    img = np.full((h * ss, w * ss), 0.5)
    for x, y in centres:
        r = np.hypot(xx - x, yy - y)
        img[r < radius + 1.5] = 0.1
        img[r < radius] = 0.95
    img = img.reshape(h, ss, w, ss).mean(axis=(1, 3))
    if noise:
        img = img + rng.normal(0, noise, img.shape)
    return img.astype(np.float32)


def _template(radius=4.0, half=8):
    return _disk_image([(half, half)], size=(2 * half + 1, 2 * half + 1), radius=radius)


def test_detect_markers_finds_every_marker_at_its_subpixel_centre():
    rng = np.random.default_rng(0)
    truth = np.array([[30.3, 40.7], [80.0, 60.25], [120.6, 30.1], [50.5, 95.5]])
    img = _disk_image(truth, noise=3 / 255, rng=rng)
    det = detect_markers(img, _template(), min_score=0.75, min_separation_px=4)
    assert det.shape == (4, 4)
    order = [int(np.argmin(np.hypot(*(truth - d[:2]).T))) for d in det]
    assert sorted(order) == [0, 1, 2, 3]
    # the 3x3 quadratic peak fit "pixel-locks": up to ~0.1 px bias at half-pixel offsets, hence 0.15;
    # complete_tracks then moves each sample to the marker's centre of symmetry (tested below)
    assert_allclose(det[:, :2], truth[order], atol=0.15)
    assert (det[:, 2] >= 0.75).all() and (det[:, 3] > 0).all()  # a half-pixel offset costs ~0.15 of score
    assert np.all(np.diff(det[:, 2]) <= 0)  # highest score first


def test_detect_markers_region_and_flat_image():
    img = _disk_image([(30.0, 40.0), (120.0, 80.0)])
    det = detect_markers(img, _template(), region_px=(0, 0, 60, 60))
    assert len(det) == 1 and abs(det[0, 0] - 30.0) < 0.2
    assert detect_markers(np.full((50, 50), 0.5, np.float32), _template()).shape == (0, 4)
    assert detect_markers(img, _template(), region_px=(200, 200, 300, 300)).shape == (0, 4)


@pytest.mark.parametrize("kwargs, match", [
    ({"image": np.zeros((3, 4, 5))}, "image"),
    ({"min_score": 1.5}, "min_score"),
    ({"min_separation_px": -1}, "min_separation_px"),
])
def test_detect_markers_bad_input(kwargs, match):
    args = {"image": _disk_image([(30.0, 40.0)]), "template": _template(), **kwargs}
    with pytest.raises(ValueError, match=match):
        detect_markers(args.pop("image"), args.pop("template"), **args)


def _dets(points):
    """Per-frame detection arrays from (T, N, 2) points (NaN: not detected)."""
    out = []
    for p in points:
        p = p[np.isfinite(p[:, 0])]
        out.append(np.c_[p, np.full(len(p), 0.95), np.full(len(p), 0.05)])
    return out


def test_link_tracklets_follows_accelerating_markers_in_one_piece():
    t = np.arange(30.0)
    a = np.c_[10 + 3 * t + 0.05 * t**2, 50 + 0 * t]  # speeding up: the constant-acceleration prediction holds
    b = np.c_[100 + 0 * t, 20 + 2 * t]
    trs = link_tracklets(_dets(np.stack([a, b], axis=1)))
    assert len(trs) == 2 and all(len(tr) == 30 for tr in trs)
    first = min(trs, key=lambda tr: tr.xy_px[0, 0])
    assert_allclose(first.xy_px, a)
    assert first.at(5) == 5 and first.at(30) is None and list(first.frames) == list(range(30))


def test_link_tracklets_breaks_where_two_markers_meet_and_never_swaps():
    t = np.arange(40.0)
    a = np.c_[20 + 2 * t, 50 + 0 * t]
    b = np.c_[100 - 2 * t, 52 + 0 * t]  # they pass 2 px apart at t = 20
    trs = link_tracklets(_dets(np.stack([a, b], axis=1)))
    for tr in trs:  # every tracklet is one marker throughout
        da = np.hypot(*(tr.xy_px - a[tr.frames]).T)
        db = np.hypot(*(tr.xy_px - b[tr.frames]).T)
        assert (da < 1e-9).all() or (db < 1e-9).all()
    assert not any(tr.frames[0] < 20 < tr.frames[-1] for tr in trs)  # none runs through the meeting
    covered = sum(len(tr) for tr in trs)
    assert covered >= 60  # most of the 80 samples are still in tracklets


def test_link_tracklets_gaps_and_min_length():
    t = np.arange(20.0)
    a = np.c_[20 + 2 * t, 50 + 0 * t]
    a[10] = np.nan  # a missed detection ends the tracklet: a gap is bridged by naming, not by linking
    a[12] = np.nan
    trs = link_tracklets(_dets(a[:, None]), min_length=3)
    assert [(int(tr.frames[0]), len(tr)) for tr in trs] == [(0, 10), (13, 7)]  # frame 11 alone is dropped
    assert link_tracklets([np.zeros((0, 4))] * 5) == []


@pytest.mark.parametrize("kwargs, match", [
    ({"gate_px": -1}, "gate_px"),
    ({"margin_px": "x"}, "margin_px"),
    ({"min_length": 0}, "min_length"),
    ({"min_length": 2.5}, "min_length"),
])
def test_link_tracklets_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        link_tracklets([], **kwargs)


def _two_cameras(size=(1000, 800), focal_px=1500.0):
    cams = [look_at_camera("A", position_m=(4.0, 0.0, 1.2), target_m=(0.0, 0.0, 1.0), image_size=size,
                           focal_px=focal_px),
            look_at_camera("B", position_m=(0.0, 4.0, 1.2), target_m=(0.0, 0.0, 1.0), image_size=size,
                           focal_px=focal_px)]
    return cams


def _scene(T=40):
    """Three markers: 0 and 1 on a rigid bar 0.4 m long that turns, 2 moving on its own."""
    t = np.arange(T) / 100.0
    ang = 2.0 * t
    X0 = np.c_[0.1 * t, 0 * t, 1.0 + 0 * t]
    X1 = X0 + 0.4 * np.c_[np.cos(ang), np.sin(ang), 0 * t]
    X2 = np.c_[-0.3 + 0 * t, -0.2 + 0.5 * t, 1.3 + 0 * t]
    return np.stack([X0, X1, X2], axis=1)  # (T, 3, 3)


def _views(T=40, cameras=None):
    """Cameras and the (C, T, K, 2) true projections of :func:`_scene`."""
    cams = cameras or _two_cameras()
    X = _scene(T)
    return cams, np.stack([project(X.reshape(-1, 3), c).reshape(T, X.shape[1], 2) for c in cams])


def _tracklet(xy, t0, t1):
    n = t1 - t0
    return Tracklet(np.arange(t0, t1), xy[t0:t1].copy(), np.full(n, 0.95), np.full(n, 0.05))


def test_name_tracklets_by_votes_and_by_the_other_camera():
    cams, xy = _views()
    T, K = xy.shape[1:3]
    status = np.full((2, T, K), int(Status.LOST), np.int8)
    status[:, :10] = int(Status.TRACKED)  # the trackers followed everything for 10 frames
    status[:, 0] = int(Status.SEEDED)
    base = np.where((status != Status.LOST)[..., None], xy, np.nan)
    # camera A: one tracklet per marker throughout; camera B: marker 1's track breaks at frame 15
    trs = [[_tracklet(xy[0, :, k], 0, T) for k in range(K)],
           [_tracklet(xy[1, :, 0], 0, T), _tracklet(xy[1, :, 1], 0, 15), _tracklet(xy[1, :, 1], 16, T),
            _tracklet(xy[1, :, 2], 0, T)]]
    labels, counts, _ = name_tracklets(trs, cams, base, status, fps=100.0)
    assert labels == [[0, 1, 2], [0, 1, 1, 2]]
    # B's second piece of marker 1 never met a tracked sample: the camera A tracklet named it
    assert counts["by_votes"] == 6 and counts["by_cameras"] == 1 and counts["unnamed"] == 0


def test_name_tracklets_by_the_body_when_no_camera_saw_the_marker():
    cams, xy = _views(T=60)
    T, K = xy.shape[1:3]
    status = np.full((2, T, K), int(Status.TRACKED), np.int8)
    status[:, 25:, 1] = int(Status.LOST)  # marker 1 lost by both trackers after frame 25
    base = np.where((status != Status.LOST)[..., None], xy, np.nan)
    trs = [[_tracklet(xy[c, :, 0], 0, T), _tracklet(xy[c, :, 2], 0, T), _tracklet(xy[c, :, 1], 0, 20),
            _tracklet(xy[c, :, 1], 30, T)] for c in range(2)]  # marker 1 hidden in both views at 20-29
    labels, counts, _ = name_tracklets(trs, cams, base, status, fps=100.0, rigid=[(0, 1)])
    # the piece after the occlusion keeps marker 0 at the bar's length: it is marker 1, not marker 2
    assert labels == [[0, 2, 1, 1], [0, 2, 1, 1]] and counts["by_body"] == 2
    # without the rigid pair and without distance ranges to tell them apart, nothing is named by the body
    status2 = status.copy()
    status2[:, :, 2] = int(Status.LOST)
    base2 = np.where((status2 != Status.LOST)[..., None], xy, np.nan)
    trs2 = [[_tracklet(xy[c, :, 0], 0, T), _tracklet(xy[c, :, 1], 0, 20), _tracklet(xy[c, :, 1], 30, T)]
            for c in range(2)]
    labels2, counts2, _ = name_tracklets(trs2, cams, base2, status2, fps=100.0, rigid=[(0, 2)])
    assert labels2 == [[0, 1, -1], [0, 1, -1]] and counts2["by_body"] == 0


def test_name_tracklets_refuses_a_tracklet_through_two_landmarks():
    cams, xy = _views()
    T, K = xy.shape[1:3]
    status = np.full((2, T, K), int(Status.TRACKED), np.int8)
    swapped = xy[0, :, 0].copy()
    swapped[20:] = xy[0, 20:, 2]  # a tracklet that jumps from marker 0 to marker 2
    trs = [[_tracklet(swapped, 0, T)], [_tracklet(xy[1, :, 0], 0, T)]]
    labels, counts, _ = name_tracklets(trs, cams, xy, status, fps=100.0)
    assert labels == [[-1], [0]] and counts["conflicted"] == 1


def test_complete_tracks_fills_a_lost_marker_from_its_tracklets():
    rng = np.random.default_rng(3)
    cams, xy = _views(T=30, cameras=_two_cameras((400, 320), 600.0))  # small frames: fast to render
    T, K = xy.shape[1:3]
    imgs = [np.stack([_disk_image(xy[c, t], size=(320, 400), radius=4.0, noise=3 / 255, rng=rng)
                      for t in range(T)]) for c in range(2)]
    frames = [ArrayFrames(imgs[c]) for c in range(2)]
    status = np.full((2, T, K), int(Status.TRACKED), np.int8)
    status[:, 0] = int(Status.SEEDED)
    status[1, 12:, 1] = int(Status.LOST)  # camera B's tracker lost marker 1
    base = np.where((status != Status.LOST)[..., None], xy, np.nan)
    sigma = np.where(status != Status.LOST, 0.05, np.nan)
    score = np.where(status != Status.LOST, 0.95, np.nan)
    rep = complete_tracks(frames, cams, base, status, sigma, score, fps=100.0)
    assert rep.filled[1, 12:, 1].all() and rep.filled.sum() == T - 12
    assert (rep.status[1, 12:, 1] == Status.TRACKED).all()
    # filled samples are refined like tracked ones: centred on the marker to a few hundredths of a pixel
    assert_allclose(rep.xy_px[1, 12:, 1], xy[1, 12:, 1], atol=0.1)
    assert (rep.sigma_px[1, 12:, 1] > 0).all()
    assert (status[1, 12:, 1] == Status.LOST).all()  # the input is not changed
    off = complete_tracks(frames, cams, base, status, sigma, score, fps=100.0,
                          settings=TrackletSettings(enabled=False))
    assert not off.filled.any() and np.array_equal(off.status, status)


def test_lost_regions_grow_from_each_lost_landmarks_nearest_own_sample():
    T = 8
    xy = np.full((T, 3, 2), np.nan)
    xy[:, 0] = np.c_[10.0 + np.arange(T), np.full(T, 50.0)]  # always tracked, 1 px a frame
    xy[:, 1] = np.c_[100.0 + 3.0 * np.arange(T), np.full(T, 20.0)]  # 3 px a frame, lost in frames 3-5
    st = np.full((T, 3), int(Status.TRACKED), np.int8)
    st[3:6, 1] = int(Status.LOST)
    xy[3:6, 1] = np.nan
    st[:, 2] = int(Status.LOST)  # never identified in this camera
    regions = lost_regions(xy, st, margin_px=2.0)
    # the speed is the 99th percentile of the vouched-for frame-to-frame steps (7 of 1 px, 3 of 3 px)
    speed = np.percentile([1.0] * 7 + [3.0] * 3, 99)
    for t, (centres, radii) in enumerate(regions):
        tk = min((2, 6), key=lambda u: abs(u - t)) if 3 <= t <= 5 else t  # its nearest own sample (ties: earlier)
        # only the landmark that was lost has a disk (never the one always tracked, nor the one never identified)
        assert_allclose(centres, xy[tk, 1][None], rtol=0, atol=0)  # exact copies of its samples
        assert_allclose(radii, [2.0 + speed * abs(t - tk)], rtol=1e-12)  # the same formula, evaluated twice
    assert lost_regions(xy[:, [0]], st[:, [0]], margin_px=2.0)[4][0].shape == (0, 2)


def test_complete_tracks_fills_only_landmarks_the_camera_has_identified():
    rng = np.random.default_rng(4)
    cams, xy = _views(T=30, cameras=_two_cameras((400, 320), 600.0))
    T, K = xy.shape[1:3]
    chart = (30.0, 30.0)  # a marker-like blob on the wall of camera B, far from every landmark
    imgs = [np.stack([_disk_image(list(xy[c, t]) + ([chart] if c == 1 else []), size=(320, 400), radius=4.0,
                                  noise=3 / 255, rng=rng) for t in range(T)]) for c in range(2)]
    frames = [ArrayFrames(imgs[c]) for c in range(2)]
    status = np.full((2, T, K), int(Status.TRACKED), np.int8)
    status[:, 0] = int(Status.SEEDED)
    status[1, 12:, 1] = int(Status.LOST)  # camera B's tracker lost marker 1
    status[1, :, 2] = int(Status.LOST)  # marker 2 was never clicked in camera B (it shows there all the same)
    base = np.where((status != Status.LOST)[..., None], xy, np.nan)
    sigma = np.where(status != Status.LOST, 0.05, np.nan)
    score = np.where(status != Status.LOST, 0.95, np.nan)
    rep = complete_tracks(frames, cams, base, status, sigma, score, fps=100.0)
    assert rep.filled[1, 12:, 1].all()  # the lost marker is completed from its own samples on
    assert not rep.filled[1, :, 2].any()  # the one never identified there is not named by camera A alone
    assert not rep.filled[0].any()
    # the detections kept: marker 1's near its own samples in every frame of B (it is lost somewhere); not
    # the chart's, nor marker 0's or 2's (never lost / never identified in B)
    assert rep.counts["detections_near_lost"] == T and rep.counts["detections"] >= 3 * T


@pytest.mark.parametrize("kwargs, match", [
    ({"fps": 0}, "fps"),
    ({"frames": []}, "frames"),
    ({"status": np.zeros((2, 5, 3), np.int8)}, "expected"),
    ({"rigid": [(0, 3)]}, "rigid"),
    ({"rigid": [(1, 1)]}, "rigid"),
])
def test_complete_tracks_bad_input(kwargs, match):
    cams = _two_cameras()
    T, K = 4, 3
    args = {"frames": [ArrayFrames(np.zeros((T, 80, 100), np.float32))] * 2, "cameras": cams,
            "xy_px": np.zeros((2, T, K, 2)), "status": np.zeros((2, T, K), np.int8),
            "sigma_px": np.zeros((2, T, K)), "score": np.zeros((2, T, K)), "fps": 100.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        complete_tracks(args.pop("frames"), args.pop("cameras"), args.pop("xy_px"), args.pop("status"),
                        args.pop("sigma_px"), args.pop("score"), **args)


@pytest.mark.parametrize("kwargs, match", [
    ({"detect_score": 2.0}, "detect_score"),
    ({"pair_rms_px": -1.0}, "pair_rms_px"),
    ({"range_margin": 1.5}, "range_margin"),
    ({"min_length": 0}, "min_length"),
])
def test_tracklet_settings_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TrackletSettings(**kwargs)


def _moving_disk_frames(T=12, cover_from=8):
    """A marker moving 2 px/frame to the right; from frame ``cover_from`` a limb covers more of its right side."""
    frames, truth = [], []
    for t in range(T):
        x = 30.0 + 2.0 * t + 0.3
        img = _disk_image([(x, 40.2)], size=(80, 120), radius=4.0)
        if t >= cover_from:
            img[:, int(round(x)) + 2 - (t - cover_from):] = 0.3  # 2 px of the disk hidden, then one more a frame
        frames.append(img)
        truth.append((x, 40.2))
    return ArrayFrames(np.stack(frames)), np.array(truth)


def test_extend_runs_follows_a_marker_going_behind_a_limb_and_stops_when_it_is_gone():
    frames, truth = _moving_disk_frames()
    T = len(truth)
    xy = np.full((T, 1, 2), np.nan)
    st = np.full((T, 1), int(Status.LOST), np.int8)
    xy[:8, 0], st[:8, 0] = truth[:8], int(Status.TRACKED)
    st[0, 0] = int(Status.SEEDED)
    sigma, score = np.where(st == Status.LOST, np.nan, 0.02), np.where(st == Status.LOST, np.nan, 0.95)
    out_xy, out_st, out_sg, _, added = extend_runs(frames, xy, st, sigma, score, max_frames=5)
    n = int(added.sum())
    # frames 8.. show 5/9, then less of the disk: the fit holds while about half of it agrees
    assert 1 <= n <= 4 and added[8 : 8 + n, 0].all()
    assert (out_st[8 : 8 + n, 0] == Status.TRACKED).all() and (out_st[8 + n :, 0] == Status.LOST).all()
    # the fitted centres of the partly hidden marker: unbiased to a few tenths of a pixel (vision.fit_marker)
    assert_allclose(out_xy[8 : 8 + n, 0], truth[8 : 8 + n], atol=0.3)
    assert (out_sg[8 : 8 + n, 0] > 0.02).all()  # less of the marker: a larger sigma
    assert (st[8:, 0] == Status.LOST).all()  # the input is not changed


def test_extend_runs_does_not_take_a_neighbours_marker():
    frames, truth = _moving_disk_frames(cover_from=99)  # never covered
    T = len(truth)
    xy = np.full((T, 2, 2), np.nan)
    st = np.full((T, 2), int(Status.LOST), np.int8)
    xy[:8, 0], st[:8, 0] = truth[:8], int(Status.TRACKED)
    xy[8:, 1], st[8:, 1] = truth[8:], int(Status.TRACKED)  # landmark 1 holds the marker from frame 8 on
    sigma, score = np.full((T, 2), 0.02), np.full((T, 2), 0.95)
    *_, added = extend_runs(frames, xy, st, sigma, score)
    assert not added.any()


@pytest.mark.parametrize("kwargs, match", [
    ({"max_frames": -1}, "max_frames"),
    ({"search_px": -2.0}, "search_px"),
    ({"status": np.zeros((3, 2, 1), np.int8)}, "expected"),
])
def test_extend_runs_bad_input(kwargs, match):
    T, K = 4, 2
    args = {"xy_px": np.zeros((T, K, 2)), "status": np.zeros((T, K), np.int8), "sigma_px": np.zeros((T, K)),
            "score": np.zeros((T, K)), **kwargs}
    with pytest.raises(ValueError, match=match):
        extend_runs(ArrayFrames(np.zeros((T, 20, 20), np.float32)), args.pop("xy_px"), args.pop("status"),
                    args.pop("sigma_px"), args.pop("score"), **args)


def test_detect_markers_coarse_to_fine_finds_what_the_full_search_finds():
    rng = np.random.default_rng(5)
    truth = rng.uniform(20, 140, size=(12, 2)) * (1.0, 0.7)
    truth = truth[[all(np.hypot(*(truth[:i] - p).T) > 14) for i, p in enumerate(truth)]]
    img = _disk_image(truth, noise=3 / 255, rng=rng)
    fast = detect_markers(img, _template(), min_separation_px=4)
    full = detect_markers(img, _template(), min_separation_px=4, coarse_score=None)
    assert len(fast) == len(full) == len(truth)
    # the same peaks, refined the same way at full size
    assert_allclose(np.sort(fast[:, 0]), np.sort(full[:, 0]), atol=1e-9)


def test_link_tracklets_second_sample_chosen_by_where_its_velocity_leads():
    # marker a moves 5 px/frame to the right; marker b starts 4.5 px away and turns away from it
    a = np.array([[50.0 + 5 * t, 50.0] for t in range(6)])
    b = np.array([[53, 54], [52, 58], [47, 60], [42, 62], [37, 64], [32, 66]], dtype=float)
    trs = link_tracklets(_dets(np.stack([a, b], axis=1)))
    for tr in trs:  # one marker each
        assert (np.hypot(*(tr.xy_px - a[tr.frames]).T) < 1e-9).all() or (
            np.hypot(*(tr.xy_px - b[tr.frames]).T) < 1e-9).all()
    # at frame 1 both of a's candidates are within 5 and 8.3 px (less than the 4 px margin apart), but only
    # the true one's velocity leads to a detection at frame 2: a's tracklet starts at its first frame
    first_a = [tr for tr in trs if np.allclose(tr.xy_px[0], a[tr.frames[0]])]
    assert len(first_a) == 1 and first_a[0].frames[0] == 0 and len(first_a[0]) == 6


def test_name_tracklets_refutes_a_tracklet_named_by_a_wrong_run_and_doubts_the_run():
    cams, xy = _views()
    T, K = xy.shape[1:3]
    status = np.full((2, T, K), int(Status.TRACKED), np.int8)
    base = xy.copy()
    base[0, 10:30, 0] = xy[0, 10:30, 2]  # camera A's tracker followed marker 2 as landmark 0 ...
    status[0, 10:, 2] = int(Status.LOST)  # ... and lost landmark 2 there
    status[0, 30:, 0] = int(Status.LOST)
    trs = [[_tracklet(xy[0, :, 0], 0, 10), _tracklet(xy[0, :, 2], 10, T), _tracklet(xy[0, :, 1], 0, T)],
           [_tracklet(xy[1, :, k], 0, T) for k in range(K)]]
    labels, counts, doubted = name_tracklets(trs, cams, base, status, fps=100.0)
    # the A tracklet of marker 2 passes through landmark 0's (wrong) samples only, but camera B sees
    # landmark 0 elsewhere: it is not named 0, and the run that named it is doubted
    assert labels[0][1] != 0 and counts["refuted"] >= 1
    assert doubted[0, 10:30, 0].all() and doubted.sum() == 20


def test_detect_markers_small_template_matches_one_peak_fit_at_a_time():
    # a small template (below the coarse-to-fine size) is searched at full size and every peak fitted at once:
    # the result must be what fitting each peak of the score map on its own gives (ScoreMap.match)
    from vision import correlation_map

    rng = np.random.default_rng(11)
    yy, xx = np.mgrid[0:120, 0:160]
    truth = rng.uniform(12, 108, size=(30, 2)) * (1.4, 1.0)
    truth = truth[[all(np.hypot(*(truth[:i] - p).T) > 9) for i, p in enumerate(truth)]]
    img = sum(np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / 3.0) for x, y in truth)
    img = (img + rng.normal(0, 0.02, img.shape)).astype(np.float32)
    tpl = np.exp(-((xx[:7, :7] - 3) ** 2 + (yy[:7, :7] - 3) ** 2) / 3.0).astype(np.float32)
    got = detect_markers(img, tpl, min_score=0.8, min_separation_px=3)
    smap = correlation_map(img, tpl, centre_xy_px=(79.5, 59.5), search_radius_px=80)
    s = smap.scores
    ref = []
    for i, j in zip(*np.nonzero(s >= 0.8)):
        nb = s[max(i - 3, 0):i + 4, max(j - 3, 0):j + 4]
        if s[i, j] >= nb.max():
            m = smap.match((int(i), int(j)))
            if m.found:
                ref.append((*m.xy_px, m.score, m.sigma_px))
    ref = np.array(sorted(ref, key=lambda r: -r[2]))
    assert len(got) == len(truth) and len(ref) >= len(got)
    for row in got:  # each detection is the one-at-a-time fit of its peak: same arithmetic, float32 map
        d = np.hypot(*(ref[:, :2] - row[:2]).T)
        assert d.min() < 1e-3
        assert_allclose(row[2:], ref[np.argmin(d), 2:], rtol=1e-3, atol=1e-4)


def test_name_tracklets_pair_prefilter_gives_what_testing_every_pair_gives(monkeypatch):
    # among 40 clutter tracklets per camera (random walks, some near the epipolar lines of the markers)
    # the tracklets are named exactly as when every pair of tracklets is triangulated
    import vision.multiview.naming as naming

    rng = np.random.default_rng(21)
    cams, xy = _views()
    T, K = xy.shape[1:3]
    status = np.full((2, T, K), int(Status.LOST), np.int8)
    status[:, :10] = int(Status.TRACKED)
    status[:, 0] = int(Status.SEEDED)
    base = np.where((status != Status.LOST)[..., None], xy, np.nan)
    trs = [[_tracklet(xy[c, :, k], 0, T) for k in range(K)] for c in range(2)]
    for c in range(2):
        for _ in range(40):
            t0 = int(rng.integers(0, T - 8))
            t1 = int(rng.integers(t0 + 6, T + 1))
            start = xy[c, t0, rng.integers(K)] + rng.normal(0, 25, 2)  # near a marker: some fit, most do not
            walk = start + np.cumsum(rng.normal(0, 1.0, (T, 2)), axis=0)
            trs[c].append(_tracklet(walk, t0, t1))
    kept = []
    prefilter = naming._candidates
    monkeypatch.setattr(naming, "_candidates", lambda *a: kept.append(prefilter(*a)) or kept[-1])
    fast = name_tracklets(trs, cams, base, status, fps=100.0)
    assert K <= len(kept[0]) < 0.2 * 43 * 43  # the prefilter leaves the few pairs that can fit
    tested = []

    def every_pair(ta, tb, *args):
        pairs = [(a, b) for a in range(len(ta)) for b in range(len(tb))]
        tested.append(len(pairs))
        return pairs

    monkeypatch.setattr(naming, "_candidates", every_pair)
    slow = name_tracklets(trs, cams, base, status, fps=100.0)
    assert tested == [43 * 43]
    assert fast[0] == slow[0] and fast[1] == slow[1] and np.array_equal(fast[2], slow[2])
    assert fast[0][0][:K] == [0, 1, 2] and fast[0][1][:K] == [0, 1, 2]


def test_detect_markers_small_template_keeps_markers_centred_between_pixels():
    # a blob at (x.5, y.5) ties four pixels of the score map to float32 rounding: every marker is still found,
    # at its centre (by construction), by the full-size search of a small template
    yy, xx = np.mgrid[0:100, 0:160]
    truth = np.array([[20.5 + 30 * i, 25.5 + 40 * j] for i in range(5) for j in range(2)])
    img = sum(np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / 4.0) for x, y in truth).astype(np.float32)
    tpl = np.exp(-((xx[:9, :9] - 4) ** 2 + (yy[:9, :9] - 4) ** 2) / 4.0).astype(np.float32)
    got = detect_markers(img, tpl, min_score=0.8, min_separation_px=3, coarse_score=None)
    assert len(got) == len(truth)
    d = np.hypot(*(got[:, None, :2] - truth[None]).transpose(2, 0, 1))  # (found, true)
    assert sorted(np.argmin(d, axis=1).tolist()) == list(range(len(truth)))  # one detection per marker
    # the quadratic peak fit of a peak between pixels lands within a few hundredths of the centre
    assert d.min(axis=1).max() < 0.05
