"""The world frame of a rig calibrated from a board or a wand, from what the trial folder holds.

A rig comes out of ``calib.calibrate_board_rig`` in the board's first
common pose and out of ``calib.calibrate_wand`` in its first camera's frame,
its scale from the board or the wand. :func:`place_rig` moves it (rotation
and translation: the scale stays the board's or the wand's, and whatever
else measures it is reported as a check), by the first of:

1. ``ground`` -- a frame the caller found (the board lying on the ground,
   ``--ground-frame``);
2. ``control_points.csv`` + ``control_clicks.csv`` -- the surveyed points
   clicked in two or more cameras, triangulated by the rig and fitted to their
   survey (``calib.similarity_transform`` without scale; the scale the survey
   would give is the check);
3. ``circle_clicks.csv`` -- the throwing circle fitted to every camera's rim
   points at once (``calib.circle_in_rig``): origin at its centre, ``z`` up,
   ``x`` along the first camera's optical axis on the ground; the diameter the
   rig measures is the check;
4. ``calibration/floor_clicks.csv`` -- three floor points (``origin``,
   ``x_axis``, ``plane``) clicked in two or more cameras
   (``calib.floor_frame``);

else the rig's own frame is kept and the report says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib import (
    CIRCLE_CLICKS_FILE,
    CIRCLE_EDGE,
    CONTROL_CLICKS_FILE,
    CONTROL_POINTS_FILE,
    CalibrationError,
    circle_in_rig,
    floor_frame,
    read_circle_clicks,
    read_control_clicks,
    read_control_points,
    similarity_transform,
    transform_rig,
    triangulate_linear,
)

from .calibrate_rim import rim_points
from .trial import TrialError

__all__ = ["FLOOR_CLICKS_FILE", "FLOOR_POINTS", "place_rig", "clicked_points", "world_notes"]

#: Floor points clicked per camera (``camera,point,x_px,y_px``), relative to the trial folder.
FLOOR_CLICKS_FILE = "calibration/floor_clicks.csv"
#: The floor points' names: the origin, a point on the ``+x`` axis, a third point on the floor.
FLOOR_POINTS = ("origin", "x_axis", "plane")


def clicked_points(clicks: dict, names, cameras) -> np.ndarray:
    """Clicks ``{camera: (point names, (N, 2) px)}`` as one array ``(C, P, 2)`` px in the order of ``names``."""
    index = {n: i for i, n in enumerate(names)}
    out = np.full((len(cameras), len(names), 2), np.nan)
    for c, cam in enumerate(cameras):
        for n, xy in zip(*clicks.get(cam.name, ((), ()))):
            if n in index:
                out[c, index[n]] = xy
    return out


def _by_control_points(folder: Path, cameras):
    cp, cc = folder / CONTROL_POINTS_FILE, folder / CONTROL_CLICKS_FILE
    names, surveyed = read_control_points(cp)
    clicks = read_control_clicks(cc, points=names)
    px = clicked_points(clicks, names, cameras)
    X = triangulate_linear(px, cameras)
    ok = np.all(np.isfinite(X), axis=1)
    if ok.sum() < 3:
        raise TrialError(f"{cc}: {int(ok.sum())} control points are clicked in two or more cameras; the world frame "
                         "needs 3 (click each in at least two cameras)")
    _, R, t = similarity_transform(X[ok], surveyed[ok], scale=False)
    s_survey, _, _ = similarity_transform(X[ok], surveyed[ok], scale=True)
    err = np.linalg.norm(X[ok] @ R.T + t - surveyed[ok], axis=1)
    figures = {"source": f"{cp.name} + {cc.name}", "points": int(ok.sum()),
               "point_rms_m": float(np.sqrt(np.mean(err**2))), "worst_point": names[int(np.flatnonzero(ok)[np.argmax(err)])],
               "worst_point_error_m": float(err.max()), "survey_scale_vs_rig": s_survey}
    warnings = []
    if abs(s_survey - 1) > 0.005:
        warnings.append(f"{cp}: the survey measures the rig {100 * (s_survey - 1):+.2f} % larger than its own scale; "
                        "check the board's square size (or wand length) and the survey")
    return R, t, figures, warnings


def _by_circle(folder: Path, spec, cameras, diameter_m: float, rim_image: str):
    path = folder / CIRCLE_CLICKS_FILE
    rims = read_circle_clicks(path)
    unknown = sorted(set(rims) - {c.name for c in spec.cameras})
    if unknown:
        raise TrialError(f"{path}: cameras {', '.join(unknown)} are not in trial.toml")
    pts, sources = [], {}
    for src, cam in zip(spec.cameras, cameras):
        if src.name in rims:
            p, info = rim_points(folder, src, rims[src.name], cam, rim_image, path)
            pts.append(p)
            sources[src.name] = info.get("rim_source", "clicks")
        else:
            pts.append(None)
    try:
        circle = circle_in_rig(pts, cameras, diameter_m=diameter_m)
    except CalibrationError as exc:
        raise TrialError(f"{path}: {exc}") from None
    first = next(c for c, p in enumerate(pts) if p is not None and len(p))
    R, t = circle.frame(cameras[first].R[2])
    rms = {cameras[c].name: float(np.sqrt(np.mean(r**2))) for c, r in enumerate(circle.residuals_px) if len(r)}
    figures = {"source": path.name, "diameter_m": float(diameter_m), "diameter_edge": CIRCLE_EDGE,
               "rig_diameter_m": circle.diameter_m, "circle_scale_vs_rig": 1.0 / circle.scale_ratio,
               "rim_rms_px": rms, "rim_source": sources}
    warnings = []
    if abs(circle.scale_ratio - 1) > 0.005:
        warnings.append(f"{path}: the rig measures the circle's diameter as {circle.diameter_m:.4f} m, "
                        f"{100 * (circle.scale_ratio - 1):+.2f} % off {diameter_m} m (check the board's square size or "
                        "the wand length, and that the rim clicks are on the inner edge)")
    return R, t, figures, warnings


def _by_floor(folder: Path, cameras):
    path = folder / FLOOR_CLICKS_FILE
    clicks = read_control_clicks(path, points=FLOOR_POINTS)
    px = clicked_points(clicks, FLOOR_POINTS, cameras)
    X = triangulate_linear(px, cameras)
    missing = [n for n, x in zip(FLOOR_POINTS, X) if not np.all(np.isfinite(x))]
    if missing:
        raise TrialError(f"{path}: floor points {', '.join(missing)} are not clicked in two or more cameras")
    centre = np.mean([c.center_m for c in cameras], axis=0)
    try:
        R, t = floor_frame(X[0], X[1], X[2], up_towards_m=centre)
    except CalibrationError as exc:
        raise TrialError(f"{path}: {exc}") from None
    return R, t, {"source": path.name, "floor_points_m": X.tolist()}, []


def place_rig(folder, spec, cameras, *, circle_diameter_m: float, rim_image: str = "auto", ground=None,
              own_frame: str = "the rig's own frame"):
    """The rig in the trial's world frame (module docstring): ``(cameras, figures, warnings)``.

    Parameters
    ----------
    folder : path
    spec : TrialSpec
    cameras : sequence of Camera
        The rig in its own frame, metres.
    circle_diameter_m : float, m
    rim_image : str
        Where the circle's rim points come from (as ``kinodigit calibrate --rim-image``).
    ground : (R, t, figures) or None
        A frame found by the caller (``X_world = R X + t``), used first.
    own_frame : str
        What the rig's own frame is, for the report when nothing moves it.
    """
    folder = Path(folder)
    cams = tuple(cameras)
    warnings: list[str] = []
    if ground is not None:
        R, t, figures = ground
    elif (folder / CONTROL_POINTS_FILE).is_file() and (folder / CONTROL_CLICKS_FILE).is_file():
        R, t, figures, warnings = _by_control_points(folder, cams)
    elif (folder / CIRCLE_CLICKS_FILE).is_file():
        R, t, figures, warnings = _by_circle(folder, spec, cams, circle_diameter_m, rim_image)
    elif (folder / FLOOR_CLICKS_FILE).is_file():
        R, t, figures, warnings = _by_floor(folder, cams)
    else:
        return cams, {"source": own_frame}, [f"world frame: {own_frame} (no ground: add circle_clicks.csv, "
                                             f"{FLOOR_CLICKS_FILE} or control points to put z = 0 on the floor)"]
    return transform_rig(cams, rotation=R, translation_m=t), figures, warnings


def world_notes(figures: dict) -> list[str]:
    """Report lines of :func:`place_rig`'s figures: the source, then each scalar (tables of cameras on one line)."""
    lines = [f"world frame: {figures['source']}"]
    for key, value in figures.items():
        if key == "source":
            continue
        if isinstance(value, dict):
            value = ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in value.items())
        elif isinstance(value, float):
            value = f"{value:.6g}"
        elif isinstance(value, list):
            continue  # arrays stay in the JSON report
        lines.append(f"world frame {key.replace('_', ' ')}: {value}")
    return lines
