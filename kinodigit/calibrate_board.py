"""``kinodigit calibrate TRIAL --method board``: every camera of a trial from a board filmed by all of them.

The board's images are in ``TRIAL/calibration/board/<camera>/`` (an image
folder) or ``TRIAL/calibration/board/<camera>.<ext>`` (a video), one per
camera of ``trial.toml``; frame ``t`` of every camera is the same instant,
counted as the trial's frames are (the ``t``-th image in the order of the
numbers in the file names, a dropped frame keeping its place; a video's
``t``-th frame). :func:`detect_board_frames` finds the board in every
``step``-th frame of every camera (one process per camera),
:func:`board_calibration` selects the frames, calibrates the rig
(``calib.calibrate_board_rig``: lenses, poses, bundle adjustment, views
rejected by their residuals), puts it in the world frame
(:func:`kinodigit.calibrate_world.place_rig`, or the board lying on the
ground in ``ground_frame``) and measures it
(``calib.board_spacing_check``: corners triangulated through the result,
their neighbours' distances against the square).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from calib import (
    BoardSpec,
    CalibrationError,
    board_spacing_check,
    board_views_array,
    calibrate_board_rig,
    detect_board,
)

from .calibrate import CameraReport, TrialCalibration
from .calibrate_world import place_rig, world_notes
from .trial import TrialError

__all__ = ["BOARD_DIR", "BoardDetections", "board_calibration", "camera_frames", "detect_board_frames"]

#: Where the board's frames are, relative to the trial folder.
BOARD_DIR = Path("calibration") / "board"
#: Frames examined per camera at most unless a step is given (every ``ceil(n / this)``-th frame).
MAX_EXAMINED = 300
#: Frames given to the rig's bundle adjustment at most (those seen by the most cameras, spread over the recording).
MAX_FRAMES = 150


def camera_frames(base: Path, camera: str) -> Path:
    """The folder ``base/<camera>/`` or the one video ``base/<camera>.<ext>`` of a camera.

    Raises
    ------
    TrialError
        Neither, or several videos of that name.
    """
    from vision import IMAGE_SUFFIXES

    folder = base / camera
    if folder.is_dir():
        return folder
    videos = sorted(p for p in base.glob(f"{camera}.*") if p.is_file() and p.suffix.lower() not in IMAGE_SUFFIXES)
    if len(videos) == 1:
        return videos[0]
    if videos:
        raise TrialError(f"{base}: several videos of camera {camera!r} ({', '.join(p.name for p in videos)}); "
                         "keep one")
    raise TrialError(f"{base}: no folder {camera}/ or video {camera}.<ext> for camera {camera!r} (expected one per "
                     "camera of trial.toml)")


@dataclass(frozen=True)
class BoardDetections:
    """The board found in the frames of every camera.

    Parameters
    ----------
    corners_px : (C, F, N, 2) float, px
        By corner id, NaN where not found.
    frames : (F,) int
        The frame index of each examined frame.
    image_sizes : tuple of (int, int)
    detectors : (C, F) str
        Which detector found the board (``""`` where none did).
    frame_names : tuple of tuple of str
        Each camera's name for each examined frame (its file name, or ``frame t``).
    step : int
        Every ``step``-th frame was examined.
    """

    corners_px: np.ndarray
    frames: np.ndarray
    image_sizes: tuple
    detectors: np.ndarray
    frame_names: tuple
    step: int


def _detect_camera(path: str, camera: str, board: BoardSpec, step: int, limit: int | None = None):
    """Worker: the board in every ``step``-th frame of one camera (the first ``limit`` of them):
    (size, indices, views, detectors, names)."""
    from vision import FrameError, open_frames

    src = open_frames(path, camera=camera)
    try:
        n = len(src)
        views, detectors, names, indices = [], [], [], list(range(0, n, step))[:limit]
        slots = getattr(src, "slots", None)
        for i in indices:
            names.append(slots[i].name if slots is not None and slots[i] is not None else f"frame {i}")
            try:
                frame = src[i]
            except FrameError:
                views.append(None)
                detectors.append("")
                continue
            grey = np.clip(np.rint(frame * 255.0), 0, 255).astype(np.uint8)
            v = detect_board(grey, board)
            views.append(v)
            detectors.append("" if v is None else v.detector)
        return tuple(src.image_size), indices, views, detectors, names
    finally:
        src.close()


def detect_board_frames(folder, spec, board: BoardSpec, *, step: int | None = None, workers: int | None = None,
                        progress=None) -> BoardDetections:
    """Find ``board`` in the board frames of every camera of a trial (module docstring).

    Parameters
    ----------
    folder : path
    spec : TrialSpec
    board : BoardSpec
    step : int, optional
        Examine every ``step``-th frame (default: all of them, or every
        ``ceil(n / MAX_EXAMINED)``-th of a longer recording).
    workers : int, optional
        Processes finding the board (default: one per camera, up to the CPUs).
    progress : callable (stage, done, total), optional

    Raises
    ------
    TrialError
        A camera's board frames are missing, or the board is never found in a camera.
    vision.FrameError
        Frames that cannot be read.
    """
    from vision import open_frames

    folder = Path(folder)
    base = folder / BOARD_DIR
    if not base.is_dir():
        raise TrialError(f"{base}: no such folder (method board expects {BOARD_DIR}/<camera>/ or "
                         f"{BOARD_DIR}/<camera>.<video> for every camera)")
    paths = [camera_frames(base, c.name) for c in spec.cameras]
    lengths = []
    for p, c in zip(paths, spec.cameras):
        src = open_frames(p, camera=c.name)
        lengths.append(len(src))
        src.close()
    if step is None:
        step = max(1, math.ceil(max(lengths) / MAX_EXAMINED))
    if isinstance(step, bool) or not isinstance(step, int) or step < 1:
        raise TrialError(f"board step: expected a positive number of frames, got {step!r}")
    jobs = [(str(p), c.name, board, step) for p, c in zip(paths, spec.cameras)]
    n_workers = min(len(jobs), workers or os.cpu_count() or 1)
    if n_workers > 1:
        from vision.multiview import process_pool

        with process_pool(n_workers) as pool:
            futures = [pool.submit(_detect_camera, *j) for j in jobs]
            results = []
            for k, f in enumerate(futures):
                results.append(f.result())
                if progress is not None:
                    progress("board", k + 1, len(jobs))
    else:
        results = []
        for k, j in enumerate(jobs):
            results.append(_detect_camera(*j))
            if progress is not None:
                progress("board", k + 1, len(jobs))
    F = max(len(r[1]) for r in results)
    frames = np.arange(F) * step
    C = len(results)
    views = [list(r[2]) + [None] * (F - len(r[2])) for r in results]
    corners = board_views_array(views, board.n_corners)
    detectors = np.array([list(r[3]) + [""] * (F - len(r[3])) for r in results], dtype=object)
    names = tuple(tuple(r[4]) + tuple(f"frame {int(t)}" for t in frames[len(r[4]):]) for r in results)
    for c in range(C):
        if not np.isfinite(corners[c]).any():
            hint = _legacy_hint(paths[c], spec.cameras[c].name, board, step) or (
                "check the board specification: checkerboards count inner corners, ChArUco boards squares; the "
                "dictionary; the legacy flag")
            raise TrialError(f"{paths[c]}: camera {spec.cameras[c].name!r}: the board {board} was never found in "
                             f"{len(results[c][1])} frames ({hint})")
    return BoardDetections(corners, frames, tuple(r[0] for r in results), detectors, names, step)


def _legacy_hint(path, camera: str, board: BoardSpec, step: int, n_try: int = 20) -> str | None:
    """Where a ChArUco board is never found: whether the other layout (OpenCV's legacy flag) finds it."""
    if board.kind != "charuco":
        return None
    other = dataclasses.replace(board, legacy=not board.legacy)
    _, _, views, _, _ = _detect_camera(str(path), camera, other, step, limit=n_try)
    if any(v is not None for v in views):
        return f"it is found as {other}: the board was made with the {'legacy' if other.legacy else 'current'} layout"
    return None


def _select_frames(seen: np.ndarray, max_frames: int) -> np.ndarray:
    """Indices of at most ``max_frames`` frames with a view: those seen by the most cameras first, spread in time."""
    n = seen.sum(axis=0)
    idx = np.nonzero(n > 0)[0]
    if len(idx) <= max_frames:
        return idx
    chosen: list[int] = []
    for k in sorted(set(n[idx]), reverse=True):
        group = idx[n[idx] == k]
        room = max_frames - len(chosen)
        if room <= 0:
            break
        take = group if len(group) <= room else group[np.linspace(0, len(group) - 1, room).round().astype(int)]
        chosen += [int(g) for g in take]
    return np.array(sorted(chosen))


def _ground_frame(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World frame of a board lying on the ground: origin at its corner 0, ``x`` along its rows, ``z`` up."""
    Rb = Rotation.from_rotvec(pose[:3]).as_matrix()
    flip = np.diag([1.0, -1.0, -1.0])  # the board's z points into the board, down into the floor
    R = flip @ Rb.T
    return R, -R @ pose[3:]


def board_calibration(folder, spec, board: BoardSpec, *, lenses=None, distortion: str = "auto",
                      fix_principal_point: bool = False, fix_aspect_ratio: bool = False, step: int | None = None,
                      max_frames: int = MAX_FRAMES, ground_frame: int | None = None, circle_diameter_m: float = 2.135,
                      rim_image: str = "auto", workers: int | None = None, progress=None) -> TrialCalibration:
    """Calibrate every camera of a trial from its board frames (module docstring).

    Parameters
    ----------
    folder : path
    spec : TrialSpec
    board : BoardSpec
        Refused if it is a checkerboard that looks the same after a half turn.
    lenses : dict camera name -> Camera, optional
        Known lenses (held); the others are estimated.
    distortion, fix_principal_point, fix_aspect_ratio
        As ``calib.calibrate_board_rig``.
    step : int, optional
        Examine every ``step``-th frame.
    max_frames : int
        Frames given to the bundle adjustment at most.
    ground_frame : int, optional
        A frame in which the board lies on the ground: the world frame is the
        board's there (origin at its corner 0, ``z`` up).
    circle_diameter_m, rim_image
        For a world frame from the throwing circle.
    workers : int, optional
    progress : callable, optional

    Returns
    -------
    TrialCalibration

    Raises
    ------
    TrialError
        Bad input, naming the file, camera or frame.
    """
    folder = Path(folder)
    if board.symmetric:
        raise TrialError(f"board {board}: a {board.cols}x{board.rows} checkerboard looks the same after a half turn, "
                         "so its corners cannot be numbered alike in every camera; use one with an odd and an even "
                         "count (e.g. 9x6) or a ChArUco board")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 3:
        raise TrialError(f"max_frames: expected an integer >= 3, got {max_frames!r}")
    det = detect_board_frames(folder, spec, board, step=step, workers=workers, progress=progress)
    names = [c.name for c in spec.cameras]
    lenses = dict(lenses or {})
    given = [lenses.get(n) for n in names]
    seen = np.isfinite(det.corners_px).all(axis=-1).sum(axis=-1) >= 6
    keep = _select_frames(seen, max_frames)
    if ground_frame is not None:
        gi = np.nonzero(det.frames == ground_frame)[0]
        if not gi.size:
            raise TrialError(f"ground_frame: frame {ground_frame} was not examined (every {det.step}-th frame was; "
                             "choose one of those or give a step)")
        if not seen[:, gi[0]].any():
            raise TrialError(f"ground_frame: the board is not found in frame {ground_frame} by any camera")
        keep = np.union1d(keep, gi)
    try:
        rig = calibrate_board_rig(det.corners_px[:, keep], board.object_points_m, image_sizes=det.image_sizes,
                                  names=names, intrinsics=given, distortion=distortion,
                                  fix_principal_point=fix_principal_point, fix_aspect_ratio=fix_aspect_ratio)
    except CalibrationError as exc:
        raise TrialError(f"{folder / BOARD_DIR}: {exc}") from None
    frames = det.frames[keep]
    ground = None
    if ground_frame is not None:
        k = int(np.nonzero(frames == ground_frame)[0][0])
        if not np.all(np.isfinite(rig.board_poses[k])):
            raise TrialError(f"ground_frame: every view of frame {ground_frame} was rejected by its residuals")
        R, t = _ground_frame(rig.board_poses[k])
        ground = (R, t, {"source": f"the board on the ground in frame {ground_frame}"})
    cams, world, warnings = place_rig(folder, spec, rig.cameras, circle_diameter_m=circle_diameter_m,
                                      rim_image=rim_image, ground=ground,
                                      own_frame=f"the board in frame {int(frames[rig.reference_frame])} "
                                                "(origin at its corner 0, z into the board)")
    spacing = board_spacing_check(det.corners_px[:, keep], cams, neighbour_pairs=board.neighbour_pairs,
                                  square_m=board.square_m)
    reports, views = [], []
    for c, cam in enumerate(cams):
        found = seen[c, keep]
        lens = rig.lens_fits[c]
        fig = {"board": str(board), "distortion_model": rig.models[c], "views_found": int(seen[c].sum()),
               "views_used": int(rig.used[c].sum()), "views_rejected": int(rig.rejected[c].sum()),
               "classic_detector_views": int((det.detectors[c] == "classic").sum())}
        if lens is not None:
            fig["single_camera_rms_px"] = lens.rms_px
        worst = sorted(((rig.view_rms_px[c, f], f) for f in range(len(keep)) if np.isfinite(rig.view_rms_px[c, f])),
                       reverse=True)[:3]
        fig["worst_views"] = ", ".join(f"{det.frame_names[c][keep[f]]} {v:.2f} px" for v, f in worst)
        for f in range(len(keep)):
            if found[f]:
                views.append({"camera": cam.name, "frame": int(frames[f]), "file": det.frame_names[c][keep[f]],
                              "corners": int(np.isfinite(det.corners_px[c, keep[f]]).all(axis=-1).sum()),
                              "rms_px": None if not np.isfinite(rig.view_rms_px[c, f]) else float(rig.view_rms_px[c, f]),
                              "used": bool(rig.used[c, f]), "rejected": bool(rig.rejected[c, f])})
        errs = np.linalg.norm(rig.residuals_px[c][np.isfinite(rig.residuals_px[c]).all(axis=-1)], axis=-1)
        reports.append(CameraReport(cam, "board", float(rig.rms_px[c]), (), errs, np.ones(len(errs), bool),
                                    None, {"board": fig}))
    worst = [{"camera": names[c], "frame": int(frames[f]), "file": det.frame_names[c][keep[f]], "rms_px": v,
              "rejected": bool(rig.rejected[c, f])} for c, f, v in rig.worst_views(5)]
    details = {"board": str(board), "frames_examined": int(len(det.frames)), "step": det.step,
               "frames_used": int(rig.used.any(axis=0).sum()), "reference_frame": int(frames[rig.reference_frame]),
               "world_frame": world, "spacing_check": spacing.figures(), "worst_views": worst, "views": views,
               "converged": rig.success}
    notes = [f"board {board}: {len(det.frames)} frames examined (step {det.step}), "
             f"{int(rig.used.any(axis=0).sum())} used, {int(rig.rejected.sum())} views rejected by their residuals",
             f"triangulation check: {spacing.n} neighbour spacings through the new cameras, mean "
             f"{spacing.mean_m:.6g} m (square {board.square_m:g} m, {spacing.scale_error_percent:+.3f} %), spread "
             f"{spacing.spread_percent:.3f} %, worst {spacing.max_error_percent:.3f} %",
             "worst views: " + ", ".join(f"{w['camera']} {w['file']} {w['rms_px']:.2f} px"
                                         + (" (rejected)" if w["rejected"] else "") for w in worst)]
    notes += world_notes(world)
    if not rig.success:
        warnings.append("the bundle adjustment stopped before converging (more frames, or check the views listed)")
    return TrialCalibration(folder, "board", tuple(cams), tuple(reports), tuple(warnings), details, tuple(notes))
