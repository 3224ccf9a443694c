"""Re-finding a landmark a camera lost: where the other cameras, or its own 3-D motion, put it.

* :func:`find_anchors` predicts, for every sample a camera lacks, where the
  other cameras put the landmark (the rays' intersection when two or more see
  it; else the point of the one ray nearest to the landmark's 3-D track
  interpolated in time) and looks there for the landmark's template. A
  single clear match, not on another landmark, becomes a *key frame*
  (status ``TRACKED``) from which :func:`vision.track_camera` tracks the
  landmark forwards and backwards.
* :func:`find_anchors_3d`: when a limb hides a marker from all cameras at
  once, no other camera can say where it reappears. Its 3-D track can:
  extrapolated (or interpolated across the gap) from the frames where it
  was triangulated, it gives a sphere of radius

      R = reach_m + accel_reach_m_s2 * (gap / fps)**2 / 2

  (``gap`` in frames from the nearest triangulated sample: how far an
  acceleration of 50 m/s^2 takes it from where it was) where the landmark
  must be. It looks for the landmark's template near the sphere's image in every
  camera, triangulates every pair of candidates from two cameras (and a
  camera's confident sample, if one has it), keeps the 3-D points that
  reproject within ``min_px`` in both views, lie in the sphere and are
  neither another landmark's triangulated position nor inside the sphere of
  another landmark no two cameras see (it may have gone there as well), and
  accepts the landmark only when those points form a single cluster (2 cm):
  then each camera's candidate in it becomes a key frame (status
  ``TRACKED``). Markers look alike; in 3-D, with a motion to follow, they
  rarely do.

Both read :class:`vision.multiview.MultiviewSettings`.
"""

from __future__ import annotations

import math

import numpy as np

from calib import Status, intersect_rays, pixel_rays, project, vouched

from ..frames import FrameError
from ..subpixel import correlation_map, extract_template, find_peaks, match_template
from .crosscheck import MultiviewSettings, check_tracks

__all__ = ["find_anchors", "find_anchors_3d", "read_frame", "seed_templates", "track_positions_3d"]

_CLUSTER_M = 0.02


def track_positions_3d(xy, conf, cameras):
    """(T, K, 3) points where two or more cameras are confident (least-squares ray intersection), NaN elsewhere."""
    C, T, K, _ = xy.shape
    X = np.full((T, K, 3), np.nan)
    n = conf.sum(axis=0)
    if (n >= 2).any():
        rays = np.stack([pixel_rays(np.where(conf[c, ..., None], xy[c], np.nan), cam) for c, cam in enumerate(cameras)])
        o = np.broadcast_to(np.stack([cam.center_m for cam in cameras]), (T, K, C, 3))
        Xa = intersect_rays(o, np.nan_to_num(np.moveaxis(rays, 0, -2)), np.moveaxis(conf, 0, -1).astype(float))
        X[n >= 2] = Xa[n >= 2]
    return X


def _predict_3d(Xk, t: int, max_gap: int):
    """(centre, frames to the nearest triangulated sample) of landmark track Xk (T, 3) at frame t, or None."""
    ok = np.flatnonzero(np.isfinite(Xk).all(axis=-1))
    before, after = ok[ok < t], ok[ok > t]
    tb = int(before[-1]) if before.size and t - before[-1] <= max_gap else None
    ta = int(after[0]) if after.size and after[0] - t <= max_gap else None
    if tb is not None and ta is not None:
        w = (t - tb) / (ta - tb)
        return (1 - w) * Xk[tb] + w * Xk[ta], min(t - tb, ta - t)
    for u, side in ((tb, before), (ta, after)):
        if u is None:
            continue
        prev = side[-2] if side is before and side.size >= 2 else (side[1] if side is after and side.size >= 2 else None)
        if prev is not None and abs(int(prev) - u) == 1:
            v = Xk[u] - Xk[int(prev)]  # per frame, pointing away from the gap's side
            return Xk[u] + v * abs(t - u), abs(t - u)
        return Xk[u].copy(), abs(t - u)
    return None


