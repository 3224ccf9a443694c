"""``kinodigit calibrate TRIAL --method wand --wand-m LENGTH``: a trial's camera poses from a wand.

Input layout (``docs/trial-format.md``):

* ``TRIAL/calibration/wand/<camera>/`` (image folder) or
  ``TRIAL/calibration/wand/<camera>.<ext>`` (video): the wand waved through
  the volume, one per camera, frame ``t`` the same instant in every camera;
* ``TRIAL/calibration/wand_points.csv`` (``camera,frame,end,x_px,y_px``):
  the two ends ``a`` and ``b`` found in those frames (from another tool, or a
  previous run), used as they are if present; else
* ``TRIAL/calibration/wand_seeds.csv`` (the same columns): clicks on the two
  markers in one or more frames of each camera, from which
  ``vision.track_camera`` tracks them through every frame (its seeded,
  corrected and tracked samples are used).

The lenses are known: ``--lens`` files, else the present ``calibration.toml``.
``calib.calibrate_wand`` poses the cameras (essential matrix, ray bundle,
bundle adjustment, scale from the wand; the spread of its measured length is
the check) and :func:`kinodigit.calibrate_world.place_rig` gives the rig a
floor (the throwing circle, ``calibration/floor_clicks.csv`` or control points).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from calib import CalibrationError, Status, calibrate_wand, vouched

from .calibrate import CameraReport, TrialCalibration
from .calibrate_board import camera_frames
from .calibrate_world import place_rig, world_notes
from .trial import TrialError, read_csv_rows

__all__ = ["WAND_DIR", "WAND_POINTS_FILE", "WAND_SEEDS_FILE", "WAND_ENDS", "read_wand_csv", "wand_calibration"]

WAND_DIR = Path("calibration") / "wand"
WAND_POINTS_FILE = Path("calibration") / "wand_points.csv"
WAND_SEEDS_FILE = Path("calibration") / "wand_seeds.csv"
#: The names of the wand's two ends, in the order of the end axis.
WAND_ENDS = ("a", "b")
#: The template tracker's search and gate for a wand: it is waved faster than a body moves (10-20 px a frame
#: is usual), and its two markers are alone in the image.
WAND_SEARCH_PX = 20.0
_COLUMNS = ("camera", "frame", "end", "x_px", "y_px")


def read_wand_csv(path: Path, names, n_frames=None) -> np.ndarray:
    """``wand_points.csv`` or ``wand_seeds.csv`` as ``(C, T, 2, 2)`` px (NaN where not given).

    ``T`` is ``n_frames`` (per camera: the frames a camera has) or one more than
    the largest frame given.

    Raises
    ------
    TrialError
        A missing column, an unknown camera or end, a frame that is not a
        whole number in range, a number that is not finite, or a sample given
        twice (the message names the file and line).
    """
    rows = read_csv_rows(path, _COLUMNS)
    index = {n: i for i, n in enumerate(names)}
    parsed = []
    for line, row in rows:
        where = f"{path}: line {line}"
        cam = row["camera"]
        if cam not in index:
            raise TrialError(f"{where}: camera {cam!r} is not in trial.toml (expected one of {', '.join(names)})")
        if row["end"] not in WAND_ENDS:
            raise TrialError(f"{where}: end: expected a or b (the wand's two markers), got {row['end']!r}")
        try:
            frame = int(row["frame"])
        except ValueError:
            raise TrialError(f"{where}: frame: expected a whole number, got {row['frame']!r}") from None
        if frame < 0 or (n_frames is not None and frame >= n_frames[index[cam]]):
            top = "" if n_frames is None else f"..{n_frames[index[cam]] - 1}"
            raise TrialError(f"{where}: camera {cam!r}: frame {frame} is not a frame index 0{top}")
        try:
            x, y = float(row["x_px"]), float(row["y_px"])
        except ValueError:
            raise TrialError(f"{where}: x_px, y_px: expected numbers, got {row['x_px']!r}, {row['y_px']!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise TrialError(f"{where}: x_px, y_px: expected finite numbers, got {row['x_px']!r}, {row['y_px']!r}")
        parsed.append((where, index[cam], frame, WAND_ENDS.index(row["end"]), x, y))
    T = max(n_frames) if n_frames is not None else 1 + max((p[2] for p in parsed), default=-1)
    out = np.full((len(names), max(T, 0), 2, 2), np.nan)
    for where, c, t, e, x, y in parsed:
        if np.isfinite(out[c, t, e]).all():
            raise TrialError(f"{where}: camera {names[c]!r}, frame {t}, end {WAND_ENDS[e]}: given twice")
        out[c, t, e] = (x, y)
    return out


def _track(folder: Path, spec, seeds: np.ndarray, progress=None) -> tuple[np.ndarray, list[str]]:
    """Track the wand's ends from their seeds in every camera; the vouched-for samples, ``(C, T, 2, 2)`` px."""
    from vision import CachedFrames, TrackerSettings, open_frames, track_camera

    base = folder / WAND_DIR
    out, skipped = [], []
    for c, src in enumerate(spec.cameras):
        keys = {e: [(t, *seeds[c, t, e]) for t in range(seeds.shape[1]) if np.isfinite(seeds[c, t, e]).all()]
                for e in range(2)}
        keys = {e: k for e, k in keys.items() if k}
        if len(keys) < 2:
            raise TrialError(f"{folder / WAND_SEEDS_FILE}: camera {src.name!r}: expected clicks on both wand ends "
                             f"(a and b), got {', '.join(WAND_ENDS[e] for e in keys) or 'none'}")
        frames = CachedFrames(open_frames(camera_frames(base, src.name), camera=src.name))
        try:
            res = track_camera(frames, keys, n_landmarks=2,
                               settings=TrackerSettings(max_jump_px=WAND_SEARCH_PX, search_radius_px=int(WAND_SEARCH_PX)))
        finally:
            frames.close()
        skipped += [f"camera {src.name}: {m}" for m in res.skipped]
        good = vouched(res.status)
        out.append(np.where(good[..., None], res.xy_px, np.nan))
        if progress is not None:
            progress("wand", c + 1, len(spec.cameras))
    T = max(o.shape[0] for o in out)
    full = np.full((len(out), T, 2, 2), np.nan)
    for c, o in enumerate(out):
        full[c, :o.shape[0]] = o
    return full, skipped


