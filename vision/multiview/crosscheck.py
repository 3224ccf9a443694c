"""What one camera's tracker cannot know: whether the other cameras agree with it.

Markers look alike, so after an occlusion a single camera cannot tell which
landmark reappeared. The other cameras can: a landmark seen (confidently)
by them lies on their viewing rays. These functions use this, on the tracks
of all cameras of a trial (``(C, T, K, 2)`` px, distorted, NaN missing):

* :func:`crosscheck` flags every confident sample that no other camera
  agrees with: the midpoint of its ray and the other camera's ray
  reprojects farther than ``max(min_px, n_sigma * sigma_px)`` from either
  sample (an identity swap or a drift), or, where two or more other cameras
  see the landmark, the point their rays fix reprojects that far from it
  (one pair of views leaves an error along the epipolar line unseen); with
  two cameras both samples of a disagreeing pair are flagged, with more the
  odd one out;
* :func:`verify_runs` judges whole tracked runs by the same votes: an
  identity belongs to a run, not to a frame.

Re-finding what a camera lost from the others is :mod:`vision.multiview.anchors`;
both read :class:`MultiviewSettings`. All take the cameras in the order of
axis 0; none changes its inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib import CLICKED, Camera, Status, intersect_rays, pixel_rays, project, vouched

__all__ = ["MultiviewSettings", "check_tracks", "crosscheck", "verify_runs"]


@dataclass(frozen=True)
class MultiviewSettings:
    """Options of :func:`crosscheck` and :func:`find_anchors`.

    Attributes
    ----------
    min_px : float
        Smallest disagreement threshold, px.
    n_sigma : float
        Threshold in units of the samples' ``sigma_px``.
    search_px : float
        Radius around the predicted point in which the template must match, px.
    min_score : float
        NCC score an anchor's match needs.
    margin : float
        A second peak within the search radius scoring within this margin of
        the best makes the prediction ambiguous: no anchor.
    min_separation_px : float
        An anchor must be at least this far from other landmarks' confident samples, px.
    max_interp_s : float, s
        Largest time from the landmark's 3-D track (frames where two cameras
        see it) at which one camera's ray is still searched.
    anchor_spacing : int
        Anchors of one landmark in one camera at least this many frames apart.
    single_ray : bool
        Also place anchors from a single other camera's ray (a 1-D
        constraint: on a synthetic two-camera trial it re-acquired more but
        let through wrong identities, so it is off by default).
    unconfirmed_runs, min_confirmations : bool, int
        Flag a tracked run that neither starts nor ends at a click and that
        other cameras see (and agree with) in fewer than
        ``min_confirmations`` of its frames: a re-acquisition that nothing
        confirms (:func:`verify_runs`).
    accel_reach_m_s2, max_reach_m : float
        Re-acquisition from the landmark's own 3-D motion
        (:mod:`vision.multiview.anchors`): the search sphere's radius grows by
        ``accel_reach_m_s2 * t**2 / 2`` with the time ``t`` since the last
        triangulated sample (m/s^2: the largest acceleration assumed), and no
        search is made once it exceeds ``max_reach_m`` (m).
    calibrate_sigma : bool
        Scale each landmark's ``sigma_px`` so that it explains the
        landmark's epipolar residuals in the trial
        (:func:`vision.multiview.calibrate_sigma`), before the cross-check
        and in the output; the cross-check then also allows each camera
        pair's measured systematic offset (:func:`vision.multiview.camera_agreement`).
    max_contradictions, contradicted_fraction : int, float
        A tracked run with more blamed frames than both is flagged whole
        (:func:`verify_runs`).
    reach_m, reach_m_s : float
        Where only one other camera sees the landmark, its ray is searched
        over the depths of the 3-D track's nearest samples plus ``reach_m +
        reach_m_s * t`` either way, ``t`` the time to them (m, and m/s: the
        largest speed assumed).
    """

    min_px: float = 2.0
    n_sigma: float = 4.0
    search_px: float = 3.0
    min_score: float = 0.8
    margin: float = 0.1
    min_separation_px: float = 6.0
    max_interp_s: float = 0.3
    anchor_spacing: int = 5
    reach_m: float = 0.1
    reach_m_s: float = 10.0
    single_ray: bool = False
    max_contradictions: int = 2
    contradicted_fraction: float = 0.2
    unconfirmed_runs: bool = True
    min_confirmations: int = 3
    accel_reach_m_s2: float = 50.0
    max_reach_m: float = 0.5
    calibrate_sigma: bool = True

    def __post_init__(self):
        for name in ("min_px", "n_sigma", "search_px", "min_separation_px"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive number, got {v!r}")
        for name in ("reach_m", "reach_m_s", "accel_reach_m_s2", "max_reach_m", "max_interp_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        for name in ("anchor_spacing",):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")


def check_tracks(xy_px, status, cameras):
    """``(xy, status)`` of a trial's tracks ``(C, T, K, 2)``, ``(C, T, K)``, checked against ``cameras``."""
    xy = np.asarray(xy_px, dtype=float)
    st = np.asarray(status)
    if xy.ndim != 4 or xy.shape[-1] != 2:
        raise ValueError(f"xy_px: expected shape (C, T, K, 2), got {xy.shape}")
    if st.shape != xy.shape[:3]:
        raise ValueError(f"status: expected shape {xy.shape[:3]}, got {st.shape}")
    if len(cameras) != xy.shape[0] or not all(isinstance(c, Camera) for c in cameras):
        raise ValueError(f"cameras: expected {xy.shape[0]} calib.Camera objects (one per view), got {len(cameras)}")
    return xy, st