def _reach_m(s: MultiviewSettings, gap: float, fps: float) -> float:
    """The search sphere's radius ``gap`` frames from the nearest triangulated sample (module docstring), m."""
    return s.reach_m + 0.5 * s.accel_reach_m_s2 * (gap / fps) ** 2


def _max_interp_frames(s: MultiviewSettings, fps: float) -> int:
    return round(s.max_interp_s * fps)


def _reach(Xj, t: int, s: MultiviewSettings, fps: float):
    """(centre, radius) of the sphere where a landmark not triangulated at ``t`` may be, or None if unknown."""
    pred = _predict_3d(Xj, t, _max_interp_frames(s, fps))
    if pred is None:
        return None
    centre, gap = pred
    return centre, _reach_m(s, gap, fps)


def _candidates(frame, template, centre_px, radius_px: float, s: MultiviewSettings, taken_px):
    """Sub-pixel template matches within ``radius_px`` of ``centre_px`` scoring >= min_score, off ``taken_px``."""
    r = int(math.ceil(radius_px)) + 2
    smap = correlation_map(frame, template, centre_xy_px=tuple(centre_px), search_radius_px=r)
    if smap.failure:
        return []
    out = []
    for i, j, sc in find_peaks(smap.scores, min_separation_px=3, max_peaks=16):
        p = smap.xy_px(i, j)
        if sc < s.min_score or math.dist(p, centre_px) > radius_px:
            continue
        if taken_px.size and np.min(np.linalg.norm(taken_px - p, axis=-1)) < s.min_separation_px:
            continue
        m = match_template(frame, template, centre_xy_px=p, search_radius_px=2)
        if m.found:
            out.append(np.array(m.xy_px))
    return out


def find_anchors_3d(frames, xy_px, status, cameras, keys, *, templates, fps: float,
                    settings: MultiviewSettings | None = None):
    """Key frames for landmarks no two cameras see, from their 3-D motion (see the module docstring).

    Parameters and returns as :func:`vision.multiview.find_anchors`.
    """
    s = settings or MultiviewSettings()
    xy = np.asarray(xy_px, dtype=float)
    st = np.asarray(status)
    C, T, K, _ = xy.shape
    conf = vouched(st) & np.isfinite(xy).all(axis=-1)
    X = track_positions_3d(xy, conf, cameras)
    n_conf = conf.sum(axis=0)
    out: list[dict[int, list]] = [{} for _ in range(C)]
    last = [{k: sorted(keys[c].get(k, ())) for k in range(K)} for c in range(C)]
    cache: dict[tuple[int, int], np.ndarray] = {}

    def frame_of(c, t):  # the last 64 frames read: memory that does not grow with the trial
        if (c, t) not in cache:
            cache[(c, t)] = read_frame(frames[c], t)
            if len(cache) > 64:
                cache.pop(next(iter(cache)))
        return cache[(c, t)]

    for k in range(K):
        done_until = -1
        for t in np.flatnonzero(n_conf[:, k] < 2):
            t = int(t)
            if t <= done_until:
                continue
            pred = _predict_3d(X[:, k], t, _max_interp_frames(s, fps))
            if pred is None:
                continue
            centre, gap = pred
            reach = _reach_m(s, gap, fps)
            if reach > s.max_reach_m:
                continue
            cand = {}  # camera -> list of (xy, is the camera's own confident sample)
            for c in range(C):
                if conf[c, t, k]:
                    cand[c] = [xy[c, t, k]]
                    continue
                if (c, k) not in templates or any(abs(u - t) < s.anchor_spacing for u in last[c][k]):
                    continue
                depth = float(np.dot(centre - cameras[c].center_m, cameras[c].R[2]))
                if depth <= reach:
                    continue
                p = project(centre, cameras[c])
                w, h = cameras[c].image_size
                half = templates[(c, k)].shape[0] // 2
                if not (half <= p[0] <= w - 1 - half and half <= p[1] <= h - 1 - half):
                    continue
                radius = reach * max(cameras[c].fx_px, cameras[c].fy_px) / depth + s.search_px
                taken = xy[c, t][conf[c, t] & (np.arange(K) != k)]
                frame = frame_of(c, t)
                found = [] if frame is None else _candidates(frame, templates[(c, k)], p, radius, s, taken)
                if found:
                    cand[c] = found
            points = []
            cams = sorted(cand)
            for i, a in enumerate(cams):
                for b in cams[i + 1:]:
                    for pa in cand[a]:
                        for pb in cand[b]:
                            P = _pair_point(pa, pb, cameras[a], cameras[b])
                            if P is None or np.linalg.norm(P - centre) > reach:
                                continue
                            ea = np.linalg.norm(project(P, cameras[a]) - pa)
                            eb = np.linalg.norm(project(P, cameras[b]) - pb)
                            if ea <= s.min_px and eb <= s.min_px:
                                points.append((P, {a: pa, b: pb}))
            others = X[t][np.arange(K) != k]
            others = others[np.isfinite(others).all(axis=-1)]
            points = [(P, v) for P, v in points
                      if not (others.size and np.min(np.linalg.norm(others - P, axis=-1)) < 2 * _CLUSTER_M)]
            # another landmark that no two cameras see may have gone there too: then it is not this one's
            rivals = [_reach(X[:, j], t, s, fps) for j in range(K) if j != k and n_conf[t, j] < 2]
            points = [(P, v) for P, v in points
                      if not any(r is not None and np.linalg.norm(P - r[0]) <= r[1] for r in rivals)]
            if not points:
                continue
            ref = points[0][0]
            if any(np.linalg.norm(P - ref) > _CLUSTER_M for P, _ in points):
                continue  # two places the landmark could be: leave it to a person
            views: dict[int, np.ndarray] = {}
            for _, v in points:
                for c, p in v.items():
                    if c in views and np.linalg.norm(views[c] - p) > 1.0:
                        views[c] = None  # two candidates of one camera in the cluster: ambiguous there
                    elif c not in views:
                        views[c] = p
            for c, p in views.items():
                if p is None or conf[c, t, k]:
                    continue
                out[c].setdefault(k, []).append((t, float(p[0]), float(p[1]), int(Status.TRACKED)))
                last[c][k] = sorted([*last[c][k], t])
            done_until = t + s.anchor_spacing - 1
    return out


