"""The stages after tracking: triangulation, gap filling, smoothing, derivatives, centre of mass.

:func:`reconstruct` is pure (arrays in, a :class:`Reconstruction` out);
:func:`write_reconstruction` writes ``out/points3d.csv`` and
``out/kinematics.csv`` from it.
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
    body_com,
    butterworth,
    central_difference,
    fill_gaps,
    load_segment_table,
    triangulate,
)

from .outputs import write_kinematics, write_points3d
from .settings import RunSettings
from .trial import TrialSpec

__all__ = ["Reconstruction", "reconstruct", "reconstruction_summary", "write_reconstruction"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Reconstruction:
    """The 3-D results of a run (T frames, K landmarks)."""

    time_s: np.ndarray  # (T,)
    raw_m: np.ndarray  # (T, K, 3) triangulated, or interpolated where status3d says so
    reproj_px: np.ndarray  # (T, K)
    ray_gap_m: np.ndarray  # (T, K)
    n_cameras: np.ndarray  # (T, K)
    status3d: np.ndarray  # (T, K) int8
    points_m: np.ndarray  # (T, K, 3) smoothed
    velocity_m_s: np.ndarray  # (T, K, 3)
    acceleration_m_s2: np.ndarray  # (T, K, 3)
    com_m: np.ndarray  # (T, 3)
    com_velocity_m_s: np.ndarray  # (T, 3)
    com_acceleration_m_s2: np.ndarray  # (T, 3)
    notes: tuple[str, ...]
    timings_s: dict


def reconstruct(tracks_px, status2d, cameras, *, fps: float, landmarks, settings: RunSettings | None = None) -> Reconstruction:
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
        Names of the ``K`` landmarks (the segment table refers to them).
    settings : RunSettings, optional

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
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    tri = triangulate(tracks.reshape(C, T * K, 2), cameras)
    raw = tri.points_m.reshape(T, K, 3)
    seen = np.isfinite(tracks).all(axis=-1)
    status3d = combine_status(np.where(seen, status2d, np.int8(Status.MISSING)).astype(np.int8), axis=0)
    status3d = np.where(np.isfinite(raw).all(axis=-1), status3d, np.int8(Status.MISSING)).astype(np.int8)
    timings["triangulate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    filled, was_filled = fill_gaps(raw, max_gap=settings.max_gap)
    status3d = np.where(was_filled, np.int8(Status.INTERPOLATED), status3d).astype(np.int8)
    timings["fill gaps"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        smooth = butterworth(filled, fps=fps, cutoff_hz=settings.cutoff_hz, order=settings.filter_order)
    for w in caught:
        logger.warning("%s", w.message)
        notes.append(str(w.message))
    vel = central_difference(smooth, fps=fps, order=1)
    acc = central_difference(smooth, fps=fps, order=2)
    timings["smooth and differentiate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    table = load_segment_table(sex=settings.sex)
    com = body_com(smooth, tuple(landmarks), table)
    com_v = body_com(vel, tuple(landmarks), table)
    com_a = body_com(acc, tuple(landmarks), table)
    timings["centre of mass"] = time.perf_counter() - t0

    return Reconstruction(
        time_s=np.arange(T) / fps,
        raw_m=filled,
        reproj_px=tri.reproj_px.reshape(T, K),
        ray_gap_m=tri.ray_gap_m.reshape(T, K),
        n_cameras=tri.n_cameras.reshape(T, K),
        status3d=status3d,
        points_m=smooth,
        velocity_m_s=vel,
        acceleration_m_s2=acc,
        com_m=com,
        com_velocity_m_s=com_v,
        com_acceleration_m_s2=com_a,
        notes=tuple(notes),
        timings_s=timings,
    )


def write_reconstruction(out, spec: TrialSpec, recon: Reconstruction) -> list[Path]:
    """Write ``points3d.csv`` and ``kinematics.csv`` into the folder ``out``."""
    out = Path(out)
    paths = [
        write_points3d(
            out / "points3d.csv", spec, time_s=recon.time_s, raw_m=recon.raw_m,
            ray_gap_m=recon.ray_gap_m, reproj_px=recon.reproj_px, n_cameras=recon.n_cameras,
            status=recon.status3d, smooth_m=recon.points_m, velocity_m_s=recon.velocity_m_s,
            acceleration_m_s2=recon.acceleration_m_s2,
        ),
    ]
    v, a = recon.com_velocity_m_s, recon.com_acceleration_m_s2
    columns = {
        "com_x_m": recon.com_m[:, 0], "com_y_m": recon.com_m[:, 1], "com_z_m": recon.com_m[:, 2],
        "com_vx_m_s": v[:, 0], "com_vy_m_s": v[:, 1], "com_vz_m_s": v[:, 2],
        "com_speed_m_s": np.linalg.norm(v, axis=1),
        "com_ax_m_s2": a[:, 0], "com_ay_m_s2": a[:, 1], "com_az_m_s2": a[:, 2],
    }
    paths.append(write_kinematics(out / "kinematics.csv", time_s=recon.time_s, columns=columns))
    return paths


def reconstruction_summary(recon: Reconstruction) -> dict:
    """The entries ``summary.json`` takes from the reconstruction."""
    return {
        "status_counts_3d": {st.label: int((recon.status3d == st).sum()) for st in Status},
        "notes": list(recon.notes),
    }