def _agreement(xy, st, sig, cameras, s: MultiviewSettings, offsets=None):
    """Per sample: (agrees with some other camera, seen by another camera) masks, and pairwise disagreement.

    ``disagree[(a, b)]`` is the (T, K) mask where cameras a and b both see
    the landmark confidently and their rays do not meet. ``offsets[(a, b)]``
    (px): the pair's measured systematic epipolar offset, half of which each
    view's tolerance allows on top (the calibration's share of the gap).
    """
    offsets = offsets or {}
    C = xy.shape[0]
    conf = vouched(st) & np.isfinite(xy).all(axis=-1)
    rays = np.stack([pixel_rays(np.where(conf[c, ..., None], xy[c], np.nan), cam) for c, cam in enumerate(cameras)])
    centres = np.stack([cam.center_m for cam in cameras])
    agree = np.zeros(st.shape, dtype=bool)
    seen_by_other = np.zeros(st.shape, dtype=bool)
    disagree = {}
    for a in range(C):
        for b in range(a + 1, C):
            both = conf[a] & conf[b]
            if not both.any():
                continue
            o = np.broadcast_to(np.stack([centres[a], centres[b]]), both.shape + (2, 3))
            d = np.stack([rays[a], rays[b]], axis=-2)
            X = intersect_rays(o, np.nan_to_num(d), both[..., None].astype(float) * np.ones(2))
            ea = np.linalg.norm(project(X, cameras[a]) - xy[a], axis=-1)
            eb = np.linalg.norm(project(X, cameras[b]) - xy[b], axis=-1)
            slack = 0.5 * abs(offsets.get((a, b), 0.0))
            tol_a = np.maximum(s.min_px, s.n_sigma * np.nan_to_num(sig[a], nan=0.0)) + slack
            tol_b = np.maximum(s.min_px, s.n_sigma * np.nan_to_num(sig[b], nan=0.0)) + slack
            ok = both & (ea <= tol_a) & (eb <= tol_b)
            agree[a] |= ok
            agree[b] |= ok
            seen_by_other[a] |= both
            seen_by_other[b] |= both
            disagree[(a, b)] = both & ~ok
    if C >= 3:  # where two or more others see it, their rays fix the point: no slack along an epipolar line
        for a in range(C):
            others = [b for b in range(C) if b != a]
            n = conf[others].sum(axis=0)
            fixed = conf[a] & (n >= 2)
            if not fixed.any():
                continue
            o = np.broadcast_to(centres[others], n.shape + (len(others), 3))
            X = intersect_rays(o, np.nan_to_num(np.moveaxis(rays[others], 0, -2)),
                           np.moveaxis(conf[others], 0, -1).astype(float))
            e = np.linalg.norm(project(X, cameras[a]) - xy[a], axis=-1)
            tol = (np.maximum(s.min_px, s.n_sigma * np.nan_to_num(sig[a], nan=0.0))
                   + 0.5 * max((abs(offsets.get((min(a, b), max(a, b)), 0.0)) for b in others), default=0.0))
            agree[a] = np.where(fixed, e <= tol, agree[a])
            for b in others:
                pair = (min(a, b), max(a, b))
                if pair in disagree:
                    disagree[pair] = disagree[pair] | (fixed & conf[b] & ~(e <= tol))
    return conf, agree, seen_by_other, disagree