def _pair_point(pa, pb, cam_a, cam_b):
    """Midpoint of the two rays through ``pa`` (camera a) and ``pb`` (camera b), m."""
    ra = pixel_rays(np.asarray(pa, dtype=float), cam_a)
    rb = pixel_rays(np.asarray(pb, dtype=float), cam_b)
    o = np.stack([cam_a.center_m, cam_b.center_m])
    P = intersect_rays(o[None], np.stack([ra, rb])[None], np.ones((1, 2)))[0]
    return P if np.isfinite(P).all() else None


def read_frame(frames, t: int):
    """Frame ``t`` of a camera as float32, or None if it cannot be read (the tracker skipped it too)."""
    try:
        return np.asarray(frames[int(t)], dtype=np.float32)
    except FrameError:
        return None


def _interp_track(X):
    """(T, 3) 3-D track with NaN gaps -> per frame (nearest-before index, nearest-after index)."""
    T = X.shape[0]
    ok = np.isfinite(X).all(axis=-1)
    idx = np.arange(T)
    before = np.where(ok, idx, -1)
    before = np.maximum.accumulate(before)
    after = np.where(ok, idx, T)
    after = np.minimum.accumulate(after[::-1])[::-1]
    return before, after


def _predict(c, xy, conf, cameras, X_tri, s: MultiviewSettings, fps: float):
    """Where the other cameras put each landmark in camera c.

    Returns ``(point (T, K, 2), segment dict (t, k) -> (M, 2) polyline)``:
    a point where two or more other cameras see the landmark (their rays'
    intersection, projected); a segment where one does (the part of its ray
    within reach of the landmark's 3-D track, projected); NaN / absent
    where none does or the track is too far away in time.
    """
    C, T, K, _ = xy.shape
    others = [b for b in range(C) if b != c]
    centres = np.stack([cameras[b].center_m for b in others])
    rays = np.stack([pixel_rays(np.where(conf[b, ..., None], xy[b], np.nan), cameras[b]) for b in others])
    n_other = conf[others].sum(axis=0)  # (T, K)
    X = np.full((T, K, 3), np.nan)
    multi = n_other >= 2
    if multi.any():
        o = np.broadcast_to(centres, (T, K, len(others), 3))
        d = np.moveaxis(rays, 0, -2)
        w = np.moveaxis(conf[others], 0, -1).astype(float)
        Xm = intersect_rays(o, np.nan_to_num(d), w)
        X[multi] = Xm[multi]
    segments = {}
    single = (n_other == 1) if s.single_ray else np.zeros_like(multi)
    steps = np.linspace(-1.0, 1.0, 41)
    for k in range(K):
        before, after = _interp_track(X_tri[:, k])
        for t in np.flatnonzero(single[:, k]):
            b_i = int(np.flatnonzero(conf[others, t, k])[0])
            near = [u for u in (before[t], after[t]) if 0 <= u < T and abs(u - t) <= _max_interp_frames(s, fps)]
            if not near:
                continue
            gap = min(abs(u - t) for u in near)
            o, d = centres[b_i], rays[b_i, t, k]
            depths = [float(np.dot(X_tri[u, k] - o, d)) for u in near]
            reach = s.reach_m + s.reach_m_s * gap / fps
            lo, hi = min(depths) - reach, max(depths) + reach
            pts = o + d * (0.5 * (lo + hi) + 0.5 * (hi - lo) * steps)[:, None]
            segments[(int(t), k)] = project(pts, cameras[c])
    return project(X, cameras[c]), segments


