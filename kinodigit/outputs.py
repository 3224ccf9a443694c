"""The 3-D files of ``TRIAL/out/``: ``points3d.csv`` and ``kinematics.csv``.

Column sets are fixed (see ``docs/trial-format.md``); missing values are empty
cells. Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import atomic_write_lines, status_names

from .trial import TrialSpec, finite_or_blank

__all__ = [
    "POINTS3D_COLUMNS",
    "read_points3d",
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
    if isinstance(v, np.float32):  # float32 columns (the state covariance's sigmas): their own shortest digits
        return str(v) if np.isfinite(v) else ""
    return finite_or_blank(v)


def write_points3d(path, spec: TrialSpec, *, time_s, raw_m, ray_gap_m, reproj_px, n_cameras, status,
                   smooth_m, velocity_m_s, acceleration_m_s2, extra: dict | None = None) -> Path:
    """Write ``points3d.csv``: one row per frame and landmark.

    ``x_m, y_m, z_m`` are the triangulated (unsmoothed) positions; the extra
    columns ``xs_m..zs_m`` are the smoothed positions and ``vx..az`` their
    velocities (m/s) and accelerations (m/s²). ``extra`` adds named ``(T, K)``
    columns after those (uncertainty, views used; see ``docs/trial-format.md``).
    """
    raw = np.asarray(raw_m, dtype=float)
    T, K, _ = raw.shape
    labels = status_names(status)
    extra = dict(extra or {})
    extra_arrays = []
    for name, arr in extra.items():
        a = np.asarray(arr)
        a = a if a.dtype == np.float32 else a.astype(float)
        if a.shape != (T, K):
            raise ValueError(f"extra[{name!r}]: expected shape ({T}, {K}), got {a.shape}")
        extra_arrays.append(a)

    def lines():
        yield ",".join(POINTS3D_COLUMNS + _POINTS3D_EXTRA + tuple(extra))
        for t in range(T):
            for k in range(K):
                cells = [
                    str(t), repr(float(time_s[t])), spec.landmarks[k],
                    *(_cell(v) for v in raw[t, k]),
                    _cell(ray_gap_m[t, k]), _cell(reproj_px[t, k]), str(int(n_cameras[t, k])), labels[t, k],
                    *(_cell(v) for v in smooth_m[t, k]),
                    *(_cell(v) for v in velocity_m_s[t, k]),
                    *(_cell(v) for v in acceleration_m_s2[t, k]),
                    *(_cell(a[t, k]) for a in extra_arrays),
                ]
                yield ",".join(cells)

    return atomic_write_lines(path, lines())


def write_kinematics(path, *, time_s, columns: dict) -> Path:
    """Write ``kinematics.csv``: ``frame,time_s`` then one column per named ``(T,)`` series."""
    names = list(columns)
    arrays = [np.asarray(columns[n], dtype=float) for n in names]
    T = len(time_s)
    for n, a in zip(names, arrays):
        if a.shape != (T,):
            raise ValueError(f"columns[{n!r}]: expected shape ({T},), got {a.shape}")

    def lines():
        yield ",".join(["frame", "time_s"] + names)
        for t in range(T):
            yield ",".join([str(t), repr(float(time_s[t]))] + [_cell(a[t]) for a in arrays])

    return atomic_write_lines(path, lines())


def read_points3d(path, landmarks) -> dict:
    """Read ``points3d.csv`` back into arrays.

    Parameters
    ----------
    path : str or Path
    landmarks : sequence of str
        The trial's landmark order (the ``K`` axis).

    Returns
    -------
    dict
        ``time_s (T,)``, ``raw_m (T, K, 3)`` (``x_m..z_m``), ``smooth_m
        (T, K, 3)`` (``xs_m..zs_m``), ``status (T, K)`` labels. Empty
        cells are NaN.

    Raises
    ------
    TrialError
        The file is missing, lacks a required column, or names a landmark
        or frame the trial does not have.
    """
    import csv

    from .trial import TrialError

    path = Path(path)
    if not path.is_file():
        raise TrialError(f"{path}: not found (run `kinodigit run` on the trial first)")
    rows = list(csv.DictReader(path.read_text(encoding="utf-8").splitlines()))
    need = set(POINTS3D_COLUMNS) | {"xs_m", "ys_m", "zs_m"}
    if not rows or not need <= set(rows[0]):
        missing = sorted(need - set(rows[0])) if rows else sorted(need)
        raise TrialError(f"{path}: expected the columns {missing} of docs/trial-format.md")
    index = {n: i for i, n in enumerate(landmarks)}
    T = max(int(r["frame"]) for r in rows) + 1
    K = len(index)
    raw = np.full((T, K, 3), np.nan)
    sm = np.full((T, K, 3), np.nan)
    time_s = np.full(T, np.nan)
    status = np.full((T, K), "missing", dtype=object)

    def num(v):
        return float(v) if v.strip() else np.nan

    for line, r in enumerate(rows, start=2):
        if r["landmark"] not in index:
            raise TrialError(f"{path}: line {line}: landmark {r['landmark']!r} is not in trial.toml")
        t, k = int(r["frame"]), index[r["landmark"]]
        time_s[t] = float(r["time_s"])
        raw[t, k] = [num(r["x_m"]), num(r["y_m"]), num(r["z_m"])]
        sm[t, k] = [num(r["xs_m"]), num(r["ys_m"]), num(r["zs_m"])]
        status[t, k] = r["status"]
    return {"time_s": time_s, "raw_m": raw, "smooth_m": sm, "status": status}
