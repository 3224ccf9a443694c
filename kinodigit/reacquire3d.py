"""Re-acquiring a landmark that every camera lost, from its own 3-D motion.

When a limb hides a marker from all cameras at once, no other camera can
say where it reappears (:func:`kinodigit.multiview.find_anchors` needs two
that see it). Its 3-D track can: extrapolated (or interpolated across the
gap) from the frames where it was triangulated, it gives a sphere of radius

    R = reach_m + accel_reach_m_per_frame2 * gap**2

(``gap`` in frames from the nearest triangulated sample; 0.0025 m per
frame squared is half of 50 m/s^2 at 100 frames/s) where the landmark must
be. :func:`find_anchors_3d` looks for the landmark's template near the
sphere's image in every camera, triangulates every pair of candidates from
two cameras (and a camera's confident sample, if one has it), keeps the 3-D
points that reproject within ``min_px`` in both views, lie in the sphere and
are neither another landmark's triangulated position nor inside the sphere
of another landmark no two cameras see (it may have gone there as well),
and accepts the landmark
only when those points form a single cluster (2 cm): then each camera's
candidate in it becomes a key frame (status ``TRACKED``). Markers look
alike; in 3-D, with a motion to follow, they rarely do.
"""

from __future__ import annotations

import math

import numpy as np

from calib import Status, pixel_rays, project
from vision import correlation_map, find_peaks, match_template

from .multiview import CONFIDENT_2D, MultiviewSettings, _intersect, read_frame

__all__ = ["find_anchors_3d", "track_positions_3d"]

_CLUSTER_M = 0.02


def track_positions_3d(xy, conf, cameras):
    """(T, K, 3) points where two or more cameras are confident (least-squares ray intersection), NaN elsewhere."""
    C, T, K, _ = xy.shape
    X = np.full((T, K, 3), np.nan)
    n = conf.sum(axis=0)
    if (n >= 2).any():
        rays = np.stack([pixel_rays(np.where(conf[c, ..., None], xy[c], np.nan), cam) for c, cam in enumerate(cameras)])
        o = np.broadcast_to(np.stack([cam.center_m for cam in cameras]), (T, K, C, 3))
        Xa = _intersect(o, np.nan_to_num(np.moveaxis(rays, 0, -2)), np.moveaxis(conf, 0, -1).astype(float))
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


def _reach(Xj, t: int, s: MultiviewSettings):
    """(centre, radius) of the sphere where a landmark not triangulated at ``t`` may be, or None if unknown."""
    pred = _predict_3d(Xj, t, s.max_interp_frames)
    if pred is None:
        return None
    centre, gap = pred
    return centre, s.reach_m + s.accel_reach_m_per_frame2 * gap * gap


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


def find_anchors_3d(frames, xy_px, status, cameras, keys, *, templates, settings: MultiviewSettings | None = None):
    """Key frames for landmarks no two cameras see, from their 3-D motion (see the module docstring).

    Parameters and returns as :func:`kinodigit.multiview.find_anchors`.
    """
    s = settings or MultiviewSettings()
    xy = np.asarray(xy_px, dtype=float)
    st = np.asarray(status)
    C, T, K, _ = xy.shape
    conf = np.isin(st, CONFIDENT_2D) & np.isfinite(xy).all(axis=-1)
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
            pred = _predict_3d(X[:, k], t, s.max_interp_frames)
            if pred is None:
                continue
            centre, gap = pred
            reach = s.reach_m + s.accel_reach_m_per_frame2 * gap * gap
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
            rivals = [_reach(X[:, j], t, s) for j in range(K) if j != k and n_conf[t, j] < 2]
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
    P = _intersect(o[None], np.stack([ra, rb])[None], np.ones((1, 2)))[0]
    return P if np.isfinite(P).all() else None
