"""The end-to-end pipeline: trial folder in, ``out/`` files out.

:func:`run_trial` computes everything and writes nothing; :func:`write_outputs`
writes the results atomically. The CLI calls the two in turn, so a run that
fails at any stage leaves ``out/`` as it was.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from calib import (
    CalibrationFileError,
    Camera,
    Status,
    atomic_write_text,
    combine_status,
    read_calibration,
)
from kinematics import body_com, butterworth, central_difference, fill_gaps, load_segment_table, triangulate
from vision import FrameError, TrackerSettings, open_frames, track_camera

from .outputs import write_kinematics, write_points3d, write_tracks2d
from .trial import TrialError, TrialSpec, frames_path, read_seeds, read_trial, seeds_by_camera

__all__ = ["RunSettings", "RunResult", "load_trial_inputs", "run_trial", "reconstruct", "write_outputs", "INPUT_ERRORS"]

logger = logging.getLogger(__name__)

#: The exceptions that mean "the user's input is wrong" (the CLI exits 2 on them).
INPUT_ERRORS = (TrialError, FrameError, CalibrationFileError)


@dataclass(frozen=True)
class RunSettings:
    """Options of :func:`run_trial`.

    Parameters
    ----------
    cutoff_hz : float, Hz
        Cut-off of the zero-lag Butterworth low-pass applied to the 3-D
        trajectories (after the dual-pass correction, so this is the -3 dB
        frequency of the whole filter).
    max_gap : int, frames
        Longest run of missing 3-D samples that is filled by cubic
        interpolation before smoothing (0: no gap filling). Filled samples
        carry the status ``interpolated``.
    filter_order : int
        Order of each pass of the Butterworth filter.
    sex : {"male", "female"}
        Which de Leva (1996) segment parameters to use for the centre of mass.
    tracker : vision.TrackerSettings
    """

    cutoff_hz: float = 10.0
    max_gap: int = 10
    filter_order: int = 2
    sex: str = "male"
    tracker: TrackerSettings = field(default_factory=TrackerSettings)

    def __post_init__(self):
        if not (isinstance(self.cutoff_hz, (int, float)) and self.cutoff_hz > 0):
            raise ValueError(f"cutoff_hz: expected a positive frequency in Hz, got {self.cutoff_hz!r}")
        if isinstance(self.max_gap, bool) or not isinstance(self.max_gap, int) or self.max_gap < 0:
            raise ValueError(f"max_gap: expected a whole number of frames >= 0, got {self.max_gap!r}")
        if self.sex not in ("male", "female"):
            raise ValueError(f"sex: expected 'male' or 'female', got {self.sex!r}")


@dataclass(frozen=True)
class TrialInputs:
    """Everything read from a trial folder, validated."""

    folder: Path
    spec: TrialSpec
    cameras: tuple[Camera, ...]
    seeds: tuple
    frame_sources: tuple
    n_frames: int


@dataclass(frozen=True)
class RunResult:
    """All arrays of a run (shapes: C cameras, T frames, K landmarks)."""

    spec: TrialSpec
    cameras: tuple[Camera, ...]
    time_s: np.ndarray  # (T,)
    tracks_px: np.ndarray  # (C, T, K, 2)
    score: np.ndarray  # (C, T, K)
    sigma_px: np.ndarray  # (C, T, K)
    status2d: np.ndarray  # (C, T, K) int8
    raw_m: np.ndarray  # (T, K, 3) triangulated, or interpolated where status3d says so
    reproj_px: np.ndarray  # (T, K)
    ray_gap_m: np.ndarray  # (T, K)
    n_cameras: np.ndarray  # (T, K)
    status3d: np.ndarray  # (T, K) int8
    points_m: np.ndarray  # (T, K, 3) smoothed
    velocity_m_s: np.ndarray  # (T, K, 3)
    acceleration_m_s2: np.ndarray  # (T, K, 3)
    com_m: np.ndarray  # (T, 3)
    com_velocity_m_s: np.ndarray  # (T, 3)
    com_acceleration_m_s2: np.ndarray  # (T, 3)
    settings: RunSettings
    timings_s: dict
    notes: tuple[str, ...] = ()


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
            f"{calib_path}: no calibration for camera(s) {', '.join(missing)} named in trial.toml"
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
    seeds = read_seeds(folder, spec)
    for s in seeds:
        w, h = cameras[s.camera].image_size
        where = f"{folder / 'seeds.csv'}: line {s.line}: camera {spec.camera_names[s.camera]!r}"
        if s.frame >= n_frames:
            raise TrialError(f"{where}: frame {s.frame} does not exist (the camera has frames 0..{n_frames - 1})")
        if not (-0.5 <= s.x_px <= w - 0.5 and -0.5 <= s.y_px <= h - 0.5):
            raise TrialError(
                f"{where}: landmark {spec.landmarks[s.landmark]!r}: ({s.x_px}, {s.y_px}) px is outside "
                f"the {w}x{h} image (expected -0.5 <= x <= {w - 0.5}, -0.5 <= y <= {h - 0.5})"
            )
    return TrialInputs(folder, spec, cameras, seeds, tuple(sources), n_frames)


def run_trial(folder, *, settings: RunSettings | None = None, progress=None) -> RunResult:
    """Track, triangulate, smooth and compute the centre of mass of a trial.

    Parameters
    ----------
    folder : str or os.PathLike
        The trial folder (``docs/trial-format.md``).
    settings : RunSettings, optional
    progress : callable, optional
        ``progress(stage: str, done: int, total: int)``, called as work is done.

    Returns
    -------
    RunResult
        Nothing is written; see :func:`write_outputs`.
    """
    settings = settings or RunSettings()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    inputs = load_trial_inputs(folder)
    spec, cameras = inputs.spec, inputs.cameras
    T, K, C = inputs.n_frames, len(spec.landmarks), len(cameras)
    timings["read inputs"] = time.perf_counter() - t0

    per_cam = seeds_by_camera(inputs.seeds, C)
    tracks = np.full((C, T, K, 2), np.nan)
    score = np.full((C, T, K), np.nan)
    sigma = np.full((C, T, K), np.nan)
    status2d = np.full((C, T, K), int(Status.MISSING), dtype=np.int8)
    for c, frames in enumerate(inputs.frame_sources):
        t0 = time.perf_counter()
        cb = None
        if progress is not None:
            cb = (lambda name: (lambda done, total: progress(f"track {name}", done, total)))(cameras[c].name)
        result = track_camera(frames, per_cam[c], n_landmarks=K, settings=settings.tracker, progress=cb)
        tracks[c], score[c], sigma[c], status2d[c] = result.xy_px, result.score, result.sigma_px, result.status
        timings[f"track {cameras[c].name}"] = time.perf_counter() - t0

    recon = reconstruct(tracks, status2d, cameras, fps=spec.fps, landmarks=spec.landmarks, settings=settings)
    timings.update(recon.pop("timings_s"))
    return RunResult(
        spec=spec,
        cameras=cameras,
        tracks_px=tracks,
        score=score,
        sigma_px=sigma,
        status2d=status2d,
        settings=settings,
        timings_s=timings,
        **recon,
    )


def reconstruct(tracks_px, status2d, cameras, *, fps: float, landmarks, settings: RunSettings | None = None) -> dict:
    """The stages after tracking: triangulate, fill gaps, smooth, differentiate, centre of mass.

    Parameters
    ----------
    tracks_px : (C, T, K, 2) float, px
        Distorted image points per camera, NaN where missing.
    status2d : (C, T, K) int8
        Their provenance (``calib.Status``).
    cameras : sequence of calib.Camera
        In the order of axis 0.
    fps : float, frames/s
    landmarks : sequence of str
        Names of the ``K`` landmarks (the segment table refers to them).
    settings : RunSettings, optional

    Returns
    -------
    dict
        The :class:`RunResult` fields ``time_s, raw_m, reproj_px, ray_gap_m,
        n_cameras, status3d, points_m, velocity_m_s, acceleration_m_s2,
        com_m, com_velocity_m_s, com_acceleration_m_s2, notes`` and the
        stage wall times ``timings_s``.
    """
    settings = settings or RunSettings()
    tracks = np.asarray(tracks_px, dtype=float)
    if tracks.ndim != 4 or tracks.shape[-1] != 2 or tracks.shape[0] != len(cameras):
        raise ValueError(f"tracks_px: expected shape ({len(cameras)}, T, K, 2), got {tracks.shape}")
    C, T, K, _ = tracks.shape
    status2d = np.asarray(status2d)
    if status2d.shape != (C, T, K):
        raise ValueError(f"status2d: expected shape {(C, T, K)}, got {status2d.shape}")
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    tri = triangulate(tracks.reshape(C, T * K, 2), cameras)
    raw = tri.points_m.reshape(T, K, 3)
    seen = np.isfinite(tracks).all(axis=-1)
    status3d = combine_status(np.where(seen, status2d, np.int8(Status.MISSING)).astype(np.int8), axis=0)
    status3d = np.where(np.isfinite(raw).all(axis=-1), status3d, np.int8(Status.MISSING)).astype(np.int8)
    timings["triangulate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    filled, was_filled = fill_gaps(raw, max_gap=settings.max_gap)
    status3d = np.where(was_filled, np.int8(Status.INTERPOLATED), status3d).astype(np.int8)
    timings["fill gaps"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        smooth = butterworth(filled, fps=fps, cutoff_hz=settings.cutoff_hz, order=settings.filter_order)
    for w in caught:
        logger.warning("%s", w.message)
        notes.append(str(w.message))
    vel = central_difference(smooth, fps=fps, order=1)
    acc = central_difference(smooth, fps=fps, order=2)
    timings["smooth and differentiate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    table = load_segment_table(sex=settings.sex)
    com = body_com(smooth, tuple(landmarks), table)
    com_v = body_com(vel, tuple(landmarks), table)
    com_a = body_com(acc, tuple(landmarks), table)
    timings["centre of mass"] = time.perf_counter() - t0

    return dict(
        time_s=np.arange(T) / fps,
        raw_m=filled,
        reproj_px=tri.reproj_px.reshape(T, K),
        ray_gap_m=tri.ray_gap_m.reshape(T, K),
        n_cameras=tri.n_cameras.reshape(T, K),
        status3d=status3d,
        points_m=smooth,
        velocity_m_s=vel,
        acceleration_m_s2=acc,
        com_m=com,
        com_velocity_m_s=com_v,
        com_acceleration_m_s2=com_a,
        notes=tuple(notes),
        timings_s=timings,
    )


def write_outputs(folder, result: RunResult) -> list[Path]:
    """Write ``out/tracks2d.csv``, ``out/points3d.csv``, ``out/kinematics.csv`` and ``out/summary.json``."""
    out = Path(folder) / "out"
    out.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    paths = [
        write_tracks2d(out / "tracks2d.csv", result.spec, result.tracks_px, result.score, result.sigma_px,
                       result.status2d),
        write_points3d(
            out / "points3d.csv", result.spec, time_s=result.time_s, raw_m=result.raw_m,
            ray_gap_m=result.ray_gap_m, reproj_px=result.reproj_px, n_cameras=result.n_cameras,
            status=result.status3d, smooth_m=result.points_m, velocity_m_s=result.velocity_m_s,
            acceleration_m_s2=result.acceleration_m_s2,
        ),
    ]
    v, a = result.com_velocity_m_s, result.com_acceleration_m_s2
    columns = {
        "com_x_m": result.com_m[:, 0], "com_y_m": result.com_m[:, 1], "com_z_m": result.com_m[:, 2],
        "com_vx_m_s": v[:, 0], "com_vy_m_s": v[:, 1], "com_vz_m_s": v[:, 2],
        "com_speed_m_s": np.linalg.norm(v, axis=1),
        "com_ax_m_s2": a[:, 0], "com_ay_m_s2": a[:, 1], "com_az_m_s2": a[:, 2],
    }
    paths.append(write_kinematics(out / "kinematics.csv", time_s=result.time_s, columns=columns))
    timings = dict(result.timings_s)
    timings["write outputs"] = time.perf_counter() - t0
    s = result.settings
    summary = {
        "format_version": 1,
        "trial": result.spec.name,
        "n_frames": int(len(result.time_s)),
        "cameras": list(result.spec.camera_names),
        "settings": {
            "cutoff_hz": s.cutoff_hz,
            "max_gap": s.max_gap,
            "filter_order": s.filter_order,
            "sex": s.sex,
            "tracker": asdict(s.tracker),
        },
        "status_counts_2d": {
            st.label: int((result.status2d == st).sum()) for st in Status
        },
        "status_counts_3d": {
            st.label: int((result.status3d == st).sum()) for st in Status
        },
        "notes": list(result.notes),
        "timings_s": timings,
    }
    paths.append(atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str) + "\n"))
    return paths
