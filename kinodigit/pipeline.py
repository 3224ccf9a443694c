"""The end-to-end pipeline: trial folder in, ``out/`` files out.

:func:`run_trial` computes everything and writes nothing; :func:`write_outputs`
writes the results atomically. The CLI calls the two in turn, so a run that
fails at any stage leaves ``out/`` as it was.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib import (
    CalibrationError,
    CalibrationFileError,
    Camera,
    Status,
    atomic_write_text,
    read_calibration,
)
from kinematics import BodyMap, map_body
from vision import FrameError, apply_estimates, open_frames
from vision.multiview import TrialTracks, track_summary, track_trial

from .alignment import (
    CameraRegistration,
    align_in_time,
    alignment_summary,
    common_times,
    register_inputs,
    registered_seeds,
    to_frame_coordinates,
    to_reference_coordinates,
)
from .reconstruct import (
    Reconstruction,
    reconstruct,
    reconstruction_summary,
    write_reconstruction,
)
from .settings import RunSettings, run_body, settings_to_dict
from .tracks_io import write_tracks2d, write_tracks2d_aligned
from .trial import (
    TrialError,
    TrialSpec,
    estimates_by_camera,
    frames_path,
    read_seeds,
    read_trial,
    seeds_by_camera,
)

__all__ = ["INPUT_ERRORS", "RunResult", "RunSettings", "apply_trial_estimates", "load_trial_inputs", "reconstruct",
           "run_trial", "trial_body", "write_outputs"]

logger = logging.getLogger(__name__)

#: The exceptions that mean "the user's input is wrong" (the CLI exits 2 on them).
INPUT_ERRORS = (TrialError, FrameError, CalibrationFileError, CalibrationError)


@dataclass(frozen=True)
class TrialInputs:
    """Everything read from a trial folder, validated."""

    folder: Path
    spec: TrialSpec
    cameras: tuple[Camera, ...]
    seeds: tuple
    frame_sources: tuple
    n_frames: int
    skipped: tuple[str, ...] = ()


@dataclass(frozen=True)
class RunResult:
    """All arrays of a run (shapes: C cameras, T frames, K landmarks, M common times).

    ``tracks_px`` are the samples as tracked, in each camera's own frames
    (``out/tracks2d.csv``); ``aligned_px`` the ones triangulated, in each
    camera's reference geometry at the common times ``time_s``
    (``out/tracks2d_aligned.csv``; ``kinodigit.alignment``).
    """

    spec: TrialSpec
    cameras: tuple[Camera, ...]
    tracks_px: np.ndarray  # (C, T, K, 2)
    score: np.ndarray  # (C, T, K)
    sigma_px: np.ndarray  # (C, T, K)
    status2d: np.ndarray  # (C, T, K) int8
    recon: Reconstruction
    settings: RunSettings
    timings_s: dict
    tracks: TrialTracks | None = None
    skipped: tuple[str, ...] = ()
    time_s: np.ndarray | None = None  # (M,)
    aligned_px: np.ndarray | None = None  # (C, M, K, 2)
    aligned_sigma_px: np.ndarray | None = None  # (C, M, K)
    aligned_status: np.ndarray | None = None  # (C, M, K) int8
    registrations: tuple[CameraRegistration, ...] = ()


def load_trial_inputs(folder) -> TrialInputs:
    """Read and cross-check every input of a trial; raise an ``INPUT_ERRORS`` error on the first fault."""
    folder = Path(folder)
    if not folder.is_dir():
        raise TrialError(f"{folder}: no such trial folder")
    spec = read_trial(folder)
    calib_path = folder / "calibration.toml"
    by_name = {c.name: c for c in read_calibration(calib_path)}
    missing = [n for n in spec.camera_names if n not in by_name]
    if missing:
        raise TrialError(
            f"{calib_path}: no calibration for camera(s) {', '.join(missing)} named in trial.toml "
            "(calibrate them with kinodigit calibrate, or give the cameras the same names in both files)"
        )
    cameras = tuple(by_name[n] for n in spec.camera_names)
    sources = []
    for src, cam in zip(spec.cameras, cameras):
        frames = open_frames(frames_path(folder, src))
        if tuple(frames.image_size) != tuple(cam.image_size):
            raise TrialError(
                f"{frames_path(folder, src)}: camera {cam.name!r}: frames are {frames.image_size[0]}x"
                f"{frames.image_size[1]} px but calibration.toml says {cam.image_size[0]}x{cam.image_size[1]}"
            )
        sources.append(frames)
    counts = [len(f) for f in sources]
    if len(set(counts)) != 1:
        detail = ", ".join(f"{n}: {c}" for n, c in zip(spec.camera_names, counts))
        raise TrialError(
            f"{folder / 'trial.toml'}: cameras have different numbers of frames ({detail}); "
            "synchronised cameras must have one frame per instant"
        )
    n_frames = counts[0]
    seeds, skipped = [], []
    for s in read_seeds(folder, spec):
        w, h = cameras[s.camera].image_size
        where = (f"{folder / 'seeds.csv'}: line {s.line}: camera {spec.camera_names[s.camera]!r}, frame {s.frame}, "
                 f"landmark {spec.landmarks[s.landmark]!r}")
        if s.frame >= n_frames:
            skipped.append(f"{where}: seed skipped: the frame does not exist (the camera has frames 0..{n_frames - 1})")
        elif not (-0.5 <= s.x_px <= w - 0.5 and -0.5 <= s.y_px <= h - 0.5):
            skipped.append(f"{where}: seed skipped: ({s.x_px}, {s.y_px}) px is outside the {w}x{h} image "
                           f"(expected -0.5 <= x <= {w - 0.5}, -0.5 <= y <= {h - 0.5})")
        else:
            seeds.append(s)
    for msg in skipped:
        logger.warning("%s", msg)
    return TrialInputs(folder, spec, cameras, tuple(seeds), tuple(sources), n_frames, tuple(skipped))


def trial_body(spec: TrialSpec, settings: RunSettings | None = None) -> BodyMap:
    """The trial's ``[body]`` (with the run's ``segment_model`` and ``sex`` where set), resolved against its landmarks."""
    return map_body(run_body(spec.body, settings or RunSettings()), spec.landmarks)


def track_inputs(inputs: TrialInputs, *, settings: RunSettings | None = None, workers: int | None = None,
                 resume: bool = True, progress=None, registrations=None) -> TrialTracks:
    """Track every camera of a loaded trial (:func:`vision.multiview.track_trial`).

    The body's rigid pairs in the trial's names (:func:`trial_body`) drive
    the rigid tests; with ``[body] model = "none"`` there are none. A camera
    whose frames move (:func:`kinodigit.alignment.register_inputs`, run here
    unless ``registrations`` are given) is tracked in its registered frames,
    from its seeds mapped into them; the tracks returned are in every
    camera's own frames either way. The estimated clicks (a person's
    estimates of hidden landmarks) are not tracked from; they are applied
    to the tracks afterwards (:func:`apply_trial_estimates`).
    """
    spec = inputs.spec
    settings = spec.settings if settings is None else settings
    if registrations is None:
        registrations = register_inputs(inputs, settings=settings, progress=progress)
    seeds = registered_seeds(inputs.seeds, registrations)
    per_cam = seeds_by_camera(seeds, len(inputs.cameras))
    tracks = track_trial([r.frames for r in registrations], inputs.cameras, per_cam,
                         n_landmarks=len(spec.landmarks), out_dir=inputs.folder / "out", fps=spec.fps,
                         settings=settings.tracking, rigid=trial_body(spec, settings).rigid_bounds, workers=workers,
                         resume=resume, progress=progress)
    if any(r.applied for r in registrations):
        tracks = dataclasses.replace(tracks, xy_px=to_frame_coordinates(tracks.xy_px, registrations))
    return apply_trial_estimates(tracks, inputs.seeds, spec, estimated_sigma_px=settings.tracking.template.estimated_sigma_px)


def apply_trial_estimates(tracks: TrialTracks, seeds, spec: TrialSpec, *, estimated_sigma_px: float) -> TrialTracks:
    """Every camera's tracks with the trial's estimated clicks applied (:func:`vision.apply_estimates`).

    A tracked run that disagrees with an estimate is flagged, and said so in
    ``skipped`` (naming the camera, landmark, frames and distance).
    """
    per_cam = estimates_by_camera(seeds, tracks.status.shape[0])
    if not any(per_cam):
        return tracks
    xy, sigma, score = tracks.xy_px.copy(), tracks.sigma_px.copy(), tracks.score.copy()
    status, flagged = tracks.status.copy(), tracks.flagged.copy()
    notes = []
    for c, est in enumerate(per_cam):
        if not est:
            continue
        out = apply_estimates(xy[c], sigma[c], score[c], status[c], est, estimated_sigma_px=estimated_sigma_px)
        xy[c], sigma[c], score[c], status[c] = out.xy_px, out.sigma_px, out.score, out.status
        flagged[c] = (flagged[c] | out.flagged) & (out.status != Status.ESTIMATED)
        for cut in out.cuts:
            notes.append(f"camera {spec.camera_names[c]}: landmark {spec.landmarks[cut.landmark]}: frames "
                         f"{cut.first}-{cut.last} flagged: the tracked run is {cut.distance_px:.1f} px from the "
                         f"estimate at frame {cut.frame}")
            logger.warning("%s", notes[-1])
    return dataclasses.replace(tracks, xy_px=xy, sigma_px=sigma, score=score, status=status, flagged=flagged,
                               skipped=tuple(tracks.skipped) + tuple(notes))


def run_trial(folder, *, settings: RunSettings | None = None, progress=None, workers: int | None = None,
              resume: bool = True) -> RunResult:
    """Track, triangulate, smooth and compute the centre of mass of a trial.

    Parameters
    ----------
    folder : str or os.PathLike
        The trial folder (``docs/trial-format.md``).
    settings : RunSettings, optional
        The settings tree (default: the trial's own, ``trial.toml``'s
        ``[settings]`` on top of the defaults).
    progress : callable, optional
        ``progress(stage: str, done: int, total: int)``, called as work is done.
    workers : int, optional
        Processes tracking cameras at once (default: one per camera, up to the CPUs).
    resume : bool
        Reuse the per-camera tracking results an interrupted run saved under
        ``out/.tracking/`` (only where their inputs are unchanged).

    Returns
    -------
    RunResult
        Nothing is written in ``out/`` but the tracking checkpoints and the
        frame cache; see :func:`write_outputs`.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    inputs = load_trial_inputs(folder)
    spec, cameras = inputs.spec, inputs.cameras
    settings = spec.settings if settings is None else settings
    release = settings.body.release_landmark
    if release and release not in spec.landmarks:
        raise TrialError(f"{inputs.folder / 'trial.toml'}: release landmark {release!r} is not "
                         f"among the trial's landmarks (expected one of {', '.join(spec.landmarks)})")
    timings["read inputs"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    registrations = register_inputs(inputs, settings=settings, progress=progress)
    timings["register frames"] = time.perf_counter() - t0
    tracks = track_inputs(inputs, settings=settings, workers=workers, resume=resume, progress=progress,
                          registrations=registrations)
    timings.update(tracks.timings_s)
    # flagged (predicted) and lost samples are the tracker's guesses: only vouched-for ones go into 3-D,
    # in each camera's reference geometry, at the trial's common times
    t0 = time.perf_counter()
    xy_ref, sigma_ref = to_reference_coordinates(tracks.xy_px, tracks.sigma_px, registrations)
    times = common_times(spec, inputs.n_frames)
    aligned, aligned_sigma, aligned_status = align_in_time(xy_ref, sigma_ref, tracks.status, spec, times)
    timings["align in time"] = time.perf_counter() - t0
    recon = reconstruct(aligned, aligned_status, cameras, fps=spec.fps, landmarks=spec.landmarks, settings=settings,
                        sigma_px=aligned_sigma, body=spec.body, start_s=float(times[0]))
    timings.update(recon.timings_s)
    return RunResult(
        spec=spec,
        cameras=cameras,
        tracks_px=tracks.xy_px,
        score=tracks.score,
        sigma_px=tracks.sigma_px,
        status2d=tracks.status,
        recon=recon,
        settings=settings,
        timings_s=timings,
        tracks=tracks,
        skipped=inputs.skipped + tracks.skipped,
        time_s=times,
        aligned_px=aligned,
        aligned_sigma_px=aligned_sigma,
        aligned_status=aligned_status,
        registrations=registrations,
    )


def write_outputs(folder, result: RunResult) -> list[Path]:
    """Write ``out/tracks2d.csv``, ``out/tracks2d_aligned.csv``, ``out/points3d.csv``, ``out/kinematics.csv``, ``out/summary.json``."""
    out = Path(folder) / "out"
    out.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    paths = [
        write_tracks2d(out / "tracks2d.csv", result.spec, result.tracks_px, result.score, result.sigma_px,
                       result.status2d),
    ]
    if result.aligned_px is not None:
        paths.append(write_tracks2d_aligned(out / "tracks2d_aligned.csv", result.spec, result.time_s,
                                            result.aligned_px, result.aligned_sigma_px, result.aligned_status))
    paths += write_reconstruction(out, result.spec, result.recon)
    timings = dict(result.timings_s)
    timings["write outputs"] = time.perf_counter() - t0
    s = result.settings
    summary = {
        "format_version": 1,
        "trial": result.spec.name,
        "n_frames": int(result.tracks_px.shape[1]),
        "cameras": list(result.spec.camera_names),
        "settings": settings_to_dict(s),
        "status_counts_2d": {
            st.label: int((result.status2d == st).sum()) for st in Status
        },
        **reconstruction_summary(result.recon),
        "alignment": (alignment_summary(result.registrations, result.spec, result.time_s)
                      if result.time_s is not None else None),
        "tracking": (track_summary(result.tracks, result.spec.camera_names, result.spec.landmarks)
                     if result.tracks is not None else None),
        "skipped": list(result.skipped),
        "timings_s": timings,
    }
    paths.append(atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str) + "\n"))
    return paths