def wand_calibration(folder, spec, intrinsics: dict, *, wand_m: float, circle_diameter_m: float = 2.135,
                     rim_image: str = "auto", progress=None) -> TrialCalibration:
    """Pose every camera of a trial from its wand frames (module docstring).

    Parameters
    ----------
    folder : path
    spec : TrialSpec
    intrinsics : dict camera name -> Camera
        Every camera's lens.
    wand_m : float, m
        Distance between the centres of the wand's two markers.
    circle_diameter_m, rim_image
        For a world frame from the throwing circle.
    progress : callable, optional

    Returns
    -------
    TrialCalibration

    Raises
    ------
    TrialError
        Missing inputs or lenses, bad CSV rows, or a calibration that fails (naming the file and camera).
    """
    folder = Path(folder)
    names = [c.name for c in spec.cameras]
    lacking = [n for n in names if n not in intrinsics]
    if lacking:
        raise TrialError(f"method wand needs the lenses of cameras {', '.join(lacking)} (give --lens FILE from "
                         "kinodigit calibrate-lens, or a calibration.toml with them)")
    if not (isinstance(wand_m, (int, float)) and math.isfinite(wand_m) and wand_m > 0):
        raise TrialError(f"--wand-m: expected the distance between the wand's marker centres in metres, got {wand_m!r}")
    points_file, seeds_file = folder / WAND_POINTS_FILE, folder / WAND_SEEDS_FILE
    skipped: list[str] = []
    if points_file.is_file():
        points = read_wand_csv(points_file, names)
        source = str(points_file)
    elif seeds_file.is_file():
        from vision import open_frames

        base = folder / WAND_DIR
        if not base.is_dir():
            raise TrialError(f"{base}: no such folder (the wand's frames: {WAND_DIR}/<camera>/ or <camera>.<video>)")
        lengths = []
        for src in spec.cameras:
            f = open_frames(camera_frames(base, src.name), camera=src.name)
            lengths.append(len(f))
            f.close()
        seeds = read_wand_csv(seeds_file, names, n_frames=lengths)
        points, skipped = _track(folder, spec, seeds, progress)
        source = f"tracked from {seeds_file}"
    else:
        raise TrialError(f"{points_file}: no such file, nor {seeds_file} (method wand needs the wand's ends: tracked, "
                         f"or clicked once per camera in {WAND_SEEDS_FILE} with its frames in {WAND_DIR}/)")
    try:
        rig = calibrate_wand(points, [intrinsics[n] for n in names], wand_m=float(wand_m))
    except CalibrationError as exc:
        raise TrialError(f"{source}: {exc}") from None
    cams, world, warnings = place_rig(folder, spec, rig.cameras, circle_diameter_m=circle_diameter_m,
                                      rim_image=rim_image, own_frame=f"camera {names[0]}'s (z along its optical axis)")
    warnings = list(warnings) + [f"wand: skipped {m}" for m in skipped]
    spread = rig.length_spread_percent
    if spread > 1.0:
        warnings.append(f"wand: its measured length varies by {spread:.2f} % (std/mean) over {rig.n_frames} frames; "
                        "check the tracking and that both markers are the same ends in every camera")
    reports = []
    for c, cam in enumerate(cams):
        err = np.linalg.norm(rig.residuals_px[c].reshape(-1, 2), axis=1)
        err = err[np.isfinite(err)]
        fig = {"observations_used": int(rig.used[c].sum()), "observations_rejected": int(rig.rejected[c].sum()),
               "rms_px": float(rig.rms_px[c])}
        reports.append(CameraReport(cam, "wand", float(rig.rms_px[c]), (), err, np.ones(len(err), bool), None,
                                    {"wand": fig}))
    lengths = rig.lengths_m[np.isfinite(rig.lengths_m)]
    dev = np.abs(rig.lengths_m - wand_m)
    worst = [int(t) for t in np.argsort(np.where(np.isfinite(dev), -dev, np.inf))[:5] if np.isfinite(dev[t])]
    details = {"wand_m": float(wand_m), "points": source, "frames_measured": rig.n_frames,
               "length_mean_m": float(np.mean(lengths)), "length_spread_percent": spread,
               "length_max_error_percent": float(100 * np.nanmax(dev) / wand_m),
               "worst_frames": [{"frame": t, "length_m": float(rig.lengths_m[t])} for t in worst],
               "world_frame": world, "converged": rig.success,
               "status_used": [Status.SEEDED.label, Status.CORRECTED.label, Status.TRACKED.label]}
    notes = [f"wand {wand_m:g} m: {rig.n_frames} frames measured ({source}); length mean {np.mean(lengths):.5f} m, "
             f"spread {spread:.3f} % (std/mean), worst {details['length_max_error_percent']:.3f} %",
             "worst frames: " + ", ".join(f"{d['frame']} ({d['length_m']:.4f} m)" for d in details["worst_frames"])]
    notes += world_notes(world)
    return TrialCalibration(folder, "wand", tuple(cams), tuple(reports), tuple(warnings), details, tuple(notes))
