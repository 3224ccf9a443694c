"""The files of ``TRIAL/out/``: ``tracks2d.csv``, ``points3d.csv``, ``kinematics.csv``.

Column sets are fixed (see ``docs/trial-format.md``); missing values are empty
cells. Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import Status, atomic_write_text, status_from_names, status_names

from .trial import TrialError, TrialSpec, finite_or_blank, read_csv_rows

__all__ = [
    "TRACKS2D_COLUMNS",
    "POINTS3D_COLUMNS",
    "write_tracks2d",
    "read_tracks2d",
    "write_points3d",
    "write_kinematics",
]

TRACKS2D_COLUMNS = ("camera", "frame", "landmark", "x_px", "y_px", "score", "sigma_px", "status")
POINTS3D_COLUMNS = (
    "frame", "time_s", "landmark", "x_m", "y_m", "z_m", "ray_gap_m", "reproj_px", "n_cameras", "status",
)
_POINTS3D_EXTRA = (
    "xs_m", "ys_m", "zs_m", "vx_m_s", "vy_m_s", "vz_m_s", "ax_m_s2", "ay_m_s2", "az_m_s2",
)


def _cell(v) -> str:
    return finite_or_blank(v)


def write_tracks2d(path, spec: TrialSpec, xy_px, score, sigma_px, status) -> Path:
    """Write ``tracks2d.csv`` from ``(C, T, K, 2)`` tracks and ``(C, T, K)`` score, sigma, status."""
    xy = np.asarray(xy_px, dtype=float)
    C, T, K, _ = xy.shape
    if (C, K) != (len(spec.cameras), len(spec.landmarks)):
        raise ValueError(f"xy_px: expected shape ({len(spec.cameras)}, T, {len(spec.landmarks)}, 2), got {xy.shape}")
    labels = status_names(status)
    lines = [",".join(TRACKS2D_COLUMNS)]
    for c in range(C):
        cname = spec.cameras[c].name
        for t in range(T):
            for k in range(K):
                lines.append(
                    f"{cname},{t},{spec.landmarks[k]},{_cell(xy[c, t, k, 0])},{_cell(xy[c, t, k, 1])},"
                    f"{_cell(score[c, t, k])},{_cell(sigma_px[c, t, k])},{labels[c, t, k]}"
                )
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_tracks2d(path, spec: TrialSpec, n_frames: int):
    """Read ``tracks2d.csv`` back into arrays.

    Returns
    -------
    xy_px : (C, T, K, 2) float
    score : (C, T, K) float
    sigma_px : (C, T, K) float
    status : (C, T, K) int8
        Samples absent from the file are ``missing``.
    """
    C, K = len(spec.cameras), len(spec.landmarks)
    xy = np.full((C, n_frames, K, 2), np.nan)
    score = np.full((C, n_frames, K), np.nan)
    sigma = np.full((C, n_frames, K), np.nan)
    status = np.full((C, n_frames, K), int(Status.MISSING), dtype=np.int8)
    cams = {n: i for i, n in enumerate(spec.camera_names)}
    lms = {n: i for i, n in enumerate(spec.landmarks)}

    def num(text: str) -> float:
        return float(text) if text else np.nan

    for line, row in read_csv_rows(path, TRACKS2D_COLUMNS):
        where = f"{path}: line {line}"
        try:
            c, k, t = cams[row["camera"]], lms[row["landmark"]], int(row["frame"])
            if not 0 <= t < n_frames:
                raise TrialError(f"{where}: frame {t} outside 0..{n_frames - 1}")
            xy[c, t, k] = num(row["x_px"]), num(row["y_px"])
            score[c, t, k] = num(row["score"])
            sigma[c, t, k] = num(row["sigma_px"])
            status[c, t, k] = status_from_names([row["status"]])[0]
        except KeyError as exc:
            raise TrialError(f"{where}: unknown camera or landmark {exc}") from None
        except ValueError as exc:
            if isinstance(exc, TrialError):
                raise
            raise TrialError(f"{where}: {exc}") from None
    return xy, score, sigma, status


def write_points3d(path, spec: TrialSpec, *, time_s, raw_m, ray_gap_m, reproj_px, n_cameras, status,
                   smooth_m, velocity_m_s, acceleration_m_s2) -> Path:
    """Write ``points3d.csv``: one row per frame and landmark.

    ``x_m, y_m, z_m`` are the triangulated (unsmoothed) positions; the extra
    columns ``xs_m..zs_m`` are the smoothed positions and ``vx..az`` their
    velocities (m/s) and accelerations (m/s²).
    """
    raw = np.asarray(raw_m, dtype=float)
    T, K, _ = raw.shape
    labels = status_names(status)
    lines = [",".join(POINTS3D_COLUMNS + _POINTS3D_EXTRA)]
    for t in range(T):
        for k in range(K):
            cells = [
                str(t), repr(float(time_s[t])), spec.landmarks[k],
                *(_cell(v) for v in raw[t, k]),
                _cell(ray_gap_m[t, k]), _cell(reproj_px[t, k]), str(int(n_cameras[t, k])), labels[t, k],
                *(_cell(v) for v in smooth_m[t, k]),
                *(_cell(v) for v in velocity_m_s[t, k]),
                *(_cell(v) for v in acceleration_m_s2[t, k]),
            ]
            lines.append(",".join(cells))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def write_kinematics(path, *, time_s, columns: dict) -> Path:
    """Write ``kinematics.csv``: ``frame,time_s`` then one column per named ``(T,)`` series."""
    names = list(columns)
    arrays = [np.asarray(columns[n], dtype=float) for n in names]
    T = len(time_s)
    for n, a in zip(names, arrays):
        if a.shape != (T,):
            raise ValueError(f"columns[{n!r}]: expected shape ({T},), got {a.shape}")
    lines = [",".join(["frame", "time_s"] + names)]
    for t in range(T):
        lines.append(",".join([str(t), repr(float(time_s[t]))] + [_cell(a[t]) for a in arrays]))
    return atomic_write_text(path, "\n".join(lines) + "\n")
