"""The stages after tracking: triangulation, gap filling, smoothing, derivatives, centre of mass.

:func:`reconstruct` is pure (arrays in, a :class:`Reconstruction` out);
:func:`write_reconstruction` writes ``out/points3d.csv`` and
``out/kinematics.csv`` from it. Every 3-D point carries its first-order
covariance from the tracker's ``sigma_px``, carried through gap filling,
smoothing, differentiation and the centre of mass (``docs/kinematics.md``).
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib import Status, combine_status
from kinematics import (
    BodyMap,
    BodyModel,
    body_com,
    check_segment_lengths,
    com_weights,
    fill_gaps,
    fill_gaps_covariance,
    joint_angle,
    map_body,
    path_components,
    release_parameters,
    smooth,
    smoothing_operators,
    state_covariance,
    triangulate_robust,
)

from .outputs import write_kinematics, write_points3d
from .settings import RunSettings, SmoothingSettings, run_body
from .trial import TrialSpec

__all__ = ["Reconstruction", "reconstruct", "reconstruction_summary", "write_reconstruction"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Reconstruction:
    """The 3-D results of a run (C cameras, T frames, K landmarks)."""

    time_s: np.ndarray  # (T,)
    raw_m: np.ndarray  # (T, K, 3) triangulated, or interpolated where status3d says so
    reproj_px: np.ndarray  # (T, K)
    ray_gap_m: np.ndarray  # (T, K)
    n_cameras: np.ndarray  # (T, K) views that saw the point
    status3d: np.ndarray  # (T, K) int8
    points_m: np.ndarray  # (T, K, 3) smoothed
    velocity_m_s: np.ndarray  # (T, K, 3)
    acceleration_m_s2: np.ndarray  # (T, K, 3)
    com_m: np.ndarray  # (T, 3)
    com_velocity_m_s: np.ndarray  # (T, 3)
    com_acceleration_m_s2: np.ndarray  # (T, 3)
    notes: tuple[str, ...]
    timings_s: dict
    raw_cov_m2: np.ndarray | None = None  # (T, K, 3, 3) of raw_m (filled samples too)
    state_cov: np.ndarray | None = None  # (T, K, 9, 9) float32 of (points_m, velocity, acceleration)
    com_state_cov: np.ndarray | None = None  # (T, 9, 9)
    n_used: np.ndarray | None = None  # (T, K) views kept after outlier rejection
    rejected: np.ndarray | None = None  # (C, T, K) views rejected as outliers
    chi2: np.ndarray | None = None  # (T, K)
    consistent: np.ndarray | None = None  # (T, K) chi-square test passed
    interpolated: np.ndarray | None = None  # (T, K) filled by gap filling
    smoother: str = ""
    smoother_params: dict | None = None
    segment_check: object = None  # kinematics.SegmentLengthCheck
    release: object = None  # kinematics.Release, or None
    body: BodyMap | None = None  # the body model in the trial's names: CoM, angles, rigid pairs, what is missing


def _sigma_px(sigma_px, shape, default: float) -> np.ndarray:
    if sigma_px is None:
        return np.full(shape, float(default))
    sig = np.asarray(sigma_px, dtype=float)
    if sig.shape != shape:
        raise ValueError(f"sigma_px: expected shape {shape} (C, T, K), got {sig.shape}")
    return np.where(np.isfinite(sig) & (sig > 0), sig, float(default))


def _sigma_scale(chi2, n_used) -> float:
    """A posteriori variance factor: ``sqrt(median(chi2 / median of chi2(2n - 3)))`` over the points."""
    from scipy import stats

    chi2 = np.asarray(chi2, dtype=float).ravel()
    dof = 2 * np.asarray(n_used).ravel() - 3
    ok = np.isfinite(chi2) & (dof >= 1)
    if ok.sum() < 20:
        return 1.0
    ratio = chi2[ok] / stats.chi2.ppf(0.5, dof[ok])
    return float(np.sqrt(max(np.median(ratio), 0.0)))


def _smoother_options(sm: SmoothingSettings) -> dict:
    if sm.method == "butterworth":
        return {"cutoff_hz": sm.cutoff_hz, "order": sm.filter_order}
    if sm.method == "auto":
        return {"order": sm.filter_order}
    if sm.method == "gram":
        return {"window": sm.gram_window, "polyorder": sm.gram_polyorder}
    return {"gamma": sm.gcv_gamma}


def _smooth_2d(tracks, sigma, fps, sm: SmoothingSettings, notes):
    """Smooth each camera's tracks; shrink each sample's sigma by its smoothing gain."""
    out = np.full_like(tracks, np.nan)
    sig = sigma.copy()
    opts = _smoother_options(sm)
    for c in range(tracks.shape[0]):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            s = smooth(tracks[c], fps=fps, method=sm.method, **opts)
        notes.extend(f"camera {c}: {w.message}" for w in caught)
        out[c] = s.position
        if sm.method in ("butterworth", "gram"):
            param = sm.cutoff_hz if sm.method == "butterworth" else None
            M = smoothing_operators(tracks.shape[1], fps=fps, method=sm.method, param=param,
                                    window=sm.gram_window, polyorder=sm.gram_polyorder)[0]
            gain = np.sqrt(np.nansum(M**2, axis=1))
            sig[c] = sig[c] * np.where(np.isfinite(gain) & (gain > 0), gain, 1.0)[:, None]
    return out, sig


#: Points triangulated at once: the robust triangulation's working arrays are about 1 kB per point.
_TRIANGULATE_CHUNK = 20_000


def _triangulate_in_chunks(points_px, cameras, *, sigma_px, **kw):
    """``triangulate_robust`` on ``(C, N, 2)`` points, ``_TRIANGULATE_CHUNK`` at a time (each point is independent)."""
    N = points_px.shape[1]
    if N <= _TRIANGULATE_CHUNK:
        return triangulate_robust(points_px, cameras, sigma_px=sigma_px, **kw)
    parts = [triangulate_robust(points_px[:, a:a + _TRIANGULATE_CHUNK], cameras,
                                sigma_px=sigma_px[:, a:a + _TRIANGULATE_CHUNK], **kw)
             for a in range(0, N, _TRIANGULATE_CHUNK)]
    per_view = {"residuals_px", "used", "rejected"}  # (C, N): the points on axis 1
    return type(parts[0])(**{name: np.concatenate([getattr(p, name) for p in parts], axis=1 if name in per_view else 0)
                             for name in parts[0].__dataclass_fields__})


def reconstruct(
    tracks_px, status2d, cameras, *, fps: float, landmarks, settings: RunSettings | None = None, sigma_px=None,
    body: BodyModel | None = None, start_s: float = 0.0,
) -> Reconstruction:
    """The stages after tracking: triangulate, fill gaps, smooth, differentiate, centre of mass.

    Parameters
    ----------
    tracks_px : (C, T, K, 2) float, px
        Distorted image points per camera, NaN where missing.
    status2d : (C, T, K) int8
        Their provenance (``calib.Status``).
    cameras : sequence of calib.Camera
        In the order of axis 0.
    fps : float, frames/s
    landmarks : sequence of str
        Names of the ``K`` landmarks.
    settings : RunSettings, optional
    sigma_px : (C, T, K) float, px, optional
        The tracker's per-sample sigma; NaN or missing values (and
        ``None``) take ``settings.reconstruction.default_sigma_px``.
    body : kinematics.BodyModel, optional
        The subject (``trial.toml``'s ``[body]``; default: de Leva with the
        model's names), with ``settings.body.model`` and ``settings.body.sex``
        applied where set. The centre of mass is computed only where its
        segment table finds all its landmarks (else it is NaN and a note
        says which are missing and how to map them); joint angles and the
        segment-length check use what the trial has.
    start_s : float, s
        The time of frame 0 (``time_s = start_s + frame / fps``): the trial's
        common times start at the first camera's ``time_offset_s``.

    Returns
    -------
    Reconstruction
    """
    settings = settings or RunSettings()
    tracks = np.asarray(tracks_px, dtype=float)
    if tracks.ndim != 4 or tracks.shape[-1] != 2 or tracks.shape[0] != len(cameras):
        raise ValueError(f"tracks_px: expected shape ({len(cameras)}, T, K, 2), got {tracks.shape}")
    C, T, K, _ = tracks.shape
    status2d = np.asarray(status2d)
    if status2d.shape != (C, T, K):
        raise ValueError(f"status2d: expected shape {(C, T, K)}, got {status2d.shape}")
    if len(landmarks) != K:
        raise ValueError(f"landmarks: expected {K} names (axis 2 of tracks_px), got {len(landmarks)}")
    bmap = map_body(run_body(body or BodyModel(), settings), landmarks)
    names = tuple(landmarks)
    rs, sm_s, release_lm = settings.reconstruction, settings.smoothing, settings.body.release_landmark
    if release_lm and release_lm not in names:
        raise ValueError(f"release_landmark: {release_lm!r} is not one of the trial's landmarks "
                         f"(expected one of {', '.join(names)})")
    sigma = _sigma_px(sigma_px, (C, T, K), rs.default_sigma_px)
    timings: dict[str, float] = {}
    notes: list[str] = []
    opts = _smoother_options(sm_s)

    if sm_s.space == "2d":
        t0 = time.perf_counter()
        tracks, sigma = _smooth_2d(tracks, sigma, fps, sm_s, notes)
        timings["smooth 2-D"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    robust = rs.triangulation == "robust"

    def tri_with(sig, reject=robust):
        return _triangulate_in_chunks(tracks.reshape(C, T * K, 2), cameras, sigma_px=sig.reshape(C, T * K),
                                      alpha=rs.outlier_alpha, reject_outliers=reject, refine=robust)

    tri = tri_with(sigma, reject=False)  # every view kept: an unbiased look at the residuals
    scale = _sigma_scale(tri.chi2, tri.n_used) if rs.check_sigma else 1.0
    if robust and scale <= 1.5:
        tri = tri_with(sigma)
    if scale > 1.5:
        notes.append(f"triangulation: the reprojection residuals are {scale:.2f}x the pixel sigmas given; "
                     f"sigma_px was scaled by {scale:.2f} (a posteriori variance factor) and the points re-triangulated")
        sigma = sigma * scale
        tri = tri_with(sigma)
    raw = np.array(tri.points_m.reshape(T, K, 3))
    cov = np.array(tri.cov_m2.reshape(T, K, 3, 3))
    used = tri.used.reshape(C, T, K)
    rejected = tri.rejected.reshape(C, T, K)
    status3d = combine_status(np.where(used, status2d, np.int8(Status.MISSING)).astype(np.int8), axis=0)
    inconsistent = np.isfinite(tri.chi2.reshape(T, K)) & ~tri.consistent.reshape(T, K)
    if rs.drop_inconsistent and robust and inconsistent.any():
        raw[inconsistent] = np.nan
        cov[inconsistent] = np.nan
        notes.append(f"triangulation: {int(inconsistent.sum())} point(s) failed the chi-square test with no view left to "
                     "reject (two views that disagree) and were dropped (gap filling may bridge them)")
    status3d = np.where(np.isfinite(raw).all(axis=-1), status3d, np.int8(Status.MISSING)).astype(np.int8)
    if rejected.any():
        notes.append(f"triangulation: {int(rejected.sum())} view(s) rejected as outliers (chi-square, alpha={rs.outlier_alpha:g})")
    timings["triangulate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    max_gap = rs.max_gap_frames(fps)
    filled, was_filled = fill_gaps(raw, max_gap=max_gap)
    cov = fill_gaps_covariance(raw, cov, max_gap=max_gap)
    status3d = np.where(was_filled, np.int8(Status.INTERPOLATED), status3d).astype(np.int8)
    timings["fill gaps"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        if sm_s.space == "3d":
            sm = smooth(filled, fps=fps, method=sm_s.method, **opts)
        else:  # already smoothed in 2-D: differentiate only (a Gram fit of degree 3 over 5 frames)
            sm = smooth(filled, fps=fps, method="gram", window=5, polyorder=3)
    for w in caught:
        logger.warning("%s", w.message)
        notes.append(str(w.message))
    timings["smooth and differentiate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if sm_s.space == "3d":
        scov = state_covariance(cov, fps=fps, method=sm_s.method, column_params=sm.params.get("column_params"),
                                window=sm_s.gram_window, polyorder=sm_s.gram_polyorder, dtype=np.float32)
    else:
        scov = state_covariance(cov, fps=fps, method="gram", window=5, polyorder=3, dtype=np.float32)
    timings["uncertainty"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    notes.extend(bmap.notes)
    if bmap.table is not None:
        com = body_com(sm.position, names, bmap.table)
        com_v = body_com(sm.velocity, names, bmap.table)
        com_a = body_com(sm.acceleration, names, bmap.table)
        w = com_weights(names, bmap.table)
        com_cov = np.zeros((T, 9, 9))
        for k in np.flatnonzero(w > 0):  # one landmark at a time: scov[:, w > 0] would copy most of it
            com_cov += w[k] ** 2 * scov[:, k]
    else:  # no segment table for this trial: no centre of mass (the note above says why)
        com = com_v = com_a = np.full((T, 3), np.nan)
        com_cov = np.full((T, 9, 9), np.nan)
    check = check_segment_lengths(filled, names, segments=[(n, names[a], names[b]) for n, a, b, _ in bmap.rigid_pairs],
                                  cov_m2=cov)
    release = None
    if release_lm:
        k = names.index(release_lm)
        if np.isfinite(sm.velocity[:, k]).any():
            release = release_parameters(sm.position[:, k], sm.velocity[:, k], state_cov=scov[:, k, :6, :6])
    timings["centre of mass"] = time.perf_counter() - t0

    return Reconstruction(
        time_s=start_s + np.arange(T) / fps,
        raw_m=filled,
        reproj_px=tri.reproj_px.reshape(T, K),
        ray_gap_m=tri.ray_gap_m.reshape(T, K),
        n_cameras=tri.n_cameras.reshape(T, K),
        status3d=status3d,
        points_m=np.array(sm.position),
        velocity_m_s=np.array(sm.velocity),
        acceleration_m_s2=np.array(sm.acceleration),
        com_m=com,
        com_velocity_m_s=com_v,
        com_acceleration_m_s2=com_a,
        notes=tuple(notes),
        timings_s=timings,
        raw_cov_m2=cov,
        state_cov=scov,
        com_state_cov=com_cov,
        n_used=tri.n_used.reshape(T, K),
        rejected=rejected,
        chi2=tri.chi2.reshape(T, K),
        consistent=tri.consistent.reshape(T, K),
        interpolated=was_filled,
        smoother=sm.method,
        smoother_params={k_: v for k_, v in sm.params.items() if k_ in ("cutoff_hz", "order", "window", "polyorder", "gamma")},
        segment_check=check,
        release=release,
        body=bmap,
    )


def _sigma(cov, sl) -> np.ndarray:
    """sqrt(trace) of a diagonal block of (..., n, n) covariances."""
    return np.sqrt(np.trace(cov[..., sl, sl], axis1=-2, axis2=-1))


def write_reconstruction(out, spec: TrialSpec, recon: Reconstruction) -> list[Path]:
    """Write ``points3d.csv`` and ``kinematics.csv`` into the folder ``out``."""
    out = Path(out)
    T, K = recon.status3d.shape
    nan = np.full((T, K), np.nan)
    extra = {}
    if recon.raw_cov_m2 is not None:
        c = recon.raw_cov_m2
        extra.update({
            "sigma_m": np.sqrt(np.trace(c, axis1=-2, axis2=-1)),
            "cov_xx_m2": c[..., 0, 0], "cov_yy_m2": c[..., 1, 1], "cov_zz_m2": c[..., 2, 2],
            "cov_xy_m2": c[..., 0, 1], "cov_xz_m2": c[..., 0, 2], "cov_yz_m2": c[..., 1, 2],
        })
    if recon.state_cov is not None:
        s = recon.state_cov
        extra.update({
            "sigma_s_m": _sigma(s, slice(0, 3)), "sigma_v_m_s": _sigma(s, slice(3, 6)),
            "sigma_a_m_s2": _sigma(s, slice(6, 9)),
        })
    if recon.n_used is not None:
        extra["n_used"] = recon.n_used.astype(float)
        extra["chi2"] = recon.chi2
        extra["consistent"] = np.where(np.isfinite(recon.chi2), recon.consistent.astype(float), nan)
    paths = [
        write_points3d(
            out / "points3d.csv", spec, time_s=recon.time_s, raw_m=recon.raw_m,
            ray_gap_m=recon.ray_gap_m, reproj_px=recon.reproj_px, n_cameras=recon.n_cameras,
            status=recon.status3d, smooth_m=recon.points_m, velocity_m_s=recon.velocity_m_s,
            acceleration_m_s2=recon.acceleration_m_s2, extra=extra,
        ),
    ]
    v, a = recon.com_velocity_m_s, recon.com_acceleration_m_s2
    columns = {
        "com_x_m": recon.com_m[:, 0], "com_y_m": recon.com_m[:, 1], "com_z_m": recon.com_m[:, 2],
        "com_vx_m_s": v[:, 0], "com_vy_m_s": v[:, 1], "com_vz_m_s": v[:, 2],
        "com_speed_m_s": np.linalg.norm(v, axis=1),
        "com_ax_m_s2": a[:, 0], "com_ay_m_s2": a[:, 1], "com_az_m_s2": a[:, 2],
    }
    if recon.com_state_cov is not None:
        cc = recon.com_state_cov
        with np.errstate(invalid="ignore", divide="ignore"):
            pc = path_components(v, a, cov_va=cc[:, 3:, 3:])
        columns.update({
            "com_sigma_m": _sigma(cc, slice(0, 3)), "com_sigma_v_m_s": _sigma(cc, slice(3, 6)),
            "com_sigma_a_m_s2": _sigma(cc, slice(6, 9)),
            "com_sigma_speed_m_s": pc.sigma_speed_m_s,
            "com_at_m_s2": pc.tangential_m_s2, "com_sigma_at_m_s2": pc.sigma_tangential_m_s2,
            "com_an_m_s2": pc.normal_m_s2, "com_sigma_an_m_s2": pc.sigma_normal_m_s2,
            "com_radius_m": pc.radius_m,
        })
    for name, ia, ib, ic in (recon.body.joint_angles if recon.body is not None else ()):
        covs = {} if recon.state_cov is None else {
            "cov_a": recon.state_cov[:, ia, :3, :3], "cov_b": recon.state_cov[:, ib, :3, :3],
            "cov_c": recon.state_cov[:, ic, :3, :3]}
        with np.errstate(invalid="ignore"):
            ang, sig = joint_angle(recon.points_m[:, ia], recon.points_m[:, ib], recon.points_m[:, ic], **covs)
        columns[name] = ang
        columns[name.replace("_deg", "_sigma_deg")] = sig
    paths.append(write_kinematics(out / "kinematics.csv", time_s=recon.time_s, columns=columns))
    return paths


def reconstruction_summary(recon: Reconstruction) -> dict:
    """The entries ``summary.json`` takes from the reconstruction."""
    summary = {
        "status_counts_3d": {st.label: int((recon.status3d == st).sum()) for st in Status},
        "notes": list(recon.notes),
    }
    if recon.smoother:
        summary["smoother"] = {"method": recon.smoother, **(recon.smoother_params or {})}
    if recon.rejected is not None:
        summary["outlier_views_rejected"] = int(recon.rejected.sum())
        summary["inconsistent_points"] = int((np.isfinite(recon.chi2) & ~recon.consistent).sum())
    chk = recon.segment_check
    if chk is not None:
        summary["segment_lengths"] = {
            name: {
                "landmarks": list(chk.ends[j]),
                "median_m": None if not np.isfinite(chk.reference_m[j]) else round(float(chk.reference_m[j]), 5),
                "robust_sd_m": None if not np.isfinite(chk.spread_m[j]) else round(float(chk.spread_m[j]), 5),
                "flagged_frames": np.flatnonzero(chk.flagged[:, j]).tolist(),
            }
            for j, name in enumerate(chk.names)
        }
    if recon.body is not None:
        summary["body"] = recon.body.summary()
    if recon.release is not None:
        r = recon.release
        summary["release"] = {k: (round(v, 6) if isinstance(v, float) else v) for k, v in r.__dict__.items()}
    return summary
