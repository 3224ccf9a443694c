"""Extending tracked runs into the frames where a marker goes behind, or comes out from behind, a limb.

Template matching and the tracklet detector stop a few frames before a
marker is hidden: half covered, it no longer looks like its template. Its
visible part still fits the marker's radial profile
(:func:`vision.fit_marker`), though, and the run says where it is: the
constant-velocity (constant-acceleration from three samples) extrapolation
of the run's last samples. :func:`extend_runs` steps out of every run of
confident samples, one frame at a time, for at most ``max_frames``, and
keeps a step while

- the fit succeeds from the extrapolated position (within ``search_px``,
  at least ``min_inliers`` of the marker agreeing: about half of it
  showing, the truth's own threshold of "visible" on the synthetic trials);
- the fitted centre is within ``max_step_px`` of the extrapolation;
- no other landmark's confident sample in that frame is within
  ``min_separation_px`` (a neighbour's marker is not taken).

An added sample is ``TRACKED`` with the fitted ``sigma_px`` of
:func:`vision.track_refine.fitted_sigma`; the profile is measured where the
marker shows whole (its click, or else its first confident sample scoring
at least ``fit_track_symmetry`` for point symmetry).

Image points are ``(x, y)`` px (``docs/conventions.md``); time is axis 0.
"""

from __future__ import annotations

import math

import numpy as np

from calib import CLICKED, VOUCHED, Status

from .frames import FrameError
from .marker_fit import fit_marker, marker_profile
from .track_refine import feature_half_px, fitted_sigma, symmetric_at
from .track_settings import TrackerSettings

__all__ = ["extend_runs"]



def _frame(frames, t: int, cache: dict):
    if t not in cache:
        try:
            cache[t] = np.asarray(frames[t], dtype=np.float32)
        except FrameError:
            cache[t] = None
        if len(cache) > 64:  # a small window: the steps go frame by frame
            cache.pop(next(iter(cache)))
    return cache[t]


def _profile(frames, xy, status, k: int, s: TrackerSettings, cache: dict):
    """The marker profile of landmark ``k`` from a whole view, or None."""
    order = [t for t in np.flatnonzero(np.isin(status[:, k], CLICKED))]
    order += [t for t in np.flatnonzero(status[:, k] == int(Status.TRACKED))][:: max(1, 5)]
    for t in order[:40]:
        img = _frame(frames, int(t), cache)
        if img is None:
            continue
        half = feature_half_px(img, tuple(xy[t, k]))
        centre, _, sym = symmetric_at(img, tuple(xy[t, k]), half, s)
        need = s.fit_min_symmetry if status[t, k] != int(Status.TRACKED) else s.fit_track_symmetry
        if centre is not None and sym >= need:
            try:
                return marker_profile(img, centre, radius_px=2.0 * half)
            except ValueError:  # too near the border
                continue
    return None


def _extrapolate(pts: list) -> np.ndarray:
    """Next position from the last samples of a run (nearest first)."""
    p = [np.asarray(q, dtype=float) for q in pts]
    if len(p) == 1:
        return p[0]
    nxt = 2 * p[0] - p[1]
    if len(p) >= 3:
        nxt = nxt + (p[0] - 2 * p[1] + p[2])
    return nxt


