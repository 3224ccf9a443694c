"""Re-track one landmark of one camera from a click, and save the tracks that changed.

The review page's "re-track": :func:`retrack_click` runs
:func:`vision.retrack_camera` from a saved click and writes
``out/tracks2d.csv`` again with only that landmark's samples of that camera
replaced, read back just before writing, so two re-tracks of different
landmarks never undo each other.

Estimated clicks (a person's estimates of a landmark hidden there) are never
key frames: they are left out of the tracker's seeds, a re-track from one is
refused (:func:`retrack_origin`), and after re-tracking that camera's
estimates of the landmark are applied to the result
(:func:`vision.apply_estimates`), so the written tracks hold them with status
``estimated``.
"""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import numpy as np

from calib import Status
from vision import TrackerSettings, TrackResult, apply_estimates, retrack_camera

from ..tracks_io import read_tracks2d, write_tracks2d
from ..trial import TrialSpec

__all__ = ["retrack_click", "retrack_origin", "read_or_empty_tracks"]

_CODES = {"seeded": int(Status.SEEDED), "corrected": int(Status.CORRECTED)}  # the key frames


def read_or_empty_tracks(path: Path, spec: TrialSpec, n_frames: int):
    """``read_tracks2d`` of ``path``, or all-missing arrays when the file is not there yet."""
    if Path(path).exists():
        return read_tracks2d(path, spec, n_frames)
    C, K = len(spec.cameras), len(spec.landmarks)
    return (np.full((C, n_frames, K, 2), np.nan), np.full((C, n_frames, K), np.nan),
            np.full((C, n_frames, K), np.nan), np.full((C, n_frames, K), int(Status.MISSING), dtype=np.int8))


def retrack_origin(spec: TrialSpec, clicks, *, camera: int, landmark: int, frame: int):
    """The click a re-track of ``landmark`` in ``camera`` from ``frame`` starts from.

    Parameters
    ----------
    spec : TrialSpec
    clicks : mapping (camera, frame, landmark) -> Click
        The trial's saved clicks.
    camera, landmark, frame : int
        Indices into the trial.

    Returns
    -------
    Click
        A key frame (``"seeded"`` or ``"corrected"``).

    Raises
    ------
    KeyError
        No click there.
    ValueError
        The click is an estimate: never a key frame, so never a start.
    """
    where = f"landmark {spec.landmarks[landmark]!r} at frame {frame} in camera {spec.camera_names[camera]!r}"
    click = clicks.get((camera, frame, landmark))
    if click is None:
        raise KeyError(f"no click of {where} to re-track from")
    if click.status == "estimated":
        raise ValueError(f"the click of {where} is an estimate (the landmark is hidden there), never a key frame: "
                         "re-track from a click on a frame where it is visible")
    return click


def retrack_click(folder, spec: TrialSpec, frames, clicks, *, camera: int, landmark: int, frame: int,
                  settings: TrackerSettings | None = None, progress=None, write_lock=None) -> list[int]:
    """Re-track ``landmark`` in ``camera`` from its click at ``frame`` and save ``out/tracks2d.csv``.

    Parameters
    ----------
    folder : path
        The trial folder.
    spec : TrialSpec
    frames : FrameSource
        That camera's frames.
    clicks : mapping (camera, frame, landmark) -> Click
        The trial's saved clicks (:meth:`ReviewStore.clicks`); the click at
        ``(camera, frame, landmark)`` must be among them, and not an
        estimate (:func:`retrack_origin`). The camera's other clicks are the
        tracker's key frames, but for its estimates of ``landmark``, which
        are applied to the result.
    camera, landmark, frame : int
        Indices into the trial.
    settings : TrackerSettings, optional
        The tracker's settings (default ``TrackerSettings()``); its
        ``estimated_sigma_px`` is the estimates' sigma.
    progress : callable (done, total), optional
        Called as the frames are processed.
    write_lock : threading.Lock, optional
        Held while ``tracks2d.csv`` is read back, merged and written.

    Returns
    -------
    list of int
        The frames whose sample of that landmark and camera changed.

    Raises
    ------
    KeyError, ValueError
        As :func:`retrack_origin`.
    """
    click = retrack_origin(spec, clicks, camera=camera, landmark=landmark, frame=frame)
    settings = TrackerSettings() if settings is None else settings
    n_frames = len(frames)
    path = Path(folder) / "out" / "tracks2d.csv"
    xy, score, sigma, status = read_or_empty_tracks(path, spec, n_frames)
    current = TrackResult(xy[camera].copy(), score[camera].copy(), sigma[camera].copy(), status[camera].copy())
    seeds: dict[int, list] = {}
    estimates = []
    for (c, f, k), v in sorted(clicks.items()):
        if c != camera:
            continue
        if v.status == "estimated":
            if k == landmark:
                estimates.append((f, v.x_px, v.y_px))
        else:
            seeds.setdefault(k, []).append((f, v.x_px, v.y_px, _CODES[v.status]))
    new = retrack_camera(frames, current, seeds, landmark=landmark, frame=frame, xy_px=(click.x_px, click.y_px),
                         status=_CODES[click.status], settings=settings, progress=progress)
    if estimates:
        est = apply_estimates(new.xy_px, new.sigma_px, new.score, new.status, {landmark: estimates},
                              estimated_sigma_px=settings.estimated_sigma_px)
        new = dataclasses.replace(new, xy_px=est.xy_px, score=est.score, sigma_px=est.sigma_px, status=est.status)
    lock = write_lock if write_lock is not None else threading.Lock()
    with lock:
        xy, score, sigma, status = read_or_empty_tracks(path, spec, n_frames)  # as it is now
        old_xy, old_st = xy[camera, :, landmark].copy(), status[camera, :, landmark].copy()
        xy[camera, :, landmark] = new.xy_px[:, landmark]
        score[camera, :, landmark] = new.score[:, landmark]
        sigma[camera, :, landmark] = new.sigma_px[:, landmark]
        status[camera, :, landmark] = new.status[:, landmark]
        path.parent.mkdir(parents=True, exist_ok=True)
        write_tracks2d(path, spec, xy, score, sigma, status)
    same_xy = np.all((old_xy == new.xy_px[:, landmark]) | (np.isnan(old_xy) & np.isnan(new.xy_px[:, landmark])), axis=1)
    changed = ~same_xy | (old_st != new.status[:, landmark])
    return [int(t) for t in np.flatnonzero(changed)]
