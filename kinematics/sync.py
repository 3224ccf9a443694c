"""Camera time offsets from the tracked landmarks: when each camera's frame 0 was exposed.

Cameras started by hand, or genlocked to nothing, do not expose their frames
at the same instants: frame ``k`` of camera ``c`` was exposed at ``k / fps_c
+ offset_c``. Where a landmark moves, two cameras' viewing rays of it meet
only when they are taken at the same instant, so the offset is the one that
makes the rays meet best over the trial.

**One pair of cameras** ``(i, j)``, ``delta = offset_j - offset_i``: at each
frame ``k`` of camera ``i`` (time ``k / fps_i``) camera ``j``'s track is
resampled at ``u = (k / fps_i - delta) fps_j`` (:func:`kinematics.resample`,
cubic), and every landmark seen by both gives the *signed* distance between
the two viewing rays (:func:`calib.ray_gap`). The search:

1. *Coarse*, over whole frames of camera ``j`` within ``max_offset_s``: the
   median absolute gap of each shift (at least ``min_samples`` landmark-frames
   seen by both); the smallest wins. A camera started by hand may be many
   frames off.
2. *Fine*, within a frame of the coarse minimum: from the best of a grid
   of tenths of a frame, iteratively reweighted Gauss-Newton on ``delta`` (Tukey weights on the gaps, the derivative of
   each gap by central differences), to a millionth of a frame.
3. *Uncertainty*: the sandwich ``V / H^2`` of that fit, ``H = sum w g'^2``
   and ``V`` the squares of ``sum w g g'`` summed over blocks of ``block_s``
   of one landmark (errors correlated over a few frames count as they are).

**Several cameras**: every pair with enough landmark-frames in common gives
``delta_ij +- sigma_ij``; the offsets are their weighted least-squares
solution with ``offset_0 = 0`` (the first camera is the clock), with its
covariance.

Examples
--------
>>> from calib import look_at_camera, project
>>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(800, 600), focal_px=2000.0)
...         for n, p in (("A", (20, 0, 1.5)), ("B", (0, 20, 1.5)))]
>>> t = np.arange(60) / 50.0
>>> def path(t):  # two landmarks circling at different heights
...     return np.stack([np.stack([np.cos(3 * t + a), np.sin(3 * t + a), 1 + 0.3 * a + 0 * t], -1) for a in (0, 1)], 1)
>>> tracks = [project(path(t), cams[0]), project(path(t + 0.006), cams[1])]   # B's frames 6 ms late
>>> r = estimate_time_offsets(tracks, cams, fps=50.0)
>>> round(float(r.offsets_s[1]) * 1000, 3)
6.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib import check_camera, ray_bundle, ray_gap

from .resample import resample

__all__ = ["PairOffset", "SyncSettings", "TimeOffsets", "estimate_time_offsets"]


@dataclass(frozen=True)
class SyncSettings:
    """The time-offset search of ``kinodigit sync`` (:func:`estimate_time_offsets`): the ``sync`` section.

    Attributes
    ----------
    max_offset_s : float, s
        The coarse search covers offsets up to this far either way (0.25 s
        is 25 frames at 100 frames/s).
    min_samples : int
        Landmark-frames two cameras must both see at an offset for it to be
        scored (and for the pair to count).
    block_s : float, s
        The fit's residuals are summed over blocks of this length of one
        landmark for its uncertainty.
    significance_sigma : float
        ``kinodigit sync`` writes an offset within this many of its standard
        deviations of zero as 0 (not measurably out of step: resampling
        would only cost the samples at the ends of runs).
    """

    max_offset_s: float = 0.25
    min_samples: int = 30
    block_s: float = 0.1
    significance_sigma: float = 3.0

    def __post_init__(self):
        for name in ("max_offset_s", "block_s", "significance_sigma"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name}: expected a positive number{' of seconds' if name.endswith('_s') else ''}, "
                                 f"got {v!r}")
        if isinstance(self.min_samples, bool) or not isinstance(self.min_samples, int) or self.min_samples < 3:
            raise ValueError(f"min_samples: expected a whole number >= 3, got {self.min_samples!r}")


@dataclass(frozen=True)
class PairOffset:
    """The offset of camera ``j`` relative to camera ``i`` (``offset_j - offset_i``).

    Attributes
    ----------
    i, j : int
    offset_s, sigma_s : float, s
    n_samples : int
        Landmark-frames both cameras saw at the fitted offset.
    rms_gap_m : float, m
        RMS ray gap of those at the fitted offset (the inliers).
    coarse : tuple of (float, float)
        ``(offset_s, median |gap| m)`` of every whole-frame shift scored.
    """

    i: int
    j: int
    offset_s: float
    sigma_s: float
    n_samples: int
    rms_gap_m: float
    coarse: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class TimeOffsets:
    """Each camera's time offset relative to the first (module docstring).

    Attributes
    ----------
    offsets_s : (C,) float, s
        0 for the first camera; NaN for a camera no pair ties to it.
    sigma_s : (C,) float, s
    pairs : tuple of PairOffset
    notes : tuple of str
    """

    offsets_s: np.ndarray
    sigma_s: np.ndarray
    pairs: tuple[PairOffset, ...]
    notes: tuple[str, ...] = ()


def _tukey(u):
    return np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)


class _Pair:
    """Normalised signed ray gaps between camera ``i``'s samples and camera ``j``'s resampled at an offset.

    A gap is divided by its noise's standard deviation for one pixel of
    noise per sample: ``sqrt(r_i^2 + sum_n w_n^2 r_j^2)``, ``r_c`` a pixel's
    width in metres at the point where the rays pass closest (distance over
    focal length) and ``w_n`` the resampling weights. Interpolated samples
    are less noisy than samples (at half a frame ``sum w^2 = 0.64``): raw
    gaps would pull the offset towards half frames.
    """

    def __init__(self, track_i, track_j, cam_i, cam_j, fps_i, fps_j):
        self.track_j = track_j
        self.ones_j = np.ones(track_j.shape[:2])
        self.cam_j = cam_j
        self.fps_i, self.fps_j = fps_i, fps_j
        self.f_i = math.sqrt(cam_i.fx_px * cam_i.fy_px)
        self.f_j = math.sqrt(cam_j.fx_px * cam_j.fy_px)
        self.t = np.arange(track_i.shape[0]) / fps_i
        o, d = ray_bundle(track_i[None], [cam_i])
        self.o_i, self.d_i = o[0], d[0]  # (3,), (T_i, K, 3)
        self.seen_i = np.isfinite(track_i).all(axis=-1)

    def gaps(self, delta_s: float, *, raw: bool = False) -> np.ndarray:
        """(T_i, K) normalised signed gaps (``raw``: in metres); NaN where either camera has no sample."""
        r = resample(self.track_j, (self.t - delta_s) * self.fps_j, sigma=self.ones_j)
        q = r.values
        o, d = ray_bundle(q[None], [self.cam_j])
        o_j, d_j = o[0], d[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            g = ray_gap(self.o_i, self.d_i, o_j, d_j, signed=True)
            if not raw:
                # distances along each ray to where they pass closest (unit directions)
                w = o_j - self.o_i
                c = np.sum(self.d_i * d_j, axis=-1)
                wi, wj = np.sum(w * self.d_i, axis=-1), np.sum(w * d_j, axis=-1)
                den = 1.0 - c**2
                s_i = np.abs((wi - c * wj) / den)
                s_j = np.abs((c * wi - wj) / den)
                g = g / np.sqrt((s_i / self.f_i) ** 2 + r.sigma**2 * (s_j / self.f_j) ** 2)
        return np.where(self.seen_i & np.isfinite(q).all(axis=-1), g, np.nan)


def _derivative(pair: _Pair, delta: float, g: np.ndarray, h: float) -> np.ndarray:
    """d gap / d delta: central differences, one-sided where a side has no sample (a run's end)."""
    up, down = pair.gaps(delta + h), pair.gaps(delta - h)
    central = (up - down) / (2 * h)
    return np.where(np.isfinite(central), central, np.where(np.isfinite(up), (up - g) / h, (g - down) / h))


def _pair_offset(pair: _Pair, i: int, j: int, s: SyncSettings) -> PairOffset | None:
    """Coarse whole-frame search, then the robust sub-frame fit (module docstring)."""
    n_max = int(math.floor(s.max_offset_s * pair.fps_j + 1e-9))
    coarse = []
    for n in range(-n_max, n_max + 1):
        g = pair.gaps(n / pair.fps_j)
        ok = np.isfinite(g)
        if ok.sum() >= s.min_samples:
            coarse.append((n / pair.fps_j, float(np.median(np.abs(g[ok])))))
    if not coarse:
        return None
    delta = min(coarse, key=lambda c: c[1])[0]
    frame = 1.0 / pair.fps_j
    lo, hi = delta - frame, delta + frame
    # the fit starts from the best of a grid of tenths of a frame between whole frames: at a whole frame the
    # samples themselves are used, off it only runs of two or more
    fine = []
    for x in delta + frame * np.linspace(-0.95, 0.95, 20):
        g = pair.gaps(float(x))
        ok = np.isfinite(g)
        if ok.sum() >= s.min_samples:
            fine.append((float(x), float(np.median(np.abs(g[ok])))))
    if fine and min(fine, key=lambda c: c[1])[1] < min(coarse, key=lambda c: c[1])[1]:
        delta = min(fine, key=lambda c: c[1])[0]
    h = 0.01 * frame
    g = pair.gaps(delta)
    scale = 1.4826 * float(np.nanmedian(np.abs(g)))
    for _ in range(30):
        g = pair.gaps(delta)
        dg = _derivative(pair, delta, g, h)
        ok = np.isfinite(g) & np.isfinite(dg)
        if ok.sum() < s.min_samples:
            return None
        scale = max(1.4826 * float(np.median(np.abs(g[ok]))), 1e-9)
        w = np.where(ok, _tukey(np.where(ok, g, 0.0) / (4.685 * scale)), 0.0)
        H = float(np.sum(w * np.where(ok, dg, 0.0) ** 2))
        if H <= 0:
            return None
        step = -float(np.sum(w * np.where(ok, g * dg, 0.0))) / H
        step = float(np.clip(step, -0.5 * frame, 0.5 * frame))
        new = float(np.clip(delta + step, lo, hi))
        done = abs(new - delta) < 1e-6 * frame
        delta = new
        if done:
            break
    g = pair.gaps(delta)
    dg = _derivative(pair, delta, g, h)
    ok = np.isfinite(g) & np.isfinite(dg)
    w = np.where(ok, _tukey(np.where(ok, g, 0.0) / (4.685 * scale)), 0.0)
    score = np.where(ok, w * g * dg, 0.0)  # (T_i, K)
    H = float(np.sum(w * np.where(ok, dg, 0.0) ** 2))
    block = max(1, int(round(s.block_s * pair.fps_i)))
    T = score.shape[0]
    sums = np.add.reduceat(score, np.arange(0, T, block), axis=0)  # (blocks, K): one landmark per column
    V = float(np.sum(sums**2))
    inl = w > 0
    g = pair.gaps(delta, raw=True)
    return PairOffset(i=i, j=j, offset_s=float(delta), sigma_s=float(math.sqrt(V) / H) if H > 0 else math.inf,
                      n_samples=int(ok.sum()), rms_gap_m=float(np.sqrt(np.mean(g[inl] ** 2))) if inl.any() else math.nan,
                      coarse=tuple(coarse))


def estimate_time_offsets(tracks_px, cameras, *, fps, settings: SyncSettings | None = None) -> TimeOffsets:
    """Each camera's time offset from its tracked landmarks (module docstring).

    Parameters
    ----------
    tracks_px : sequence of (T_c, K, 2) float, px
        Each camera's vouched-for samples (distorted pixels, NaN elsewhere),
        landmarks in the same order in every camera; frame counts may differ.
    cameras : sequence of calib.Camera
        In the same order; the first is the clock (offset 0).
    fps : float or sequence of float, frames/s
        The frame rate, or each camera's.
    settings : SyncSettings, optional

    Returns
    -------
    TimeOffsets

    Raises
    ------
    ValueError
        Fewer than two cameras, tracks of the wrong shape or different
        numbers of landmarks, or a frame rate that is not positive.
    """
    s = SyncSettings() if settings is None else settings
    if not isinstance(s, SyncSettings):
        raise TypeError(f"settings: expected a SyncSettings, got {type(s).__name__}")
    cams = [check_camera(c, "cameras") for c in cameras]
    C = len(cams)
    if C < 2:
        raise ValueError(f"cameras: expected two or more cameras, got {C}")
    if len(tracks_px) != C:
        raise ValueError(f"tracks_px: expected one track array per camera ({C}), got {len(tracks_px)}")
    tracks = [np.asarray(t, dtype=float) for t in tracks_px]
    for c, t in enumerate(tracks):
        if t.ndim != 3 or t.shape[-1] != 2 or t.shape[2 - 1] != tracks[0].shape[1]:
            raise ValueError(f"tracks_px[{c}]: expected shape (T, {tracks[0].shape[1]}, 2), got {t.shape}")
    rates = [fps] * C if np.ndim(fps) == 0 else list(fps)
    if len(rates) != C:
        raise ValueError(f"fps: expected one frame rate or one per camera ({C}), got {len(rates)}")
    for c, f in enumerate(rates):
        if isinstance(f, bool) or not isinstance(f, int | float | np.floating | np.integer) or not math.isfinite(f) \
                or f <= 0:
            raise ValueError(f"fps: camera {c}: expected a positive number of frames per second, got {f!r}")
    rates = [float(f) for f in rates]
    pairs, notes = [], []
    for i in range(C):
        for j in range(i + 1, C):
            p = _pair_offset(_Pair(tracks[i], tracks[j], cams[i], cams[j], rates[i], rates[j]), i, j, s)
            if p is None:
                notes.append(f"cameras {cams[i].name} and {cams[j].name}: fewer than {s.min_samples} landmark-frames "
                             "seen by both at any offset; the pair does not count")
            elif not math.isfinite(p.sigma_s) or p.sigma_s <= 0:
                notes.append(f"cameras {cams[i].name} and {cams[j].name}: the landmarks do not move enough to time them")
            else:
                pairs.append(p)
    # weighted least squares over the pairs: offset_j - offset_i = delta_ij, offset_0 = 0
    offsets = np.full(C, np.nan)
    sigma = np.full(C, np.nan)
    offsets[0], sigma[0] = 0.0, 0.0
    tied = {0}
    changed = True
    while changed:  # the cameras connected to the first through pairs
        changed = False
        for p in pairs:
            if (p.i in tied) != (p.j in tied):
                tied |= {p.i, p.j}
                changed = True
    unknown = sorted(tied - {0})
    if unknown:
        col = {c: n for n, c in enumerate(unknown)}
        use = [p for p in pairs if p.i in tied and p.j in tied]
        A = np.zeros((len(use), len(unknown)))
        b = np.zeros(len(use))
        wts = np.zeros(len(use))
        for r, p in enumerate(use):
            if p.j in col:
                A[r, col[p.j]] = 1.0
            if p.i in col:
                A[r, col[p.i]] = -1.0
            b[r] = p.offset_s
            wts[r] = 1.0 / p.sigma_s**2
        N = A.T @ (A * wts[:, None])
        cov = np.linalg.inv(N)
        sol = cov @ (A.T @ (wts * b))
        for c, n in col.items():
            offsets[c], sigma[c] = sol[n], math.sqrt(cov[n, n])
    for c in range(1, C):
        if c not in tied:
            notes.append(f"camera {cams[c].name}: no pair of cameras ties it to camera {cams[0].name}; offset unknown")
    return TimeOffsets(offsets_s=offsets, sigma_s=sigma, pairs=tuple(pairs), notes=tuple(notes))
