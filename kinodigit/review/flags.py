"""The samples a person should look at, in the order the review page steps through them.

:func:`flagged_samples` turns a trial's 2-D tracks (and, when a run has
made them, its 3-D points and segment-length checks) into a list of runs of
doubtful samples: lost, flagged by the tracker (a doubtful match, a
forward-backward disagreement, a run the other cameras contradict: status
``predicted``; among them a tracked run that disagrees with a person's
estimate, :mod:`vision.estimated`), tracked with a large ``sigma_px``, a
large ray gap, or a segment-length outlier.

An estimated sample (status ``estimated``: a person's estimate of a
landmark hidden there) is never flagged, though its ``sigma_px`` is large by
design: it is the person's own statement, not the tracker's doubt.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from calib import Status, vouched
from kinematics import RIGID_PAIRS

from ..trial import TrialError

__all__ = ["flagged_samples", "read_3d_flags"]


def _runs(mask: np.ndarray):
    """(start, length) of the runs of True in a 1-D bool array."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b - a)) for a, b in zip(edges[::2], edges[1::2])]


def flagged_samples(status, sigma_px, *, ray_gap_m=None, segment_frames=None, max_sigma_px: float = 0.5,
                    max_ray_gap_m: float = 0.02) -> list[dict]:
    """Runs of samples to review, ordered by frame, then camera, then landmark.

    Parameters
    ----------
    status : (C, T, K) int ndarray
        Sample statuses (``calib.Status`` codes) of every camera.
    sigma_px : (C, T, K) float ndarray, px
        The tracker's uncertainty of each sample.
    ray_gap_m : (T, K) float ndarray, m, optional
        Ray gap of each triangulated point (NaN where none).
    segment_frames : mapping landmark index -> iterable of frames, optional
        Frames where a segment of that landmark broke the segment-length check.
    max_sigma_px : float, px
        A tracked sample with a larger ``sigma_px`` is flagged "uncertain".
    max_ray_gap_m : float, m
        A point whose rays pass farther apart is flagged "ray gap".

    Returns
    -------
    list of dict
        ``{"camera": c or None (3-D flags), "landmark": k, "frame": first
        frame, "frames": run length, "why": "lost" | "flagged" |
        "uncertain" | "ray gap" | "segment length"}``. Lost runs are only
        listed for landmarks vouched for somewhere in that camera. Estimated
        samples are not listed (the module docstring).

    Examples
    --------
    >>> st = np.full((1, 6, 1), int(Status.TRACKED)); st[0, 2:4, 0] = int(Status.LOST)
    >>> [(f["frame"], f["frames"], f["why"]) for f in flagged_samples(st, np.full((1, 6, 1), 0.1))]
    [(2, 2, 'lost')]
    """
    st = np.asarray(status)
    sg = np.asarray(sigma_px, dtype=float)
    if st.ndim != 3 or sg.shape != st.shape:
        raise ValueError(f"status, sigma_px: expected two (C, T, K) arrays of one shape, got {st.shape} and {sg.shape}")
    if not (math.isfinite(max_sigma_px) and max_sigma_px > 0):
        raise ValueError(f"max_sigma_px: expected a number > 0, got {max_sigma_px!r}")
    C, T, K = st.shape
    out = []
    tracked = vouched(st)
    for c in range(C):
        for k in range(K):
            if not tracked[c, :, k].any():
                continue
            checks = (("lost", st[c, :, k] == int(Status.LOST)), ("flagged", st[c, :, k] == int(Status.PREDICTED)),
                      ("uncertain", (st[c, :, k] == int(Status.TRACKED)) & (sg[c, :, k] > max_sigma_px)))
            for why, mask in checks:
                out += [{"camera": c, "landmark": k, "frame": a, "frames": n, "why": why} for a, n in _runs(mask)]
    if ray_gap_m is not None:
        gap = np.asarray(ray_gap_m, dtype=float)
        if gap.shape != (T, K):
            raise ValueError(f"ray_gap_m: expected shape ({T}, {K}), got {gap.shape}")
        with np.errstate(invalid="ignore"):
            big = gap > max_ray_gap_m
        for k in range(K):
            out += [{"camera": None, "landmark": k, "frame": a, "frames": n, "why": "ray gap"}
                    for a, n in _runs(big[:, k])]
    for k, frames in (segment_frames or {}).items():
        mask = np.zeros(T, bool)
        mask[[f for f in frames if 0 <= f < T]] = True
        out += [{"camera": None, "landmark": int(k), "frame": a, "frames": n, "why": "segment length"}
                for a, n in _runs(mask)]
    out.sort(key=lambda f: (f["frame"], -1 if f["camera"] is None else f["camera"], f["landmark"], f["why"]))
    return out


def read_3d_flags(folder, landmarks, n_frames: int):
    """The 3-D checks of the trial's last ``kinodigit run``, for :func:`flagged_samples`.

    Returns
    -------
    ray_gap_m : (T, K) float ndarray, m, or None
        From ``out/points3d.csv`` (None if there is none yet).
    segment_frames : dict landmark index -> list of frames
        From ``summary.json``'s ``segment_lengths``: both ends of every
        segment the length check flagged, at its flagged frames.
    """
    out = Path(folder) / "out"
    index = {n: i for i, n in enumerate(landmarks)}
    gap = None
    path = out / "points3d.csv"
    if path.is_file():
        gap = np.full((n_frames, len(index)), np.nan)
        with open(path, newline="", encoding="utf-8") as fh:
            for line, row in enumerate(csv.DictReader(fh), start=2):
                try:
                    t, k = int(row["frame"]), index[row["landmark"]]
                    v = row["ray_gap_m"].strip()
                except (KeyError, ValueError, AttributeError):
                    raise TrialError(f"{path}: line {line}: expected frame, landmark and ray_gap_m of "
                                     "docs/trial-format.md") from None
                if 0 <= t < n_frames and v:
                    gap[t, k] = float(v)
    segments = {}
    path = out / "summary.json"
    if path.is_file():
        try:
            lengths = json.loads(path.read_text(encoding="utf-8")).get("segment_lengths") or {}
        except ValueError as exc:
            raise TrialError(f"{path}: not valid JSON ({exc})") from None
        by_name = {name: [a, b] for name, a, b in RIGID_PAIRS}  # a summary from before "landmarks" was written
        for name, entry in lengths.items():
            ends = entry.get("landmarks", by_name.get(name, ())) if isinstance(entry, dict) else ()
            for lm in ends if isinstance(ends, list) else ():
                if lm in index:
                    segments.setdefault(index[lm], set()).update(int(f) for f in entry.get("flagged_frames", []))
    return gap, {k: sorted(v) for k, v in segments.items()}
