"""Re-tracking one landmark of one camera after a person corrects a sample.

Used by the review page: :func:`retrack_camera` changes only the samples
between the correction and the next key frame or confident agreement in
each direction (see its docstring); everything else is kept bit for bit.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from calib.provenance import Status
from vision.track import (
    _BORDER_PX,
    TrackResult,
    _Arrays,
    _check_common,
    _parse_seeds,
    _refine,
    _result,
    _run_pass,
)
from vision.track_settings import TrackerSettings
from vision.track_state import CONFIDENT

__all__ = ["retrack_camera"]


def retrack_camera(frames, result: TrackResult, seeds, *, landmark: int, frame: int, xy_px,
                   status: int = int(Status.CORRECTED), settings: TrackerSettings | None = None,
                   progress=None) -> TrackResult:
    """Re-track one landmark from a corrected point, leaving every other sample as it was.

    The correction becomes a key frame (``status``, default ``CORRECTED``).
    From it the landmark is tracked forwards and backwards until the next
    key frame of that landmark in each direction, or until the new track
    agrees with the old one (both confident, within ``fb_tolerance_px``)
    in two consecutive frames; those two and the samples beyond are kept as
    they were. Other landmarks' confident samples are places taken, as
    during tracking.

    Parameters
    ----------
    frames : FrameSource or sequence of (H, W) float ndarray
        The camera's frames, as given to :func:`track_camera`.
    result : TrackResult
        The camera's current tracks.
    seeds : mapping int -> sequence of (frame, x_px, y_px[, status])
        The key frames the result was tracked from (the correction is added
        to them; a key of ``landmark`` at ``frame`` is replaced).
    landmark, frame : int
        Which sample was corrected.
    xy_px : (2,) float, px
        The corrected point.
    status : int
        ``Status.CORRECTED`` (a person's correction) or another key status.
    settings : TrackerSettings, optional
    progress : callable (done, total), optional
        Called after each frame a pass processes (``total`` is the number
        of frames: an upper bound, since the passes stop early).

    Returns
    -------
    TrackResult
        A new result; ``result`` is not modified.

    Examples
    --------
    >>> from vision import track_camera
    >>> yy, xx = np.mgrid[0:40, 0:60]
    >>> frames = [np.exp(-((xx - 20 - 1.5 * t) ** 2 + (yy - 20) ** 2) / 8.0) for t in range(6)]
    >>> res = track_camera(frames, {0: [(0, 20.0, 20.0)]}, n_landmarks=1)
    >>> drift = np.zeros((6, 1, 2)); drift[3:, 0, 0] = 5.0  # the track jumped 5 px at frame 3
    >>> bad = TrackResult(res.xy_px + drift, res.score, res.sigma_px, res.status)
    >>> new = retrack_camera(frames, bad, {0: [(0, 20.0, 20.0)]}, landmark=0, frame=3, xy_px=(24.5, 20.0))
    >>> new.status[:, 0].tolist(), new.xy_px[:, 0, 0].round(2).tolist()
    ([1, 3, 3, 2, 3, 3], [20.0, 21.5, 23.0, 24.5, 26.0, 27.5])
    """
    s, n_frames, size = _check_common(frames, settings, result.n_landmarks, progress)
    if not isinstance(result, TrackResult):
        raise TypeError(f"result: expected a TrackResult, got {type(result).__name__}")
    if result.n_frames != n_frames:
        raise ValueError(f"result: expected {n_frames} frames (as frames), got {result.n_frames}")
    k, f = operator.index(landmark), operator.index(frame)
    if not 0 <= k < result.n_landmarks:
        raise ValueError(f"landmark: expected an index 0..{result.n_landmarks - 1}, got {k}")
    x, y = (float(v) for v in xy_px)
    shape = (size[1], size[0])
    skipped = list(result.skipped)
    keys = _parse_seeds({j: c for j, c in seeds.items()}, result.n_landmarks, n_frames, size, skipped)
    fixed = _parse_seeds({k: [(f, x, y, int(status))]}, result.n_landmarks, n_frames, size, [])
    if not fixed:
        raise ValueError(f"xy_px: the correction ({x:g}, {y:g}) px at frame {f} is outside frames 0..{n_frames - 1} "
                         f"or the {size[0]}x{size[1]} px image (or within {_BORDER_PX:g} px of its border)")
    keys_k = {**keys.get(k, {}), **fixed[k]}
    old = _Arrays(result.xy_px.copy(), result.score.copy(), result.sigma_px.copy(), result.status.copy())
    new = _Arrays(old.xy.copy(), old.score.copy(), old.sigma.copy(), old.status.copy())
    new.store(f, k, int(status), (x, y), 1.0, s.seed_sigma_px)
    others = _Arrays(old.xy.copy(), old.score.copy(), old.sigma.copy(), old.status.copy())
    others.status[:, k] = int(Status.MISSING)
    changed = [f]
    done = [0]

    def tick():
        done[0] += 1
        if progress is not None:
            progress(min(done[0], n_frames), n_frames)

    for step in (1, -1):
        agree = [0, None]  # frames in a row the new track agrees with the old one, and the first of them

        def stop(j, t, arr, step=step, agree=agree):
            if t == f:
                return False
            if t in keys_k:
                return True
            ok = (arr.status[t, j] == Status.TRACKED and old.status[t, j] in CONFIDENT
                  and math.dist(arr.xy[t, j], old.xy[t, j]) <= s.fb_tolerance_px)
            agree[0] = agree[0] + 1 if ok else 0
            agree[1] = (t if agree[0] == 1 else agree[1]) if ok else None
            return agree[0] >= 2

        part = _run_pass(frames, {k: keys_k}, start=f, step=step, shape=shape, settings=s, other=others,
                         stop=stop, skipped=skipped, tick=tick)
        kept_from = agree[1] if agree[0] >= 2 else None  # the old samples it agreed with stay as they were
        t = f + step
        while (0 <= t < n_frames and t not in keys_k and t != kept_from
               and part.status[t, k] != Status.MISSING):
            new.store(t, k, part.status[t, k], part.xy[t, k], part.score[t, k], part.sigma[t, k])
            changed.append(t)
            t += step
    redo = _Arrays(new.xy, new.score, new.sigma, new.status.copy())
    redo.status[[t for t in range(n_frames) if t not in changed], :] = int(Status.MISSING)
    redo.status[:, [j for j in range(result.n_landmarks) if j != k]] = int(Status.MISSING)
    _refine(frames, redo, {k: keys_k}, s, shape, skipped, frames_to_do=changed)
    gap = result.fb_gap_px.copy()
    gap[changed, k] = np.nan
    return _result(new, gap, skipped)