def _runs(mask_1d):
    """(start, stop) of the runs of True in a 1-D bool array."""
    d = np.diff(np.r_[0, mask_1d.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def verify_runs(xy_px, status, sigma_px, cameras, *, settings: MultiviewSettings | None = None,
                offsets_px=None) -> np.ndarray:
    """Tracked runs that the other cameras contradict, flagged whole.

    A landmark's identity belongs to a run of ``TRACKED`` samples (between
    key frames, losses and doubtful samples), not to a frame: a wrong
    re-acquisition stays wrong until the track is lost again. For every
    run, each frame where another camera also sees the landmark confidently
    is a vote: agreement (the rays meet, as in :func:`crosscheck`) or
    contradiction. Where two cameras contradict each other the blame goes
    to the sample in the shorter run (the newer identity). A run with more
    than ``max(max_contradictions, contradicted_fraction * votes)`` blamed
    frames is flagged entirely; single blamed frames are flagged too. A run
    that neither starts nor ends at a click and that another camera
    agrees with in fewer than ``min_confirmations`` frames is flagged as well
    (``unconfirmed_runs``): nothing vouches for its identity.

    Parameters and returns as :func:`crosscheck`; ``offsets_px`` as there.
    """
    s = settings or MultiviewSettings()
    xy, st = check_tracks(xy_px, status, cameras)
    sig = np.broadcast_to(np.asarray(sigma_px, dtype=float), st.shape)
    C, T, K = st.shape
    conf, agree, seen, disagree = _agreement(xy, st, sig, cameras, s, offsets_px)
    tracked = st == int(Status.TRACKED)
    run_len = np.zeros(st.shape)
    run_id = np.full(st.shape, -1)
    runs = []
    for c in range(C):
        for k in range(K):
            for a, b in _runs(tracked[c, :, k]):
                run_len[c, a:b, k] = b - a
                run_id[c, a:b, k] = len(runs)
                runs.append((c, k, a, b))
    blamed = np.zeros(st.shape, dtype=bool)
    for (a, b), dis in disagree.items():
        if not dis.any():
            continue
        la = np.where(tracked[a], run_len[a], np.inf)  # clicks are never to blame
        lb = np.where(tracked[b], run_len[b], np.inf)
        blame_a = dis & ~agree[a] & (la <= lb)
        blame_b = dis & ~agree[b] & (lb <= la)
        blamed[a] |= blame_a
        blamed[b] |= blame_b
    flagged = blamed & tracked
    clicked = np.isin(st, CLICKED)
    for i, (c, k, a, b) in enumerate(runs):
        votes = int(seen[c, a:b, k].sum())
        bad = int(blamed[c, a:b, k].sum())
        agreed = int((seen & agree)[c, a:b, k].sum())
        if bad > max(s.max_contradictions, s.contradicted_fraction * votes):
            flagged[c, a:b, k] = True
        # a run that no click starts or ends, and that no other camera ever sees, has an identity
        # nobody vouches for (a re-acquisition within one camera): flag it
        from_click = (a > 0 and clicked[c, a - 1, k]) or (b < T and clicked[c, b, k])
        if s.unconfirmed_runs and agreed < s.min_confirmations and not from_click:
            flagged[c, a:b, k] = True
    return flagged


def crosscheck(xy_px, status, sigma_px, cameras, *, settings: MultiviewSettings | None = None,
               offsets_px=None) -> np.ndarray:
    """Confident samples that no other camera agrees with.

    Parameters
    ----------
    xy_px : (C, T, K, 2) float, px
    status : (C, T, K) int
        ``calib.Status`` codes; only ``SEEDED``, ``CORRECTED`` and ``TRACKED`` samples take part.
    sigma_px : (C, T, K) float, px
    cameras : sequence of calib.Camera, length C
    settings : MultiviewSettings, optional
    offsets_px : mapping (a, b) -> float, px, optional
        Each camera pair's measured systematic epipolar offset
        (:func:`vision.multiview.camera_agreement`): a calibration that
        disagrees with the footage by that much does not make right samples
        disagree (half of it is allowed in each view on top of the
        tolerance).

    Returns
    -------
    (C, T, K) bool
        ``True`` where a confident sample is contradicted by every other
        camera that sees the landmark (at least one does). Samples no other
        camera sees are never flagged.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    ...         for n, p in (("A", (10, 0, 1)), ("B", (0, 10, 1)))]
    >>> X = np.array([[[0.0, 0.0, 1.0], [0.3, 0.2, 1.5]]])  # (T=1, K=2, 3)
    >>> xy = np.stack([project(X, c) for c in cams])
    >>> st = np.full((2, 1, 2), 3)
    >>> crosscheck(xy, st, np.full((2, 1, 2), 0.2), cams).any()
    np.False_
    >>> xy[0, 0, 1] += 15.0  # camera A's sample of landmark 1 swapped onto something else
    >>> crosscheck(xy, st, np.full((2, 1, 2), 0.2), cams)[:, 0, 1].tolist()
    [True, True]
    """
    s = settings or MultiviewSettings()
    xy, st = check_tracks(xy_px, status, cameras)
    sig = np.broadcast_to(np.asarray(sigma_px, dtype=float), st.shape)
    conf, agree, seen_by_other, _ = _agreement(xy, st, sig, cameras, s, offsets_px)
    return conf & seen_by_other & ~agree
