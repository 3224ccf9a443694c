"""The last step of :func:`vision.track_camera`: marker centres and the reported uncertainty.

Every tracked or clicked sample on a point-symmetric feature (a marker) is
moved to its centre of symmetry; a tracked marker sample that is not
symmetric in a frame (partly hidden) is fitted with the marker's radial
profile from its click (:mod:`vision.marker_fit`), or flagged when the fit
fails; and the calibrated ``sigma_px`` is set
(:mod:`vision.track`, "Refinement and uncertainty").
"""

from __future__ import annotations

import math

import numpy as np

from calib import Status
from .frames import FrameError
from .marker_fit import fit_marker, marker_profile
from .subpixel import blob_scale, extract_template, match_template
from .track_settings import TrackerSettings

__all__ = ["feature_half_px", "fitted_sigma", "refine_samples", "symmetric_at", "symmetry_thresholds"]


def refine_samples(frames, arr, keys, s: TrackerSettings, shape, skipped: list, *, frames_to_do=None,
            tick=None) -> None:
    """Centre of symmetry of confident samples, and the reported sigma (:mod:`vision.track`); in place.

    ``arr`` is a :class:`vision.track.TrackArrays` of one camera; ``frames_to_do`` limits the work to those
    frames (a re-track); ``tick()`` is called once per frame.
    """
    T, K = arr.status.shape
    tracked = arr.status == Status.TRACKED
    clicked = arr.status == Status.SEEDED  # a click on a marker is moved to its centre too (status kept)
    if frames_to_do is not None:
        mask = np.zeros(T, bool)
        mask[list(frames_to_do)] = True
        tracked &= mask[:, None]
        clicked &= mask[:, None]
    halves: dict[int, int] = {}
    symmetric = np.zeros((T, K), dtype=bool)
    fitted = np.zeros((T, K), dtype=bool)
    fit_sigma = np.full((T, K), np.nan)
    scores = np.full((T, K), np.nan)
    corrected = arr.status == Status.CORRECTED  # not moved, but a correction on a whole marker gives its profile
    if frames_to_do is not None:
        corrected &= mask[:, None]
    busy = (tracked | clicked | corrected).any(axis=1)
    profiles: dict = {}  # landmark -> (MarkerProfile, symmetry score) of its first whole view (a click first)
    deferred: dict[int, list[int]] = {}  # frame -> landmarks to fit once their profile is known
    fit = s.refine_symmetric and s.fit_partial

    def fit_at(frame, t: int, k: int) -> bool:
        res = fit_marker(frame, arr.xy[t, k], profiles[k][0], noise=s.fit_noise, min_inliers=s.fit_min_inliers)
        if res.ok:  # a partly hidden marker, centred on the part that shows
            arr.xy[t, k] = res.xy_px
            fitted[t, k] = True
            fit_sigma[t, k] = fitted_sigma(res, s)
        return res.ok

    for t in range(T) if s.refine_symmetric else ():
        if tick is not None:
            tick()
        if not busy[t]:
            continue
        for frame in _read(frames, t, shape):
            todo = [int(k) for k in np.flatnonzero(tracked[t] | clicked[t] | corrected[t])]
            todo.sort(key=lambda k: tracked[t, k])  # the clicks first: they give the profiles first
            for k in todo:
                if k not in halves:  # the feature's size, at its first tracked sample
                    halves[k] = feature_half_px(frame, arr.xy[t, k])
                centre, sg, sym = symmetric_at(frame, tuple(arr.xy[t, k]), halves[k], s)
                whole = s.fit_track_symmetry if tracked[t, k] else s.fit_min_symmetry
                if fit and k not in profiles and centre is not None and sym >= whole:
                    try:
                        profiles[k] = (marker_profile(frame, centre, radius_px=2.0 * halves[k]), sym)
                    except ValueError:  # too near the border for the whole marker
                        pass
                if corrected[t, k]:
                    continue
                if fit and tracked[t, k] and not (centre is not None and k in profiles
                                                  and sym >= profiles[k][1] - s.fit_symmetry_drop):
                    if k not in profiles:
                        deferred.setdefault(t, []).append(k)
                    elif fit_at(frame, t, k):
                        continue
                if centre is not None:
                    scores[t, k] = sym
                    symmetric[t, k] = True
                    if clicked[t, k] and not sym >= s.fit_min_symmetry:
                        continue  # a click on a marker that is not whole there stays where it was made
                    arr.xy[t, k] = centre
                    arr.sigma[t, k] = sg if tracked[t, k] else math.hypot(s.sigma_scale * sg, s.sigma_floor_px)
    for t, ks in sorted(deferred.items()):  # samples before their landmark's first whole view
        ks = [k for k in ks if k in profiles
              and not (symmetric[t, k] and scores[t, k] >= profiles[k][1] - s.fit_symmetry_drop)]
        for frame in _read(frames, t, shape) if ks else ():
            for k in ks:
                if fit_at(frame, t, k):
                    scores[t, k] = np.nan
                    symmetric[t, k] = False
    plain = tracked & ~fitted
    arr.sigma[plain] = np.hypot(s.sigma_scale * arr.sigma[plain], s.sigma_floor_px)
    arr.sigma[fitted] = fit_sigma[fitted]
    if s.refine_symmetric and s.flag_asymmetric:
        # a marker (most of its samples symmetric) that is not symmetric in a frame is partly hidden there:
        # its template match is pulled towards the visible part, so the sample is doubtful (unless fitted)
        tried = tracked | clicked
        n_tried = tried.sum(axis=0)
        marker = (n_tried > 0) & ((symmetric | fitted).sum(axis=0) >= 0.5 * np.maximum(n_tried, 1))
        if marker.sum() >= s.marker_session_share * max(int((n_tried > 0).sum()), 1):
            marker = n_tried > 0  # a marker session: one never symmetric here is a marker partly hidden throughout
        refined = fitted | (symmetric & (scores >= symmetry_thresholds(scores, symmetric, s)[None, :]))
        doubtful = tracked & ~refined & marker[None, :]
        arr.status[doubtful] = int(Status.PREDICTED)


