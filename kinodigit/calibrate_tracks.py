"""``kinodigit calibrate TRIAL --refine-from-tracks``: the trial's camera poses checked against, and fitted to, its footage.

Reads ``calibration.toml`` and the vouched-for samples of
``out/tracks2d.csv`` (status seeded, corrected or tracked: the samples the
tracker stands behind) and refines every camera's rotation and translation
on them (``calib.refine_rig_poses``: intrinsics and distortion held; the
world frame and the scale held by the calibration's own camera centres). The
report gives each camera's change (degrees, millimetres) and each camera
pair's epipolar residuals before and after (median and robust spread, px).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import CalibrationError, read_calibration, refine_rig_poses, vouched

from .calibrate import CameraReport, TrialCalibration
from .trial import TrialError, frames_path, read_trial

__all__ = ["refine_from_tracks"]


def refine_from_tracks(folder, *, f_scale_px: float = 1.0) -> TrialCalibration:
    """Refine the poses of a trial's cameras on its tracks (module docstring).

    Raises
    ------
    TrialError
        No ``calibration.toml`` or ``out/tracks2d.csv``, cameras that do not
        match ``trial.toml``, or too few samples seen by two cameras.
    """
    from vision import open_frames

    from .tracks_io import read_tracks2d

    folder = Path(folder)
    spec = read_trial(folder)
    cal_path = folder / "calibration.toml"
    if not cal_path.is_file():
        raise TrialError(f"{cal_path}: no such file (--refine-from-tracks refines the present calibration)")
    by_name = {c.name: c for c in read_calibration(cal_path)}
    missing = [c.name for c in spec.cameras if c.name not in by_name]
    if missing:
        raise TrialError(f"{cal_path}: cameras {', '.join(missing)} of trial.toml are not in it")
    cams = [by_name[c.name] for c in spec.cameras]
    path = folder / "out" / "tracks2d.csv"
    if not path.is_file():
        raise TrialError(f"{path}: no such file (--refine-from-tracks needs tracks: run kinodigit track first)")
    src = open_frames(frames_path(folder, spec.cameras[0]), camera=spec.cameras[0].name)
    n_frames = len(src)
    src.close()
    xy, _, _, status = read_tracks2d(path, spec, n_frames)
    tracks = np.where(vouched(status)[..., None], xy, np.nan)
    try:
        fit = refine_rig_poses(cams, tracks, f_scale_px=f_scale_px)
    except CalibrationError as exc:
        raise TrialError(f"{path}: {exc}") from None
    names = [c.name for c in cams]
    reports = []
    for c, (old, new) in enumerate(zip(cams, fit.cameras)):
        fig = {"rotation_change_deg": float(fit.rotation_change_deg[c]),
               "centre_change_mm": float(1000 * fit.centre_change_m[c]),
               "rms_before_px": float(fit.rms_before_px[c]), "rms_after_px": float(fit.rms_after_px[c])}
        reports.append(CameraReport(new, "refined-from-tracks", float(fit.rms_after_px[c]), (), np.zeros(0),
                                    np.zeros(0, bool), None, {"tracks": fig}))
    pairs = []
    notes = [f"poses refined on {fit.n_points} vouched-for samples of {path} seen by two or more cameras "
             "(intrinsics held; world frame and scale held by the camera centres)",
             "epipolar residuals per camera pair (px): median / robust spread, before -> after"]
    for b, a in zip(fit.before, fit.after):
        pair = f"{names[b.cameras[0]]}-{names[b.cameras[1]]}"
        pairs.append({"pair": pair, "before": b.figures(), "after": a.figures()})
        notes.append(f"  {pair:<16} {b.median_px:+8.3f} / {b.spread_px:6.3f}  ->  {a.median_px:+8.3f} / "
                     f"{a.spread_px:6.3f}   ({b.n} samples)")
    notes.append("pose changes: " + ", ".join(f"{n} {r:.3f} deg {1000 * m:.1f} mm"
                                              for n, r, m in zip(names, fit.rotation_change_deg, fit.centre_change_m)))
    warnings = [] if fit.success else ["the pose refinement stopped before converging"]
    details = {"tracks": str(path), "samples": fit.n_points, "pairs": pairs, "converged": fit.success}
    return TrialCalibration(folder, "refine-from-tracks", tuple(fit.cameras), tuple(reports), tuple(warnings),
                            details, tuple(notes))
