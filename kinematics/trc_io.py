"""TRC marker files for OpenSim: write and read.

Layout (tab separated, OpenSim's ``PathFileType 4`` header)::

    PathFileType  4  (X/Y/Z)  <file name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    100.0     100.0       121        23          m      100.0         1                   121
    Frame#  Time  head_vertex  <tab>  <tab>  chin ...
                  X1  Y1  Z1  X2  Y2  Z2 ...
    <blank line>
    1  0.0  x  y  z ...

Frames are numbered from 1; missing values are empty fields.

Axes: the project's world is ``z`` up; OpenSim's is ``Y`` up. With
``axes="opensim"`` (default) the file holds ``X = x, Y = z, Z = -y`` (a
rotation of -90 degrees about ``x``, still right-handed), so OpenSim sees
the athlete upright, the ground at ``Y = 0``. ``axes="world"`` writes the
project's axes unchanged. The reader undoes the same mapping.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from calib import atomic_write_text

__all__ = ["write_trc", "read_trc", "TRC_AXES"]

TRC_AXES = {
    "opensim": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "world": np.eye(3),
}


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else repr(float(v))


def write_trc(path, points_m, *, fps: float, landmarks, axes: str = "opensim", units: str = "m") -> Path:
    """Write ``(T, K, 3)`` trajectories (m) as an OpenSim TRC file (atomically).

    Parameters
    ----------
    path : str or Path
    points_m : (T, K, 3) float, m
        NaN for missing samples (a sample with any NaN coordinate is
        written as three empty fields).
    fps : float, Hz
    landmarks : sequence of str, length K
        Marker names (no tabs).
    axes : {"opensim", "world"}
        See the module docstring.
    units : {"m", "mm"}
        Unit of the numbers in the file.

    Returns
    -------
    Path

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "t.trc")
    >>> x = np.array([[[0.1, 0.2, 1.5]], [[np.nan, np.nan, np.nan]]])
    >>> _ = write_trc(p, x, fps=100.0, landmarks=["hand"])
    >>> back = read_trc(p)
    >>> bool(np.allclose(back["points_m"], x, equal_nan=True)), back["landmarks"], back["fps"]
    (True, ('hand',), 100.0)
    """
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise ValueError(f"points_m: expected shape (T, K, 3), got {pts.shape}")
    names = [str(n) for n in landmarks]
    if len(names) != pts.shape[1] or any(("\t" in n or not n) for n in names):
        raise ValueError(f"landmarks: expected {pts.shape[1]} non-empty names without tabs, got {names!r}")
    if axes not in TRC_AXES:
        raise ValueError(f"axes: expected 'opensim' or 'world', got {axes!r}")
    if units not in ("m", "mm"):
        raise ValueError(f"units: expected 'm' or 'mm', got {units!r}")
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
    scale = 1000.0 if units == "mm" else 1.0
    data = pts @ TRC_AXES[axes].T * scale
    data[~np.isfinite(data).all(axis=-1)] = np.nan
    T, K = pts.shape[:2]
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{float(fps)}\t{float(fps)}\t{T}\t{K}\t{units}\t{float(fps)}\t1\t{T}",
        "\t".join(["Frame#", "Time"] + [f"{n}\t\t" for n in names]).rstrip("\t"),
        "\t".join(["", ""] + [f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(K)]),
        "",
    ]
    for t in range(T):
        cells = [str(t + 1), repr(t / float(fps))] + [_fmt(v) for v in data[t].ravel()]
        lines.append("\t".join(cells))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_trc(path, *, axes: str = "opensim") -> dict:
    """Read a TRC file into ``{"points_m" (T, K, 3), "time_s" (T,), "fps", "landmarks", "units"}``.

    Coordinates are converted to metres and, for ``axes="opensim"``, back to
    the project's ``z``-up world. Empty fields become NaN.
    """
    if axes not in TRC_AXES:
        raise ValueError(f"axes: expected 'opensim' or 'world', got {axes!r}")
    text = Path(path).read_text(encoding="utf-8").splitlines()
    if len(text) < 5 or not text[0].startswith("PathFileType"):
        raise ValueError(f"{path}: not a TRC file (expected 'PathFileType' on line 1)")
    keys = text[1].split("\t")
    vals = text[2].split("\t")
    meta = dict(zip(keys, vals))
    try:
        fps = float(meta["DataRate"])
        n_frames, n_markers = int(meta["NumFrames"]), int(meta["NumMarkers"])
        units = meta["Units"].strip()
    except (KeyError, ValueError):
        raise ValueError(f"{path}: line 3: expected DataRate, NumFrames, NumMarkers and Units, got {text[2]!r}") from None
    if units not in ("m", "mm"):
        raise ValueError(f"{path}: line 3: expected Units 'm' or 'mm', got {units!r}")
    names = tuple(n for n in text[3].split("\t")[2:] if n)
    if len(names) != n_markers:
        raise ValueError(f"{path}: line 4: expected {n_markers} marker names, got {len(names)}")
    rows = [ln for ln in text[5:] if ln.strip()]
    if len(rows) != n_frames:
        raise ValueError(f"{path}: expected {n_frames} data rows, got {len(rows)}")
    data = np.full((n_frames, n_markers * 3), np.nan)
    time_s = np.empty(n_frames)
    for i, ln in enumerate(rows):
        cells = ln.split("\t")
        cells += [""] * (2 + 3 * n_markers - len(cells))
        time_s[i] = float(cells[1])
        for j, c in enumerate(cells[2 : 2 + 3 * n_markers]):
            if c.strip():
                data[i, j] = float(c)
    scale = 1000.0 if units == "mm" else 1.0
    pts = (data.reshape(n_frames, n_markers, 3) / scale) @ TRC_AXES[axes]
    return {"points_m": pts, "time_s": time_s, "fps": fps, "landmarks": names, "units": units}
