"""Segment-length consistency: flag frames where a rigid segment changes length.

A rigid segment (upper arm, forearm, thigh, shank, ...) keeps its length;
a digitizing or tracking error at either end shows as a length that departs
from the trial's own robust mean (the paper's Table 3: a forearm measured
between 255 and 338 mm across 14 frames). The reference length is the median
over the trial; the spread is ``1.4826 MAD`` (the standard deviation for
Gaussian scatter). A frame is flagged where the length departs from the
median by more than the body model's one tolerance rule allows
(:func:`kinematics.rigid_tolerance_m`)::

    |L_t - median| > 3 sqrt(spread^2 + sigma_t^2) + RIGID_SLACK_M

with ``sigma_t`` the length's own propagated sigma at that frame, when the
3-D covariances are given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import RIGID_PAIRS, rigid_length_spread, rigid_tolerance_m

__all__ = ["SegmentLengthCheck", "check_segment_lengths"]

@dataclass(frozen=True)
class SegmentLengthCheck:
    """Result of :func:`check_segment_lengths` (S segments, T frames).

    Attributes
    ----------
    names : tuple of str
    ends : tuple of (str, str)
        Each segment's two landmarks, in the trial's names.
    lengths_m : (T, S) float, m
    reference_m : (S,) float, m
        Median length over the trial.
    spread_m : (S,) float, m
        ``1.4826 * MAD``.
    deviation_m : (T, S) float, m
        ``lengths_m - reference_m``.
    flagged : (T, S) bool
    flagged_frames : (T,) bool
        Any segment flagged in that frame.
    """

    names: tuple
    ends: tuple
    lengths_m: np.ndarray
    reference_m: np.ndarray
    spread_m: np.ndarray
    deviation_m: np.ndarray
    flagged: np.ndarray
    flagged_frames: np.ndarray


def check_segment_lengths(points_m, landmarks, *, segments=RIGID_PAIRS, cov_m2=None) -> SegmentLengthCheck:
    """Flag frames where a rigid segment's length departs from the trial's median.

    Parameters
    ----------
    points_m : (T, K, 3) float, m
    landmarks : sequence of str, length K
    segments : sequence of (name, landmark, landmark)
        Segments to check (default: the body's rigid pairs,
        :data:`kinematics.RIGID_PAIRS`, in the model's names); those whose
        landmarks the trial lacks are skipped.
    cov_m2 : (T, K, 3, 3) float, optional
        3-D covariances; the length's own sigma widens the band.

    Returns
    -------
    SegmentLengthCheck

    Examples
    --------
    >>> pts = np.zeros((10, 2, 3)); pts[:, 1, 2] = 0.30
    >>> pts[4, 1, 2] = 0.36                                   # a bad frame: +20 %
    >>> chk = check_segment_lengths(pts, ["r_elbow", "r_wrist"])
    >>> chk.names, np.flatnonzero(chk.flagged_frames).tolist(), float(chk.reference_m[0])
    (('r_forearm',), [4], 0.3)
    """
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise ValueError(f"points_m: expected shape (T, K, 3), got {pts.shape}")
    names = [str(n) for n in landmarks]
    if len(names) != pts.shape[1]:
        raise ValueError(f"landmarks: expected {pts.shape[1]} names, got {len(names)}")
    index = {n: i for i, n in enumerate(names)}
    keep = [(s, a, b) for s, a, b in segments if a in index and b in index]
    T = pts.shape[0]
    S = len(keep)
    lengths = np.full((T, S), np.nan)
    sig_len = np.zeros((T, S))
    for j, (_, a, b) in enumerate(keep):
        d = pts[:, index[b]] - pts[:, index[a]]
        lengths[:, j] = np.linalg.norm(d, axis=-1)
        if cov_m2 is not None:
            cov = np.asarray(cov_m2, dtype=float)
            u = d / lengths[:, j, None]
            c = cov[:, index[a]] + cov[:, index[b]]
            sig_len[:, j] = np.sqrt(np.maximum(np.einsum("ti,tij,tj->t", u, c, u), 0.0))
    ref = np.full(S, np.nan)
    spread = np.full(S, np.nan)
    tol = np.full((T, S), np.nan)
    for j in range(S):
        ref[j], spread[j] = rigid_length_spread(lengths[:, j])
        tol[:, j] = rigid_tolerance_m((), length_m=ref[j], sigma_m=np.hypot(spread[j], np.nan_to_num(sig_len[:, j])))[1]
    dev = lengths - ref
    flagged = np.abs(dev) > tol
    flagged &= np.isfinite(dev)
    return SegmentLengthCheck(tuple(s for s, _, _ in keep), tuple((a, b) for _, a, b in keep), lengths, ref, spread, dev, flagged, flagged.any(axis=1))
