"""The 3-D files of ``TRIAL/out/``: ``points3d.csv`` and ``kinematics.csv``.

Column sets are fixed (see ``docs/trial-format.md``); missing values are empty
cells. Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import atomic_write_text, status_names

from .trial import TrialSpec, finite_or_blank

__all__ = [
    "POINTS3D_COLUMNS",
    "write_kinematics",
    "write_points3d",
]

POINTS3D_COLUMNS = (
    "frame", "time_s", "landmark", "x_m", "y_m", "z_m", "ray_gap_m", "reproj_px", "n_cameras", "status",
)
_POINTS3D_EXTRA = (
    "xs_m", "ys_m", "zs_m", "vx_m_s", "vy_m_s", "vz_m_s", "ax_m_s2", "ay_m_s2", "az_m_s2",
)


def _cell(v) -> str:
    return finite_or_blank(v)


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
