"""The calibration inputs of a trial folder: control points, their clicks, rim clicks.

Three CSV files (header first; extra columns allowed and ignored)::

    control_points.csv   point,x_m,y_m,z_m        surveyed 3-D positions, metres, world frame (z up)
    control_clicks.csv   camera,point,x_px,y_px   clicked image positions (distorted px), per camera
    circle_clicks.csv    camera,x_px,y_px         clicks on the (inner) rim of the throwing circle

Point and camera names are kept in file order. A point is surveyed once and
clicked at most once per camera. Readers raise :class:`calib.CalibrationFileError`
naming the file, the line and what was expected; writers are atomic.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_control_points(d / "control_points.csv", ["P0", "P1"], [[0, 0, 0], [1, 0, 2]])
>>> read_control_points(d / "control_points.csv")[0]
('P0', 'P1')
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .calibfile import CalibrationFileError
from .fileio import atomic_write_text

__all__ = [
    "CONTROL_POINTS_FILE",
    "CONTROL_CLICKS_FILE",
    "CIRCLE_CLICKS_FILE",
    "read_control_points",
    "read_control_clicks",
    "read_circle_clicks",
    "write_control_points",
    "write_control_clicks",
    "write_circle_clicks",
]

CONTROL_POINTS_FILE = "control_points.csv"
CONTROL_CLICKS_FILE = "control_clicks.csv"
CIRCLE_CLICKS_FILE = "circle_clicks.csv"


def _rows(path, columns: tuple[str, ...]):
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise CalibrationFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationFileError(f"{path}: cannot be read ({exc})") from None
    reader = csv.DictReader(io.StringIO(text))
    header = reader.fieldnames or []
    missing = [c for c in columns if c not in header]
    if missing:
        raise CalibrationFileError(
            f"{path}: missing columns {', '.join(missing)} (expected a header {','.join(columns)})"
        )
    for row in reader:
        yield reader.line_num, row


def _name(row, key, path, line) -> str:
    v = (row.get(key) or "").strip()
    if not v:
        raise CalibrationFileError(f"{path}, line {line}: {key}: expected a name, got an empty cell")
    return v


def _number(row, key, path, line) -> float:
    cell = (row.get(key) or "").strip()
    try:
        v = float(cell)
    except ValueError:
        raise CalibrationFileError(f"{path}, line {line}: {key}: expected a number, got {cell!r}") from None
    if not math.isfinite(v):
        raise CalibrationFileError(f"{path}, line {line}: {key}: expected a finite number, got {cell!r}")
    return v


def read_control_points(path) -> tuple[tuple[str, ...], np.ndarray]:
    """Read ``control_points.csv``.

    Returns
    -------
    names : tuple of str
    points_m : (P, 3) float, m
    """
    names, pts = [], []
    for line, row in _rows(path, ("point", "x_m", "y_m", "z_m")):
        name = _name(row, "point", path, line)
        if name in names:
            raise CalibrationFileError(f"{path}, line {line}: point {name!r} is listed twice")
        names.append(name)
        pts.append([_number(row, k, path, line) for k in ("x_m", "y_m", "z_m")])
    if not names:
        raise CalibrationFileError(f"{path}: no control points (expected rows point,x_m,y_m,z_m)")
    return tuple(names), np.array(pts, float)


def read_control_clicks(path, *, points=None) -> dict[str, tuple[tuple[str, ...], np.ndarray]]:
    """Read ``control_clicks.csv``: ``{camera: (point names, (N, 2) px)}`` in file order.

    Parameters
    ----------
    path : path
    points : sequence of str, optional
        The surveyed point names; a click of any other point is an error.
    """
    out: dict[str, tuple[list, list]] = {}
    known = set(points) if points is not None else None
    for line, row in _rows(path, ("camera", "point", "x_px", "y_px")):
        cam = _name(row, "camera", path, line)
        name = _name(row, "point", path, line)
        if known is not None and name not in known:
            raise CalibrationFileError(
                f"{path}, line {line}: camera {cam!r}: point {name!r} is not in control_points.csv "
                f"(expected one of {', '.join(sorted(known))})"
            )
        names, xy = out.setdefault(cam, ([], []))
        if name in names:
            raise CalibrationFileError(f"{path}, line {line}: camera {cam!r}: point {name!r} is clicked twice")
        names.append(name)
        xy.append([_number(row, "x_px", path, line), _number(row, "y_px", path, line)])
    return {c: (tuple(n), np.array(xy, float)) for c, (n, xy) in out.items()}


def read_circle_clicks(path) -> dict[str, np.ndarray]:
    """Read ``circle_clicks.csv``: ``{camera: (N, 2) px}`` in file order."""
    out: dict[str, list] = {}
    for line, row in _rows(path, ("camera", "x_px", "y_px")):
        cam = _name(row, "camera", path, line)
        out.setdefault(cam, []).append([_number(row, "x_px", path, line), _number(row, "y_px", path, line)])
    return {c: np.array(v, float) for c, v in out.items()}


def _fmt(v: float) -> str:
    return repr(float(v))


def write_control_points(path, names, points_m) -> None:
    """Write ``control_points.csv`` (atomic)."""
    pts = np.asarray(points_m, float).reshape(-1, 3)
    lines = ["point,x_m,y_m,z_m"] + [f"{n}," + ",".join(_fmt(v) for v in p) for n, p in zip(names, pts)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_control_clicks(path, clicks: dict) -> None:
    """Write ``control_clicks.csv`` from ``{camera: (names, (N, 2) px)}`` (atomic, cameras in order)."""
    lines = ["camera,point,x_px,y_px"]
    for cam, (names, xy) in clicks.items():
        for n, p in zip(names, np.asarray(xy, float).reshape(-1, 2)):
            lines.append(f"{cam},{n},{_fmt(p[0])},{_fmt(p[1])}")
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_circle_clicks(path, clicks: dict) -> None:
    """Write ``circle_clicks.csv`` from ``{camera: (N, 2) px}`` (atomic, cameras in order)."""
    lines = ["camera,x_px,y_px"]
    for cam, xy in clicks.items():
        for p in np.asarray(xy, float).reshape(-1, 2):
            lines.append(f"{cam},{_fmt(p[0])},{_fmt(p[1])}")
    atomic_write_text(path, "\n".join(lines) + "\n")