def _on_segment(frame, template, seg, s: MultiviewSettings):
    """The single clear match of ``template`` within ``search_px`` of the polyline ``seg``, or None."""
    h, w = frame.shape
    lo = np.floor(seg.min(axis=0)) - s.search_px
    hi = np.ceil(seg.max(axis=0)) + s.search_px
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w - 1, h - 1])
    if np.any(hi <= lo):
        return None
    centre = 0.5 * (lo + hi)
    radius = int(math.ceil(max(hi - lo) / 2)) + 1
    smap = correlation_map(frame, template, centre_xy_px=tuple(centre), search_radius_px=radius)
    if smap.failure:
        return None
    peaks = [(np.array(smap.xy_px(i, j)), sc) for i, j, sc in find_peaks(smap.scores, min_separation_px=2,
                                                                            max_peaks=32)]
    a, b = seg[:-1], seg[1:]

    def dist(p):
        ab = b - a
        u = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0, 1)
        return float(np.min(np.linalg.norm(p - (a + u[:, None] * ab), axis=1)))

    on = [(p, sc) for p, sc in peaks if dist(p) <= s.search_px]
    good = [(p, sc) for p, sc in on if sc >= s.min_score]
    if len(good) != 1:
        return None
    rivals = [sc for p, sc in on if sc >= good[0][1] - s.margin and p is not good[0][0]]
    if rivals:
        return None
    m = match_template(frame, template, centre_xy_px=tuple(good[0][0]), search_radius_px=2)
    return np.array(m.xy_px) if m.found else None


