"""``TRIAL/out/tracks2d.csv``: the 2-D tracks of every camera and landmark.

The column set is fixed (see ``docs/trial-format.md``); missing values are
empty cells. The file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import Status, atomic_write_lines, status_from_names, status_names

from .trial import TrialError, TrialSpec, finite_or_blank, read_csv_rows

__all__ = ["TRACKS2D_COLUMNS", "read_tracks2d", "write_tracks2d"]

TRACKS2D_COLUMNS = ("camera", "frame", "landmark", "x_px", "y_px", "score", "sigma_px", "status")


def _cell(v) -> str:
    return finite_or_blank(v)


def write_tracks2d(path, spec: TrialSpec, xy_px, score, sigma_px, status) -> Path:
    """Write ``tracks2d.csv`` from ``(C, T, K, 2)`` tracks and ``(C, T, K)`` score, sigma, status."""
    xy = np.asarray(xy_px, dtype=float)
    C, T, K, _ = xy.shape
    if (C, K) != (len(spec.cameras), len(spec.landmarks)):
        raise ValueError(f"xy_px: expected shape ({len(spec.cameras)}, T, {len(spec.landmarks)}, 2), got {xy.shape}")
    labels = status_names(status)

    def lines():
        yield ",".join(TRACKS2D_COLUMNS)
        for c in range(C):
            cname = spec.cameras[c].name
            for t in range(T):
                for k in range(K):
                    yield (f"{cname},{t},{spec.landmarks[k]},{_cell(xy[c, t, k, 0])},{_cell(xy[c, t, k, 1])},"
                           f"{_cell(score[c, t, k])},{_cell(sigma_px[c, t, k])},{labels[c, t, k]}")

    return atomic_write_lines(path, lines())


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
