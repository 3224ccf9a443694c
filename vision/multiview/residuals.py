"""What the cameras say about each other's samples: epipolar residuals, and the sigma they imply.

Two cameras that both vouch for a landmark in a frame give a residual the
calibration and the tracker must explain: the signed distance of one
sample from the epipolar line of the other, the mean of both ways
(:func:`calib.symmetric_epipolar_distances`).
Over a trial the residuals of a camera pair have

* a **median** (``offset_px``): with a calibration that agrees with the
  footage, zero within its standard error; a constant offset is the
  calibration disagreeing with the videos (a rotation or a translation
  off), which :func:`camera_agreement` reports (``disagrees``) rather than
  letting the cross-camera stages flag right samples or name wrong ones;
* a **spread** (1.4826 MAD about the median): the tracks' own error
  perpendicular to the epipolar lines, which the samples' ``sigma_px``
  must explain. :func:`calibrate_sigma` scales each landmark's
  ``sigma_px`` up so that the residuals, divided by the sigma they should
  have (``hypot(sigma_a, sigma_b)``), have a robust standard deviation of
  at most 1: about 68 and 95 % of the errors then fall within 1 and 2 sigma
  on footage where the tracker's own model of its uncertainty is too
  confident (features, blur, compression). It never scales a sigma down:
  the residuals cannot see an error the cameras share (a marker's image
  centre off the projection of its 3-D centre in both views), so they can
  prove a sigma too small but not too large (on the synthetic trials the
  residuals alone would make the tracker's markers 1.5 times too confident:
  65 % of the errors within 1 sigma instead of 80 %).

* a **floor** (:func:`sigma_floor`): an error every sample has beyond what
  its match's shape says (compression, grain, the template's own bias),
  which a factor per landmark cannot fit because it matters only where the
  sigma is small. It is measured on the residuals whose expected spread is
  in the lowest quarter, after the factors, and added in quadrature.

Both are measured on the trial itself; no threshold here was tuned on a
render. A landmark with too few residuals (fewer than ``min_pairs``) takes
the factor of all the trial's landmarks pooled.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass

import numpy as np

from calib import PairResiduals, symmetric_epipolar_distances, vouched

from .crosscheck import check_tracks

__all__ = ["PairAgreement", "calibrate_sigma", "camera_agreement", "sigma_factors", "sigma_floor"]

logger = logging.getLogger("vision.multiview")

#: Robust standard deviation of a normal sample from its median absolute deviation.
_MAD_SD = 1.4826


@dataclass(frozen=True)
class PairAgreement:
    """How two cameras' vouched-for samples agree (epipolar residuals of camera ``b`` against ``a``).

    Attributes
    ----------
    a, b : int
        Camera indices (trial order), ``a < b``.
    n : int
        Samples of one landmark in one frame that both cameras vouch for.
    offset_px : float, px
        Median signed residual; NaN when ``n`` is 0.
    spread_px : float, px
        Robust standard deviation of the residuals about the median.
    expected_px : float, px
        Median of ``hypot(sigma_a, sigma_b)``: the spread the samples' own
        sigmas allow.
    disagrees : bool
        The offset is significant (beyond three standard errors of the
        median, ``1.2533 spread / sqrt(n)``), larger than ``tolerance``
        times the spread the sigmas allow, and larger than the residuals'
        own spread: the calibration disagrees with the footage between
        these cameras by more than the tracks scatter (an offset within the
        scatter is the tracks' error, which ``calibrate_sigma`` answers).
    """

    a: int
    b: int
    n: int
    offset_px: float
    spread_px: float
    expected_px: float
    disagrees: bool

    def summary(self, names) -> dict:
        """The entry of ``track_summary.json``'s ``camera_agreement`` list."""
        r = (lambda v: None if not math.isfinite(v) else round(float(v), 4))
        return {"cameras": [names[self.a], names[self.b]], "pairs": self.n, "offset_px": r(self.offset_px),
                "spread_px": r(self.spread_px), "expected_px": r(self.expected_px), "disagrees": self.disagrees}


def _residuals(xy, st, cameras, a: int, b: int):
    """(T, K) signed epipolar residuals of camera b against a where both vouch for a landmark (NaN elsewhere)."""
    both = vouched(st[a]) & vouched(st[b]) & np.isfinite(xy[a]).all(-1) & np.isfinite(xy[b]).all(-1)
    d = np.full(both.shape, np.nan)
    if both.any():
        d[both] = symmetric_epipolar_distances(xy[a][both], xy[b][both], cameras[a], cameras[b])
    return d


def camera_agreement(xy_px, status, sigma_px, cameras, *, tolerance: float = 3.0) -> tuple[PairAgreement, ...]:
    """Every camera pair's agreement over a trial (see the module docstring).

    Parameters
    ----------
    xy_px : (C, T, K, 2) float, px
    status : (C, T, K) int
        ``calib.Status`` codes; only vouched-for samples take part.
    sigma_px : (C, T, K) float, px
    cameras : sequence of calib.Camera, length C
    tolerance : float
        How many times the spread the sigmas allow an offset must exceed to
        count as a disagreement (beside being significant).

    Returns
    -------
    tuple of PairAgreement
        One per pair ``a < b``, in order.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1000, 800), focal_px=2000.0)
    ...         for n, p in (("A", (20, 0, 2)), ("B", (0, 20, 2)))]
    >>> X = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 3, 3)) + [0, 0, 1]  # (T, K, 3)
    >>> xy = np.stack([project(X, c) for c in cams]); xy[1, ..., 1] += 6.0  # camera B 6 px off
    >>> st, sig = np.full((2, 50, 3), 3), np.full((2, 50, 3), 0.1)
    >>> (p,) = camera_agreement(xy, st, sig, cams)
    >>> p.n, round(abs(p.offset_px)) > 4, p.disagrees
    (150, True, True)
    """
    xy, st = check_tracks(xy_px, status, cameras)
    sig = np.broadcast_to(np.asarray(sigma_px, dtype=float), st.shape)
    out = []
    for a, b in itertools.combinations(range(len(cameras)), 2):
        d = _residuals(xy, st, cameras, a, b)
        ok = np.isfinite(d)
        n = int(ok.sum())
        if n == 0:
            out.append(PairAgreement(a, b, 0, math.nan, math.nan, math.nan, False))
            continue
        res = PairResiduals((a, b), d[ok])  # the median and the robust spread, as the calibration reports them
        med, spread = res.median_px, res.spread_px
        expected = float(np.nanmedian(np.hypot(sig[a], sig[b])[ok]))
        significant = abs(med) > 3.0 * 1.2533 * spread / math.sqrt(n)
        out.append(PairAgreement(a, b, n, med, spread, expected,
                                 bool(n >= 10 and significant and abs(med) > max(tolerance * expected, spread, 1e-9))))
    return tuple(out)


def sigma_factors(xy_px, status, sigma_px, cameras, *, min_pairs: int = 20) -> np.ndarray:
    """(K,) factors that make each landmark's sigma explain its epipolar residuals (module docstring).

    The residuals of every camera pair, less the pair's median offset,
    divided by ``hypot(sigma_a, sigma_b)``: a landmark's factor is their
    robust standard deviation. Where a landmark has fewer than
    ``min_pairs`` residuals, it takes the factor of all landmarks pooled;
    where no camera pair shares a sample at all, 1.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1000, 800), focal_px=2000.0)
    ...         for n, p in (("A", (20, 0, 2)), ("B", (0, 20, 2)))]
    >>> rng = np.random.default_rng(1)
    >>> X = rng.uniform(-0.5, 0.5, (400, 2, 3)) + [0, 0, 1]
    >>> xy = np.stack([project(X, c) for c in cams]) + rng.normal(0, 1.0, (2, 400, 2, 2))  # 1 px per axis
    >>> f = sigma_factors(xy, np.full((2, 400, 2), 3), np.full((2, 400, 2), 0.1), cams)  # claimed 0.1 px
    >>> bool(np.all(np.abs(f - 10.0) < 1.5))  # the claim is ten times too small (400 residuals each: ~5 % error)
    True
    """
    xy, st = check_tracks(xy_px, status, cameras)
    sig = np.broadcast_to(np.asarray(sigma_px, dtype=float), st.shape)
    C, T, K = st.shape
    z_all, z_by_k = [], [[] for _ in range(K)]
    for a, b in itertools.combinations(range(C), 2):
        d = _residuals(xy, st, cameras, a, b)
        ok = np.isfinite(d)
        if not ok.any():
            continue
        expect = np.hypot(sig[a], sig[b])
        good = ok & np.isfinite(expect) & (expect > 0)
        z = np.where(good, (d - np.median(d[ok])) / np.where(good, expect, 1.0), np.nan)
        for k in range(K):
            zk = z[:, k][np.isfinite(z[:, k])]
            z_by_k[k].extend(zk.tolist())
            z_all.extend(zk.tolist())
    if not z_all:
        return np.ones(K)
    pooled = _MAD_SD * float(np.median(np.abs(np.asarray(z_all))))
    out = np.full(K, pooled)
    for k in range(K):
        if len(z_by_k[k]) >= min_pairs:
            out[k] = _MAD_SD * float(np.median(np.abs(np.asarray(z_by_k[k]))))
    return np.where(out > 0, out, 1.0)


def sigma_floor(xy_px, status, sigma_px, cameras, *, min_pairs: int = 40) -> float:
    """The error every sample has beyond its ``sigma_px``, per axis, px: what the most confident residuals need.

    A tracker's sigma comes from the shape of its match; compression, grain
    and the template's own bias add an error of about the same size to
    every sample, which matters only where the sigma is small. Among the
    epipolar residuals (each pair's median offset removed) whose expected
    spread ``hypot(sigma_a, sigma_b)`` is in the lowest quarter of the
    trial's, the floor is the smallest ``f >= 0`` for which the residuals
    divided by ``sqrt(sigma_a**2 + sigma_b**2 + 2 f**2)`` have a robust
    standard deviation of at most 1 (by bisection, to 1e-4 px). 0 with fewer
    than ``min_pairs`` such residuals, or where they need none.

    Examples
    --------
    Two cameras 90 degrees apart, 2000 frames of one point; the tracker
    claims 0.01-0.3 px per sample, and every sample has 0.1 px more:

    >>> from calib import look_at_camera, project
    >>> rig = [look_at_camera(name, position_m=(20 * np.cos(a), 20 * np.sin(a), 2), target_m=(0, 0, 1),
    ...                       image_size=(1000, 800), focal_px=2000.0) for name, a in (("L", 0.0), ("R", np.pi / 2))]
    >>> rng = np.random.default_rng(2)
    >>> points = rng.uniform(-0.5, 0.5, (2000, 1, 3)) + [0, 0, 1]
    >>> claimed = rng.uniform(0.01, 0.3, (2, 2000, 1))
    >>> seen = np.stack([project(points, c) for c in rig])
    >>> seen = seen + rng.normal(0, 1, seen.shape) * np.hypot(claimed, 0.1)[..., None]
    >>> round(sigma_floor(seen, np.full((2, 2000, 1), 3), claimed, rig), 2)
    0.1
    """
    xy, st = check_tracks(xy_px, status, cameras)
    sig = np.broadcast_to(np.asarray(sigma_px, dtype=float), st.shape)
    res, exp = [], []
    for a, b in itertools.combinations(range(len(cameras)), 2):
        d = _residuals(xy, st, cameras, a, b)
        e = np.hypot(sig[a], sig[b])
        ok = np.isfinite(d) & np.isfinite(e)
        if ok.any():
            res.append(d[ok] - np.median(d[ok]))
            exp.append(e[ok])
    if not res:
        return 0.0
    d, e = np.concatenate(res), np.concatenate(exp)
    low = e <= np.quantile(e, 0.25)
    d, e = np.abs(d[low]), e[low]
    if d.size < min_pairs:
        return 0.0

    def spread(f: float) -> float:
        return _MAD_SD * float(np.median(d / np.sqrt(e * e + 2.0 * f * f)))

    if not spread(0.0) > 1.0:
        return 0.0
    lo, hi = 0.0, max(float(np.median(d)) * _MAD_SD, 1e-3)
    while spread(hi) > 1.0:
        hi *= 2.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spread(mid) > 1.0 else (lo, mid)
    return hi


def calibrate_sigma(xy_px, status, sigma_px, cameras, *, min_pairs: int = 20):
    """``(sigma_px, factors)``: the samples' sigma scaled up per landmark by :func:`sigma_factors` (a new array).

    ``factors`` are ``max(sigma_factors, 1)`` (the module docstring says
    why never below 1). Then :func:`sigma_floor` of the scaled sigmas is
    added in quadrature: what the factors, fitted to each landmark's
    residuals as a whole, leave unexplained where the sigmas are smallest
    (compression and grain: on the synthetic JPEG and grain looks, 89 and
    87 % of the per-axis errors within 2 sigma before, 92 and 94 % after).
    Only the tracker's own samples (``TRACKED``) change; the clicks keep
    theirs (a person's error is not the tracker's).
    """
    f = np.maximum(sigma_factors(xy_px, status, sigma_px, cameras, min_pairs=min_pairs), 1.0)
    sig = np.array(sigma_px, dtype=float, copy=True)
    tracked = np.asarray(status) == 3
    scaled = np.where(tracked, sig * f[None, None, :], sig)
    floor = sigma_floor(xy_px, status, scaled, cameras)
    if floor > 0:
        logger.info("sigma: %.4f px added in quadrature to every tracked sample (the trial's residuals need it)",
                    floor)
    return np.where(tracked, np.hypot(scaled, floor), sig), f
