"""``TRIAL/out/tracks2d.csv`` and ``out/tracks2d_aligned.csv``: the 2-D tracks of every camera and landmark.

``tracks2d.csv`` holds the samples as tracked, in each camera's own frames;
``tracks2d_aligned.csv`` the samples the 3-D points were triangulated from:
vouched-for samples only, mapped into the camera's reference geometry (scanned
frames registered) and resampled at the trial's common times (cameras put on
one clock; ``kinodigit.alignment``). The column sets are fixed (see
``docs/trial-format.md``); missing values are empty cells. The files are
written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import Status, atomic_write_lines, status_from_names, status_names

from .trial import TrialError, TrialSpec, finite_or_blank, read_csv_rows

__all__ = ["ALIGNED_COLUMNS", "TRACKS2D_COLUMNS", "read_tracks2d", "read_tracks2d_aligned", "write_tracks2d",
           "write_tracks2d_aligned"]

TRACKS2D_COLUMNS = ("camera", "frame", "landmark", "x_px", "y_px", "score", "sigma_px", "status")
#: ``out/tracks2d_aligned.csv``: the samples triangulated, in each camera's reference geometry at the common times.
ALIGNED_COLUMNS = ("camera", "frame", "time_s", "landmark", "x_px", "y_px", "sigma_px", "status")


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


def write_tracks2d_aligned(path, spec: TrialSpec, time_s, xy_px, sigma_px, status) -> Path:
    """Write ``tracks2d_aligned.csv`` from ``(M,)`` times, ``(C, M, K, 2)`` points and ``(C, M, K)`` sigma, status."""
    xy = np.asarray(xy_px, dtype=float)
    C, M, K, _ = xy.shape
    if (C, K) != (len(spec.cameras), len(spec.landmarks)) or len(time_s) != M:
        raise ValueError(f"xy_px: expected shape ({len(spec.cameras)}, {len(time_s)}, {len(spec.landmarks)}, 2), "
                         f"got {xy.shape}")
    labels = status_names(status)

    def lines():
        yield ",".join(ALIGNED_COLUMNS)
        for c in range(C):
            cname = spec.cameras[c].name
            for t in range(M):
                ts = _cell(time_s[t])
                for k in range(K):
                    yield (f"{cname},{t},{ts},{spec.landmarks[k]},{_cell(xy[c, t, k, 0])},{_cell(xy[c, t, k, 1])},"
                           f"{_cell(sigma_px[c, t, k])},{labels[c, t, k]}")

    return atomic_write_lines(path, lines())


def read_tracks2d_aligned(path, spec: TrialSpec):
    """Read ``tracks2d_aligned.csv`` back: ``time_s (M,)``, ``xy_px (C, M, K, 2)``, ``sigma_px``, ``status (C, M, K)``."""
    rows = read_csv_rows(path, ALIGNED_COLUMNS)
    cams = {n: i for i, n in enumerate(spec.camera_names)}
    lms = {n: i for i, n in enumerate(spec.landmarks)}
    frames = [int(r["frame"]) for _, r in rows if r["frame"].isdigit()]
    M = max(frames) + 1 if frames else 0
    C, K = len(spec.cameras), len(spec.landmarks)
    time_s = np.full(M, np.nan)
    xy = np.full((C, M, K, 2), np.nan)
    sigma = np.full((C, M, K), np.nan)
    status = np.full((C, M, K), int(Status.MISSING), dtype=np.int8)

    def num(text: str) -> float:
        return float(text) if text else np.nan

    for line, row in rows:
        where = f"{path}: line {line}"
        try:
            c, k, t = cams[row["camera"]], lms[row["landmark"]], int(row["frame"])
            time_s[t] = num(row["time_s"])
            xy[c, t, k] = num(row["x_px"]), num(row["y_px"])
            sigma[c, t, k] = num(row["sigma_px"])
            status[c, t, k] = status_from_names([row["status"]])[0]
        except KeyError as exc:
            raise TrialError(f"{where}: unknown camera or landmark {exc}") from None
        except ValueError as exc:
            raise TrialError(f"{where}: {exc}") from None
    return time_s, xy, sigma, status