def fitted_sigma(fit, s: TrackerSettings) -> float:
    """Reported sigma of a sample centred by :func:`vision.fit_marker`, px.

    ``hypot(fit_sigma_scale * sigma / inlier_fraction, sigma_floor_px)``: the
    fit's covariance omits the profile's own error, which weighs more the
    less of the marker shows.
    """
    return math.hypot(s.fit_sigma_scale * fit.sigma_px / max(fit.inlier_fraction, 1e-3), s.sigma_floor_px)


def feature_half_px(frame, xy) -> int:
    """Half size of the symmetry test's patch: the feature's size (:func:`vision.subpixel.blob_scale`)."""
    return max(3, round(1.5 * blob_scale(frame, xy)))


def symmetry_thresholds(scores, symmetric, s: TrackerSettings) -> np.ndarray:
    """(K,) per-landmark symmetry score below which a marker sample is flagged.

    ``max(flag_min_symmetry, median - flag_symmetry_drop)`` with the median
    of the landmark's symmetric samples: how symmetric a marker looks
    depends on its size, blur and background, so a partly hidden one is
    told by its drop below its own typical score.
    """
    K = scores.shape[1]
    out = np.full(K, float(s.flag_min_symmetry))
    for k in range(K):
        own = scores[symmetric[:, k], k]
        if own.size:
            out[k] = max(s.flag_min_symmetry, float(np.median(own)) - s.flag_symmetry_drop)
    return out


def symmetric_at(frame, xy, half: int, s: TrackerSettings):
    """(centre, sigma of the centre, symmetry score) of a point-symmetric feature at ``xy``, or (None, nan, score)."""
    h, w = frame.shape
    c = xy
    m = None
    for _ in range(2):
        if not (half - 0.5 <= c[0] <= w - 0.5 - half and half - 0.5 <= c[1] <= h - 0.5 - half):
            return None, math.nan, math.nan
        patch = extract_template(frame, c, half_px=half)
        m = match_template(frame, np.ascontiguousarray(patch[::-1, ::-1]), centre_xy_px=c,
                           search_radius_px=math.ceil(2 * s.snap_seeds_px) + 1)
        if not m.found or not m.score >= s.snap_min_symmetry:
            return None, math.nan, m.score
        c = (0.5 * (c[0] + m.xy_px[0]), 0.5 * (c[1] + m.xy_px[1]))
    if math.dist(c, xy) > s.snap_seeds_px:
        return None, math.nan, m.score
    return c, 0.5 * m.sigma_px, m.score


def _read(frames, t: int, shape):
    """Frame ``t`` as float32 in a one-element list, or an empty list if it cannot be read (the passes skipped it)."""
    try:
        img = np.asarray(frames[t])
    except FrameError:
        return []
    return [img.astype(np.float32, copy=False)] if img.shape == shape else []
