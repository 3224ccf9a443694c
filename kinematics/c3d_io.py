"""C3D files (via ezc3d): write and read 3-D landmark trajectories.

The file holds the points in metres (``POINT:UNITS = "m"``) in the
project's world axes (``z`` up), ``POINT:RATE`` = fps, ``POINT:LABELS`` =
landmark names in trial order; missing samples are NaN, which ezc3d writes
with the C3D "invalid" residual (-1). C3D stores 32-bit floats, so values
read back agree to float32 precision (~1e-7 relative).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from calib import atomic_write_bytes

__all__ = ["write_c3d", "read_c3d"]


def write_c3d(path, points_m, *, fps: float, landmarks, description: str = "kinodigit") -> Path:
    """Write ``(T, K, 3)`` trajectories (m) as a C3D file (atomically).

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "t.c3d")
    >>> x = np.array([[[0.1, 0.2, 1.5], [0.0, 0.0, 0.0]], [[0.2, 0.3, 1.4], [np.nan] * 3]])
    >>> _ = write_c3d(p, x, fps=100.0, landmarks=["hand", "toe"])
    >>> back = read_c3d(p)
    >>> bool(np.allclose(back["points_m"], x, atol=1e-6, equal_nan=True)), back["landmarks"], back["fps"]
    (True, ('hand', 'toe'), 100.0)
    """
    import ezc3d

    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise ValueError(f"points_m: expected shape (T, K, 3), got {pts.shape}")
    names = tuple(str(n) for n in landmarks)
    if len(names) != pts.shape[1]:
        raise ValueError(f"landmarks: expected {pts.shape[1]} names, got {len(names)}")
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(fps)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = names
    c3d.add_parameter("POINT", "UNITS", "m")
    c3d.add_parameter("POINT", "DESCRIPTIONS", [description] * len(names))
    data = np.ones((4, pts.shape[1], pts.shape[0]))
    data[:3] = np.transpose(pts, (2, 1, 0))
    c3d["data"]["points"] = data
    fd, tmp = tempfile.mkstemp(suffix=".c3d")
    os.close(fd)
    try:
        c3d.write(tmp)
        payload = Path(tmp).read_bytes()
    finally:
        os.unlink(tmp)
    return atomic_write_bytes(path, payload)


def read_c3d(path) -> dict:
    """Read a C3D file into ``{"points_m" (T, K, 3), "fps", "landmarks", "units"}`` (metres)."""
    import ezc3d

    if not Path(path).is_file():
        raise ValueError(f"path: no C3D file at {path}")
    c3d = ezc3d.c3d(str(path))
    pts = np.transpose(np.asarray(c3d["data"]["points"][:3], dtype=float), (2, 1, 0))
    units = c3d["parameters"]["POINT"]["UNITS"]["value"]
    unit = units[0].strip() if len(units) else "m"
    scale = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}.get(unit)
    if scale is None:
        raise ValueError(f"{path}: POINT:UNITS {unit!r} is not m, cm or mm")
    return {
        "points_m": pts * scale,
        "fps": float(c3d["parameters"]["POINT"]["RATE"]["value"][0]),
        "landmarks": tuple(str(s).strip() for s in c3d["parameters"]["POINT"]["LABELS"]["value"]),
        "units": unit,
    }