def extend_runs(frames, xy_px, status, sigma_px, score, *, max_frames: int = 5, search_px: float = 2.0,
                max_step_px: float = 2.5, min_separation_px: float = 6.0,
                settings: TrackerSettings | None = None):
    """Extend every run of confident samples of one camera with marker fits (module docstring).

    Parameters
    ----------
    frames : vision.FrameSource
        The camera's frames.
    xy_px : (T, K, 2) float, px
    status : (T, K) int
        ``calib.Status`` codes; only lost and flagged samples are replaced.
    sigma_px, score : (T, K) float
    max_frames : int
        Frames a run may grow by at each end.
    search_px, max_step_px, min_separation_px : float
        The fit's search radius, the farthest a kept centre may be from the
        extrapolation, and the nearest it may be to another landmark's
        confident sample, px.
    settings : vision.TrackerSettings, optional
        The fit's noise, inlier share and sigma (``fit_*``), and the symmetry a
        whole view needs.

    Returns
    -------
    xy_px, status, sigma_px, score, added
        Copies of the inputs with the added samples, and the (T, K) bool
        mask of those.

    Examples
    --------
    >>> from vision import ArrayFrames
    >>> yy, xx = np.mgrid[0:48, 0:64]
    >>> def disk(x, y):
    ...     r = np.hypot(xx - x, yy - y)
    ...     return (np.clip(5.5 - r, 0, 1) * 0.6 + np.clip(7.5 - r, 0, 1) * -0.4 + 0.5).astype(np.float32)
    >>> imgs = [disk(20.0 + 2 * t, 24.0) for t in range(6)]
    >>> imgs[5][:, 31:] = 0.3  # frame 5: a limb covers the right side of the marker (centre at x = 30)
    >>> xy = np.array([[[20.0 + 2 * t, 24.0]] for t in range(6)])
    >>> st = np.array([[1], [3], [3], [3], [3], [6]], dtype=np.int8)  # seeded, tracked x 4, lost
    >>> xy[5] = np.nan
    >>> out = extend_runs(ArrayFrames(imgs), xy, st, np.full((6, 1), 0.05), np.full((6, 1), 0.9))
    >>> bool(out[4][5, 0]), bool(np.hypot(*(out[0][5, 0] - (30.0, 24.0))) < 0.2)
    (True, True)
    """
    s = settings or TrackerSettings()
    xy = np.array(xy_px, dtype=float)
    st = np.array(status, dtype=np.int8)
    sg = np.array(sigma_px, dtype=float)
    sc = np.array(score, dtype=float)
    if st.ndim != 2 or xy.shape != (*st.shape, 2) or sg.shape != st.shape or sc.shape != st.shape:
        raise ValueError(f"xy_px, status, sigma_px, score: expected (T, K, 2) and (T, K), got {xy.shape}, "
                         f"{st.shape}, {sg.shape}, {sc.shape}")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int | np.integer) or max_frames < 0:
        raise ValueError(f"max_frames: expected an integer >= 0, got {max_frames!r}")
    for name, v in (("search_px", search_px), ("max_step_px", max_step_px),
                    ("min_separation_px", min_separation_px)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
            raise ValueError(f"{name}: expected a number >= 0, got {v!r}")
    T, K = st.shape
    added = np.zeros((T, K), dtype=bool)
    cache: dict = {}
    conf = np.isin(st, VOUCHED)
    for k in range(K) if max_frames else ():
        runs = np.flatnonzero(np.diff(np.r_[0, conf[:, k].astype(np.int8), 0]))  # starts and stops
        if not runs.size:
            continue
        profile = None
        for a, b in zip(runs[::2], runs[1::2]):  # run [a, b)
            for step, edge in ((1, b - 1), (-1, a)):
                tail = [edge - step * i for i in range(3) if a <= edge - step * i < b]
                pts = [xy[t, k] for t in tail]
                t = edge + step
                for _ in range(max_frames):
                    if not (0 <= t < T) or conf[t, k]:
                        break
                    if profile is None:
                        profile = _profile(frames, xy, st, k, s, cache) or False
                    if profile is False:  # no whole view of this marker: nothing to fit
                        break
                    img = _frame(frames, t, cache)
                    if img is None:
                        break
                    guess = _extrapolate(pts)
                    fit = fit_marker(img, guess, profile, noise=s.fit_noise, search_px=search_px,
                                     min_inliers=s.fit_min_inliers)
                    if not fit.ok or math.dist(fit.xy_px, guess) > max_step_px:
                        break
                    others = xy[t][conf[t] & (np.arange(K) != k)]
                    if others.size and np.min(np.hypot(*(others - fit.xy_px).T)) < min_separation_px:
                        break
                    xy[t, k], st[t, k] = fit.xy_px, int(Status.TRACKED)
                    sg[t, k], sc[t, k] = fitted_sigma(fit, s), math.nan
                    added[t, k] = True
                    pts = [fit.xy_px, *pts[:2]]
                    t += step
        conf[:, k] |= added[:, k]
    return xy, st, sg, sc, added
