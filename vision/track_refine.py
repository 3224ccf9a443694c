"""The last step of :func:`vision.track_camera`: marker centres and the reported uncertainty.

Every tracked or clicked sample on a point-symmetric feature (a marker) is
moved to its centre of symmetry; a marker that is not symmetric in a frame
(partly hidden) is flagged there; and the calibrated ``sigma_px`` is set
(:mod:`vision.track`, "Refinement and uncertainty").
"""

from __future__ import annotations

import math

import numpy as np

from calib.provenance import Status
from vision.frames import FrameError
from vision.subpixel import blob_scale, extract_template, match_template
from vision.track_settings import TrackerSettings

__all__: list[str] = []  # internal to vision.track


def _refine(frames, arr, keys, s: TrackerSettings, shape, skipped: list, *, frames_to_do=None,
            tick=None) -> None:
    """Centre of symmetry of confident samples, and the reported sigma (:mod:`vision.track`); in place."""
    T, K = arr.status.shape
    tracked = arr.status == Status.TRACKED
    clicked = arr.status == Status.SEEDED  # a click on a marker is moved to its centre too (status kept)
    if frames_to_do is not None:
        mask = np.zeros(T, bool)
        mask[list(frames_to_do)] = True
        tracked &= mask[:, None]
        clicked &= mask[:, None]
    halves = {}
    symmetric = np.zeros((T, K), dtype=bool)
    scores = np.full((T, K), np.nan)
    busy = (tracked | clicked).any(axis=1)
    for t in range(T) if s.refine_symmetric else ():
        if tick is not None:
            tick()
        if not busy[t]:
            continue
        for frame in _read(frames, t, shape):
            for k in np.flatnonzero(tracked[t] | clicked[t]):
                k = int(k)
                if k not in halves:  # the feature's size, at its first tracked sample
                    halves[k] = max(3, round(1.5 * blob_scale(frame, arr.xy[t, k])))
                centre, sg, sym = _symmetric(frame, tuple(arr.xy[t, k]), halves[k], s)
                if centre is not None:
                    scores[t, k] = sym
                    symmetric[t, k] = True
                    arr.xy[t, k] = centre
                    arr.sigma[t, k] = sg if tracked[t, k] else math.hypot(s.sigma_scale * sg, s.sigma_floor_px)
    arr.sigma[tracked] = np.hypot(s.sigma_scale * arr.sigma[tracked], s.sigma_floor_px)
    if s.refine_symmetric and s.flag_asymmetric:
        # a marker (most of its samples symmetric) that is not symmetric in a frame is partly hidden there:
        # its template match is pulled towards the visible part, so the sample is doubtful
        tried = tracked | clicked
        n_tried = tried.sum(axis=0)
        marker = (n_tried > 0) & (symmetric.sum(axis=0) >= 0.5 * np.maximum(n_tried, 1))
        refined = symmetric & (scores >= symmetry_thresholds(scores, symmetric, s)[None, :])
        doubtful = tracked & ~refined & marker[None, :]
        arr.status[doubtful] = int(Status.PREDICTED)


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


def _symmetric(frame, xy, half: int, s: TrackerSettings):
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