def find_anchors(frames, xy_px, status, cameras, keys, *, templates, fps: float,
                 settings: MultiviewSettings | None = None):
    """Key frames for samples a camera lacks, placed by the other cameras (see the module docstring).

    Parameters
    ----------
    frames : sequence of FrameSource, length C
        Each camera's frames (a :class:`vision.CachedFrames` avoids decoding again).
    xy_px : (C, T, K, 2) float, px
    status : (C, T, K) int
    cameras : sequence of calib.Camera, length C
    keys : sequence of mapping int -> set of int, length C
        Per camera, the key frames each landmark already has (no anchor is
        placed within ``anchor_spacing`` frames of one).
    templates : mapping (camera, landmark) -> (h, w) float32 ndarray
        The landmark's appearance in that camera (e.g. the patch at its seed).
    fps : float, frames/s
        The frame rate (the settings' speeds and times are per second).
    settings : MultiviewSettings, optional

    Returns
    -------
    list of dict int -> list of (frame, x_px, y_px, status)
        Per camera, the anchors per landmark (status ``TRACKED``), ready to
        join the seeds of :func:`vision.track_camera`.
    """
    s = settings or MultiviewSettings()
    xy, st = check_tracks(xy_px, status, cameras)
    C, T, K, _ = xy.shape
    conf = vouched(st) & np.isfinite(xy).all(axis=-1)
    # 3-D where two or more cameras are confident (for single-ray placement)
    X_tri = np.full((T, K, 3), np.nan)
    n_conf = conf.sum(axis=0)
    if (n_conf >= 2).any():
        rays = np.stack([pixel_rays(np.where(conf[c, ..., None], xy[c], np.nan), cam) for c, cam in enumerate(cameras)])
        o = np.broadcast_to(np.stack([cam.center_m for cam in cameras]), (T, K, C, 3))
        Xa = intersect_rays(o, np.nan_to_num(np.moveaxis(rays, 0, -2)), np.moveaxis(conf, 0, -1).astype(float))
        X_tri[n_conf >= 2] = Xa[n_conf >= 2]
    out = []
    for c in range(C):
        pred, segments = _predict(c, xy, conf, cameras, X_tri, s, fps)
        need = ~conf[c] & np.isfinite(pred).all(axis=-1)
        for t, k in segments:
            need[t, k] = not conf[c, t, k]
        anchors: dict[int, list] = {}
        last = {k: sorted(keys[c].get(k, ())) for k in range(K)}
        for t in np.flatnonzero(need.any(axis=1)):
            frame = None
            for k in np.flatnonzero(need[t]):
                k = int(k)
                tpl = templates.get((c, k))
                if tpl is None:
                    continue
                near = [u for u in last[k] if abs(u - t) < s.anchor_spacing]
                if near:
                    continue
                p = pred[t, k]
                w, h = cameras[c].image_size
                half = tpl.shape[0] // 2
                seg = segments.get((int(t), k))
                if seg is None and not (half <= p[0] <= w - 1 - half and half <= p[1] <= h - 1 - half):
                    continue
                if frame is None:
                    frame = read_frame(frames[c], t)
                    if frame is None:
                        break
                m = _unique_match(frame, tpl, p, s) if seg is None else _on_segment(frame, tpl, seg, s)
                if m is None:
                    continue
                others = np.flatnonzero(conf[c, t] & (np.arange(K) != k))
                if others.size and np.min(np.linalg.norm(xy[c, t, others] - m, axis=-1)) < s.min_separation_px:
                    continue
                anchors.setdefault(k, []).append((int(t), float(m[0]), float(m[1]), int(Status.TRACKED)))
                last[k] = sorted([*last[k], int(t)])
        out.append(anchors)
    return out


def _unique_match(frame, template, centre, s: MultiviewSettings):
    """The template's match near ``centre`` if it is single and clear, else None."""
    radius = math.ceil(s.search_px) + 2
    smap = correlation_map(frame, template, centre_xy_px=tuple(centre), search_radius_px=radius)
    if smap.failure:
        return None
    peaks = [(smap.xy_px(i, j), sc) for i, j, sc in find_peaks(smap.scores, min_separation_px=2)]
    if not peaks:
        return None
    best_xy, best = peaks[0]  # highest first
    if best < s.min_score or math.dist(best_xy, centre) > s.search_px:
        return None  # the best match is elsewhere: not a clear match at the predicted point
    if any(sc >= best - s.margin for xy, sc in peaks[1:] if math.dist(xy, best_xy) > 2):
        return None
    near = [(best_xy, best)]
    m = match_template(frame, template, centre_xy_px=near[0][0], search_radius_px=2)
    if not m.found or math.dist(m.xy_px, centre) > s.search_px:
        return None
    return np.array(m.xy_px)


def seed_templates(frames, keys_xy, *, half_px: int = 10) -> dict:
    """The patch at each landmark's first key frame per camera: ``{(camera, landmark): (2h+1, 2h+1)}``."""
    out = {}
    for c, per in enumerate(keys_xy):
        for k, clicks in per.items():
            if not clicks:
                continue
            t, x, y = min(clicks)[:3]
            frame = read_frame(frames[c], t)
            if frame is not None:
                out[(c, k)] = extract_template(frame, (x, y), half_px=half_px)
    return out
