"""``kinodigit calibrate TRIAL``: cameras from the calibration inputs of a trial folder.

Reads whichever of ``control_points.csv``, ``control_clicks.csv`` and
``circle_clicks.csv`` the trial has (``docs/trial-format.md``) and writes
``calibration.toml`` (the one it replaces is kept as
``calibration.previous.toml``) and a report ``out/calibration_report.txt``
with the same figures in ``out/calibration_report.json``.

Methods (``--method``):

* ``dlt`` -- every camera from its control-point clicks: the normalised DLT,
  then a refinement with square pixels, the principal point at the image
  centre and ``k1`` (``--distortion``); residual per point and a
  leave-one-out check that names the worst point.
* ``pnp`` -- the pose only, with the intrinsics and distortion of the
  present ``calibration.toml`` (RANSAC against mis-clicks).
* ``circle`` -- the pose of each camera from the rim of the throwing circle
  (intrinsics from ``calibration.toml``): ground plane, origin and scale.
  With several cameras and points seen in common (``control_clicks.csv``
  without surveyed positions, or ``out/tracks2d.csv``), ``calib.circle_rig``
  resolves each camera's two-fold ambiguity and relates the cameras by their
  azimuths; without them the azimuth follows each camera's optical axis and
  the cameras are not related (the report says so).
* The rim points are found in the camera's calibration image near the rim
  clicks (``--rim-image``, ``calib.find_rim_edges``) when the trial has one.
* ``auto`` (default) -- ``dlt`` when control points and clicks are there,
  else ``circle``. Whenever rim clicks are present they also check the
  cameras found from control points (RMS distance of the clicks from the
  projected circle, and the scale and tilt of the circle-only pose).

The work is done by :func:`calibrate_trial` (pure: reads, returns a
:class:`TrialCalibration`) and :func:`write_calibration_outputs`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calib import (
    CIRCLE_CLICKS_FILE,
    CIRCLE_DIAMETERS_M,
    CIRCLE_EDGE,
    CONTROL_CLICKS_FILE,
    CONTROL_POINTS_FILE,
    CalibrationError,
    Camera,
    atomic_write_bytes,
    atomic_write_text,
    bundle_adjust,
    calibrate_dlt,
    calibrate_pnp,
    calibration_warnings,
    circle_pose,
    ground_tilt_deg,
    leave_one_out,
    pair_control_points,
    project,
    read_calibration,
    read_circle_clicks,
    read_control_clicks,
    read_control_points,
    tilt_scale_error,
    write_calibration,
    vouched,
)

from .calibrate_rim import circle_rig_step
from .calibrate_rim import rim_points as _rim_points
from .trial import TrialError, frames_path, read_trial

__all__ = [
    "COMMAND",
    "METHODS",
    "RIG_METHODS",
    "CameraReport",
    "TrialCalibration",
    "add_parser",
    "CIRCLE_SCALE_WARNING",
    "CIRCLE_ANGLE_WARNING_DEG",
    "calibrate_trial",
    "circle_error_warnings",
    "run",
    "write_calibration_outputs",
]

COMMAND = "calibrate"
METHODS = ("auto", "dlt", "pnp", "circle")
#: The rig methods of the command (``kinodigit.calibrate_board``, ``kinodigit.calibrate_wand``).
RIG_METHODS = ("board", "wand")
REPORT_FORMAT_VERSION = 1
PREVIOUS_FILE = "calibration.previous.toml"


@dataclass(frozen=True)
class CameraReport:
    """What the calibration of one camera found.

    Parameters
    ----------
    camera : Camera
    method : str
    rms_px : float, px
        RMS residual of the clicks the camera was fitted to.
    point_names : tuple of str
        Control points (empty for the circle method).
    point_errors_px : (N,) float, px
        Residual length per control point (or rim click).
    inliers : (N,) bool
    loo_errors_px : (N,) float, px or None
        Leave-one-out prediction error per control point.
    checks : dict
        Further figures by group: ``"circle"`` (circle check or circle pose),
        ``"lens"`` (checkerboard), ``"bundle"`` (bundle adjustment).
    """

    camera: Camera
    method: str
    rms_px: float
    point_names: tuple[str, ...]
    point_errors_px: np.ndarray
    inliers: np.ndarray
    loo_errors_px: np.ndarray | None = None
    checks: dict = field(default_factory=dict)

    @property
    def worst_point(self) -> str | None:
        """The control point with the largest leave-one-out error (None without a check)."""
        if self.loo_errors_px is None or not np.any(np.isfinite(self.loo_errors_px)):
            return None
        return self.point_names[int(np.nanargmax(self.loo_errors_px))]


@dataclass(frozen=True)
class TrialCalibration:
    """The cameras of a trial and the report of how they were found.

    ``details`` holds what a rig method found beyond the cameras (``"rig"`` in
    the JSON report): its views or frames, the worst of them, its checks and
    the world frame, as plain JSON data; ``notes`` are its lines for the text
    report.
    """

    folder: Path
    method: str
    cameras: tuple[Camera, ...]
    reports: tuple[CameraReport, ...]
    warnings: tuple[str, ...]
    details: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict:
        """The report as plain JSON data (``format_version``, fixed keys, px and m units)."""
        cams = []
        for r in self.reports:
            c = r.camera
            entry = {
                "name": c.name, "method": r.method, "rms_px": r.rms_px,
                "fx_px": c.fx_px, "fy_px": c.fy_px, "cx_px": c.cx_px, "cy_px": c.cy_px,
                "dist": list(c.dist), "center_m": c.center_m.tolist(),
                "points": [
                    {"point": n, "error_px": float(e), "inlier": bool(i),
                     "loo_error_px": (None if r.loo_errors_px is None or not np.isfinite(r.loo_errors_px[k])
                                      else float(r.loo_errors_px[k]))}
                    for k, (n, e, i) in enumerate(zip(r.point_names, r.point_errors_px, r.inliers))
                ],
                "worst_point": r.worst_point,
                "checks": r.checks,
            }
            cams.append(entry)
        out = {"format_version": REPORT_FORMAT_VERSION, "method": self.method, "units": {"length": "m", "image": "px"},
               "cameras": cams, "warnings": list(self.warnings)}
        if self.details:
            out["rig"] = self.details
        return out

    def report_text(self) -> str:
        """A readable report: per camera intrinsics, centre, residuals, worst point, circle check, warnings."""
        lines = [f"kinodigit calibration report: {self.folder}", f"method: {self.method}", ""]
        for r in self.reports:
            c = r.camera
            cx, cy, cz = c.center_m
            k1 = c.dist[0] if c.dist else 0.0
            lines.append(f"camera {c.name} ({r.method})")
            lines.append(f"  focal {c.fx_px:.1f} x {c.fy_px:.1f} px, principal point ({c.cx_px:.1f}, {c.cy_px:.1f}) px, "
                         f"k1 {k1:.4g}")
            lines.append(f"  centre ({cx:.3f}, {cy:.3f}, {cz:.3f}) m, {float(np.linalg.norm(c.center_m)):.2f} m from the origin")
            lines.append(f"  reprojection RMS {r.rms_px:.3f} px over {int(r.inliers.sum())} of {len(r.inliers)} points")
            if r.point_names:
                lines.append("  point      error_px   leave-one-out_px")
                for k, name in enumerate(r.point_names):
                    loo = "" if r.loo_errors_px is None else f"{r.loo_errors_px[k]:10.3f}"
                    flag = "" if r.inliers[k] else "   (outlier, not used)"
                    lines.append(f"  {name:<10} {r.point_errors_px[k]:8.3f}   {loo}{flag}")
                if r.worst_point is not None:
                    lines.append(f"  worst point (leave-one-out): {r.worst_point}")
            for group, figures in r.checks.items():
                for key, value in figures.items():
                    text = f"{value:.4g}" if isinstance(value, float) else f"{value}"
                    lines.append(f"  {group} {key.replace('_', ' ')}: {text}")
            lines.append("")
        if self.notes:
            lines += list(self.notes) + [""]
        lines.append("warnings:" if self.warnings else "warnings: none")
        lines += [f"  - {w}" for w in self.warnings]
        return "\n".join(lines) + "\n"


def _wrap(camera: str, path: Path):
    def deco(fn):
        @functools.wraps(fn)
        def inner(*a, **k):
            try:
                return fn(*a, **k)
            except CalibrationError as exc:
                raise TrialError(f"{path}: camera {camera!r}: {exc}") from None
        return inner
    return deco


def _image_sizes(folder: Path, spec, existing) -> dict[str, tuple[int, int]]:
    sizes = {c.name: c.image_size for c in existing or ()}
    missing = [c for c in spec.cameras if c.name not in sizes]
    if missing:
        from vision import open_frames

        for src in missing:
            sizes[src.name] = tuple(open_frames(frames_path(folder, src), camera=src.name).image_size)
    return sizes


def _circle_figures(rim_px, camera: Camera, diameter_m: float, *, pose_camera: Camera | None = None) -> dict:
    """Circle check of a posed camera: rim RMS from the projected circle, and the circle-only pose."""
    pose = circle_pose(rim_px, camera, diameter_m=diameter_m)
    ref = pose_camera if pose_camera is not None else pose.camera
    phi = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    r = diameter_m / 2
    curve = project(np.c_[r * np.cos(phi), r * np.sin(phi), 0 * phi], ref)
    dist = np.linalg.norm(np.asarray(rim_px)[:, None] - curve[None], axis=-1).min(axis=1)
    out = {
        "clicks": len(rim_px),
        "diameter_m": float(diameter_m),
        "diameter_edge": CIRCLE_EDGE,
        "rim_rms_px": float(np.sqrt(np.mean(dist**2))),
        "distance_m": pose.distance_m,
        "elevation_deg": pose.elevation_deg,
        "hint_margin_deg": float(pose.hint_deviation_deg[1] - pose.hint_deviation_deg[0]),
        "expected_scale_error_percent": 100 * pose.scale_sigma,
        "expected_tilt_error_deg": pose.tilt_sigma_deg,
    }
    if pose_camera is not None:
        d_ref = float(np.linalg.norm(pose_camera.t))
        out["scale_vs_points"] = pose.distance_m / d_ref - 1.0
        out["tilt_vs_points_deg"] = ground_tilt_deg(pose.camera, pose_camera)
    return out


def calibrate_trial(
    folder,
    *,
    method: str = "auto",
    circle_diameter_m: float = CIRCLE_DIAMETERS_M["shot"],
    distortion: str = "k1",
    fix_principal_point: bool = True,
    leave_one_out_check: bool = True,
    checkerboard=None,
    board_inner_corners=(9, 6),
    board_square_m: float = 0.03,
    bundle: bool = False,
    bundle_every: int = 5,
    use_circle: bool = False,
    circle_center_m=(0.0, 0.0, 0.0),
    rim_image: str = "auto",
    bundle_engine: str = "scipy",
    board=None,
) -> TrialCalibration:
    """Calibrate every camera of a trial from its calibration inputs.

    Parameters
    ----------
    folder : path
        The trial folder (``trial.toml`` and the calibration CSV files).
    method : {"auto", "dlt", "pnp", "circle"}
    circle_diameter_m : float, m
        Inner diameter of the throwing circle (2.135 shot/hammer, 2.5 discus).
    distortion : {"none", "k1", "k1k2"}
        Distortion estimated by ``dlt``.
    fix_principal_point : bool
        ``dlt``: keep the principal point at the image centre.
    leave_one_out_check : bool
        Refit without each control point to name the worst one.
    checkerboard : path, optional
        A folder with one sub-folder of checkerboard images per camera
        (``checkerboard/<camera>/*.png``): the lens intrinsics and distortion
        come from them (``calib.calibrate_lens_from_images``), and ``auto``
        then means ``pnp`` (or ``circle`` without control points).
    board_inner_corners : (int, int)
        Inner corners of the board, ``(cols, rows)``.
    board_square_m : float, m
    board : calib.BoardSpec, optional
        The board of the ``checkerboard`` images (a checkerboard or a ChArUco
        board), instead of ``board_inner_corners`` and ``board_square_m``.
    bundle : bool
        Refine all cameras jointly with the tracked landmarks of
        ``out/tracks2d.csv`` (seeded, corrected and tracked samples of every
        ``bundle_every``-th frame) by ``calib.bundle_adjust``, the control
        points fixing the world frame and scale (``dlt`` also refines focal
        length and ``k1``).
    bundle_every : int
        Frame step of the samples used by the bundle adjustment.
    bundle_engine : {"scipy", "pycolmap"}
        The solver of ``calib.bundle_adjust``.
    use_circle : bool
        ``dlt``: add the rim clicks to the refinement (the circle, of
        ``circle_diameter_m``, lies horizontally at ``circle_center_m`` in the
        control points' frame); the circle check is then no longer
        independent of the fit.
    circle_center_m : (3,) float, m
    rim_image : str
        Where to find the rim in the image near the rim clicks
        (``calib.find_rim_edges``): ``"auto"`` -- the camera's
        ``calibration_images/<camera>.png`` if the trial has it, else the
        clicks alone; ``"frame0"`` -- the camera's first frame; ``"none"`` --
        the clicks alone; any other value -- a folder holding ``<camera>.png``.

    Returns
    -------
    TrialCalibration
        Cameras in trial order.

    Raises
    ------
    TrialError
        A missing input for the method, a camera without clicks, or a fault
        the estimators report (the message names the file and camera).
    calib.CalibrationFileError
        A malformed CSV or calibration file.
    """
    folder = Path(folder)
    if method not in METHODS:
        raise TrialError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if not (isinstance(circle_diameter_m, (int, float)) and math.isfinite(circle_diameter_m) and circle_diameter_m > 0):
        raise TrialError(f"circle_diameter_m: expected a positive diameter in metres, got {circle_diameter_m!r}")
    spec = read_trial(folder)
    cp_path, cc_path, rim_path = folder / CONTROL_POINTS_FILE, folder / CONTROL_CLICKS_FILE, folder / CIRCLE_CLICKS_FILE
    cal_path = folder / "calibration.toml"
    existing = read_calibration(cal_path) if cal_path.is_file() else None
    has_points = cp_path.is_file() and cc_path.is_file()
    if method == "auto":
        method = ("pnp" if checkerboard is not None else "dlt") if has_points else "circle"
    if method in ("dlt", "pnp") and not has_points:
        raise TrialError(f"{folder}: method {method} needs {CONTROL_POINTS_FILE} and {CONTROL_CLICKS_FILE} "
                         "(survey control points and click them in every camera)")
    if method == "circle" and not rim_path.is_file():
        lens_only = " (for the lenses alone: kinodigit calibrate-lens IMAGES... --board SPEC)" \
            if checkerboard is not None else ""
        raise TrialError(f"{rim_path}: no such file (method circle needs clicks on the circle's rim; "
                         f"or give {CONTROL_POINTS_FILE} and {CONTROL_CLICKS_FILE}){lens_only}")
    known = {c.name: c for c in existing or ()}
    lens_notes = {}
    if checkerboard is not None:
        for src in spec.cameras:
            known[src.name], lens_notes[src.name] = _lens_from_folder(Path(checkerboard), src.name,
                                                                      board_inner_corners, board_square_m, board)
        if method == "dlt":
            raise TrialError("--checkerboard gives the intrinsics; use --method pnp or circle with it, not dlt")
    if method in ("pnp", "circle"):
        lacking = [c.name for c in spec.cameras if c.name not in known]
        if lacking:
            raise TrialError(f"{cal_path}: method {method} needs the intrinsics of cameras {', '.join(lacking)} "
                             "(calibrate the lens first or use --method dlt)")
    sizes = _image_sizes(folder, spec, existing)
    rims = read_circle_clicks(rim_path) if rim_path.is_file() else {}
    unknown = sorted(set(rims) - {c.name for c in spec.cameras})
    if unknown:
        raise TrialError(f"{rim_path}: cameras {', '.join(unknown)} are not in trial.toml")
    if has_points:
        unknown = sorted(set(read_control_clicks(cc_path)) - {c.name for c in spec.cameras})
        if unknown:
            raise TrialError(f"{cc_path}: cameras {', '.join(unknown)} are not in trial.toml")
    if not isinstance(rim_image, str) or not rim_image:
        raise TrialError(f"rim_image: expected auto, frame0, none or a folder, got {rim_image!r}")
    cams, reports, rim_used = [], [], {}
    names3, pts, clicks = (), np.zeros((0, 3)), {}
    if has_points:
        names3, pts = read_control_points(cp_path)
        clicks = read_control_clicks(cc_path, points=names3)
    for src in spec.cameras:
        name = src.name
        if method in ("dlt", "pnp"):
            if name not in clicks:
                raise TrialError(f"{cc_path}: camera {name!r} has no control-point clicks")
            rim_opts = {}
            if use_circle and method == "dlt":
                if name not in rims:
                    raise TrialError(f"{rim_path}: camera {name!r} has no rim clicks (needed by --use-circle)")
                # the clicks, not the rim found in the image: its edge points sit ~0.2 px inside the rim where
                # the band is seen edge-on, which spoils the depth-focal balance (docs/calibration.md)
                rim_opts = {"rim_px": rims[name], "circle_radius_m": circle_diameter_m / 2.0,
                            "circle_center_m": tuple(circle_center_m)}
            report = _wrap(name, cc_path)(_points_camera)(
                name, method, names3, pts, clicks[name], sizes[name], known.get(name), distortion,
                fix_principal_point, leave_one_out_check, rim_opts)
            if name in rims:
                rim_pts, rim_info = _rim_points(folder, src, rims[name], report.camera, rim_image, rim_path)
                report = _with_circle(report, rim_pts, circle_diameter_m, rim_path, rim_info)
        else:
            if name not in rims:
                raise TrialError(f"{rim_path}: camera {name!r} has no rim clicks")
            rim_pts, rim_info = _rim_points(folder, src, rims[name], known[name], rim_image, rim_path)
            rim_used[name] = rim_pts
            report = _wrap(name, rim_path)(_circle_camera)(known[name], rim_pts, circle_diameter_m, rim_info)
        if name in lens_notes:
            report = dataclasses.replace(report, checks={**report.checks, "lens": lens_notes[name]})
        cams.append(report.camera)
        reports.append(report)
    if bundle:
        if method not in ("dlt", "pnp"):
            raise TrialError("bundle adjustment needs control points (method dlt or pnp) to fix the world frame and scale")
        cams, reports = _bundle_step(folder, spec, names3, pts, clicks, cams, reports, every=bundle_every,
                                     refine_intrinsics=method == "dlt", engine=bundle_engine)
    warnings = list(calibration_warnings(cams))
    for r in reports:
        tilt = r.checks.get("circle", {}).get("tilt_vs_points_deg")
        if tilt is not None and tilt_scale_error(tilt) > 0.005:
            warnings.append(f"camera {r.camera.name}: the circle's plane is {tilt:.2f} deg off the control points' "
                            "ground (a scale error above 0.5 %); check the survey or the rim clicks")
    if method == "circle":
        warnings += circle_error_warnings(reports)
    if method == "circle" and len(cams) > 1:
        joint_cams, joint_reports, notes = circle_rig_step(folder, spec, known, rim_used, reports, circle_diameter_m)
        warnings += notes
        if joint_cams is None:
            warnings.append("circle only: each camera's azimuth follows its own optical axis, so the cameras are not "
                            "related to one another; click common points in control_clicks.csv (or track "
                            "landmarks) to relate them, or add control points")
        else:
            cams, reports = list(joint_cams), joint_reports
            warnings += circle_error_warnings(reports, azimuth_only=True)
    return TrialCalibration(folder, method, tuple(cams), tuple(reports), tuple(warnings))


#: The circle's own expected errors above which the report warns: scale (fraction) and angles (deg).
CIRCLE_SCALE_WARNING = 0.005
CIRCLE_ANGLE_WARNING_DEG = 0.5


def circle_error_warnings(reports, *, azimuth_only: bool = False) -> list[str]:
    """Warnings for circle calibrations whose own expected scale, tilt or azimuth error passes 0.5 % or 0.5 deg."""
    out = []
    for r in reports:
        fig = r.checks.get("circle", {})
        name = r.camera.name
        scale = fig.get("expected_scale_error_percent")
        tilt = fig.get("expected_tilt_error_deg")
        az = fig.get("expected_azimuth_error_deg")
        if not azimuth_only and scale is not None and scale > 100 * CIRCLE_SCALE_WARNING:
            out.append(f"camera {name}: the circle's own fit leaves an expected scale error of {scale:.2f} % (above "
                       f"{100 * CIRCLE_SCALE_WARNING:g} %): add rim clicks, spread them round the whole rim, or find "
                       "the rim in the image")
        if not azimuth_only and tilt is not None and tilt > CIRCLE_ANGLE_WARNING_DEG:
            out.append(f"camera {name}: the circle's own fit leaves an expected tilt error of {tilt:.2f} deg (above "
                       f"{CIRCLE_ANGLE_WARNING_DEG:g} deg)")
        if az is not None and az > CIRCLE_ANGLE_WARNING_DEG:
            out.append(f"camera {name}: the common points leave an expected azimuth error of {az:.2f} deg (above "
                       f"{CIRCLE_ANGLE_WARNING_DEG:g} deg): click more common points, higher and farther from the "
                       "centre")
    return out


def _bundle_step(folder, spec, names3, pts, clicks, cams, reports, *, every: int, refine_intrinsics: bool,
                 engine: str):
    from vision import open_frames

    from .tracks_io import read_tracks2d

    path = folder / "out" / "tracks2d.csv"
    if not path.is_file():
        raise TrialError(f"{path}: no such file (bundle adjustment needs tracks: run kinodigit run first)")
    if not (isinstance(every, int) and every >= 1):
        raise TrialError(f"bundle_every: expected a positive number of frames, got {every!r}")
    n_frames = len(open_frames(frames_path(folder, spec.cameras[0]), camera=spec.cameras[0].name))
    xy, _, _, status = read_tracks2d(path, spec, n_frames)
    good = vouched(status)
    xy = np.where(good[..., None], xy, np.nan)[:, ::every]
    obs = xy.reshape(len(cams), -1, 2)
    index = {n: i for i, n in enumerate(names3)}
    cp_px = np.full((len(cams), len(names3), 2), np.nan)
    for c, cam in enumerate(cams):
        names, px = clicks[cam.name]
        for n, p in zip(names, px):
            cp_px[c, index[n]] = p
    try:
        res = bundle_adjust(cams, obs, control_points_m=pts, control_px=cp_px, refine_focal=refine_intrinsics,
                            refine_k1=refine_intrinsics, engine=engine)
    except CalibrationError as exc:
        raise TrialError(f"{path}: bundle adjustment: {exc}") from None
    out = []
    for c, (r, new) in enumerate(zip(reports, res.cameras)):
        fig = {"engine": engine, "rms_before_px": float(res.rms_before_px[c]),
               "rms_after_px": float(res.rms_after_px[c]),
               "observations": int(res.n_observations[c]),
               "centre_shift_m": float(np.linalg.norm(new.center_m - r.camera.center_m))}
        names, px = clicks[new.name]
        err = np.linalg.norm(project(pts[[index[n] for n in names]], new) - px, axis=1)
        order = [names.index(n) for n in r.point_names]
        out.append(dataclasses.replace(r, camera=new, method=r.method + "+bundle", point_errors_px=err[order],
                                       rms_px=float(np.sqrt(np.mean(err[order][r.inliers] ** 2))),
                                       checks={**r.checks, "bundle": fig}))
    return tuple(res.cameras), out


def _lens_from_folder(folder: Path, camera: str, inner_corners, square_m, board=None):
    from calib import calibrate_lens_from_images

    sub = folder / camera
    if not sub.is_dir():
        raise TrialError(f"{sub}: no such folder (expected board images of camera {camera!r} in it)")
    files = sorted(p for p in sub.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"))
    try:
        lens = calibrate_lens_from_images(files, inner_corners=tuple(inner_corners), square_m=square_m, board=board,
                                          name=camera)
    except CalibrationError as exc:
        raise TrialError(f"{sub}: camera {camera!r}: {exc}") from None
    notes = {"rms_px": lens.rms_px, "views_used": f"{int(lens.used.sum())} of {len(lens.used)}"}
    return lens.camera, notes


def _points_camera(name, method, names3, pts, clicks, size, known, distortion, fix_pp, loo, rim_opts) -> CameraReport:
    click_names, xy = clicks
    names, X, x = pair_control_points(names3, pts, click_names, xy, camera=name)
    if method == "dlt":
        fit_fn = functools.partial(calibrate_dlt, name=name, image_size=size, distortion=distortion,
                                   fix_principal_point=fix_pp, **rim_opts)
    else:
        fit_fn = functools.partial(calibrate_pnp, intrinsics=known)
    fit = fit_fn(X, x)
    loo_err = None
    if loo and len(X) >= 7:
        loo_err = leave_one_out(X, x, fit_fn, point_names=names).errors_px
    return CameraReport(fit.camera, fit.method, fit.rms_px, names, fit.errors_px, fit.inliers, loo_err)


def _with_circle(report: CameraReport, rim, diameter_m, rim_path, rim_info) -> CameraReport:
    try:
        fig = {**rim_info, **_circle_figures(rim, report.camera, diameter_m, pose_camera=report.camera)}
    except CalibrationError as exc:
        fig = {"check_failed": f"{rim_path}: {exc}"}
    return dataclasses.replace(report, checks={**report.checks, "circle": fig})


def _circle_camera(known: Camera, rim, diameter_m, rim_info) -> CameraReport:
    pose = circle_pose(rim, known, diameter_m=diameter_m)
    fig = {**rim_info, **_circle_figures(rim, known, diameter_m)}
    return CameraReport(pose.camera, "circle", pose.rms_px, (), pose.residuals_px,
                        np.ones(len(pose.residuals_px), bool), None, {"circle": fig})


def write_calibration_outputs(folder, result: TrialCalibration) -> list[Path]:
    """Write ``calibration.toml`` (keeping the old one as ``calibration.previous.toml``) and the report.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    folder = Path(folder)
    written = []
    cal = folder / "calibration.toml"
    if cal.is_file():
        written.append(atomic_write_bytes(folder / PREVIOUS_FILE, cal.read_bytes()))
    write_calibration(cal, result.cameras)
    written.append(cal)
    out = folder / "out"
    out.mkdir(exist_ok=True)
    atomic_write_text(out / "calibration_report.txt", result.report_text())
    atomic_write_text(out / "calibration_report.json", json.dumps(result.to_json(), indent=2) + "\n")
    written += [out / "calibration_report.txt", out / "calibration_report.json"]
    return [Path(p) for p in written]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``calibrate`` to the ``kinodigit`` sub-commands."""
    from .cmd_calibrate_lens import board_argument

    p = subparsers.add_parser(
        COMMAND, help="calibrate the cameras: control points, the throwing circle, a board or a wand seen by all",
        description="Calibrate every camera of TRIAL from control_points.csv + control_clicks.csv "
                    "(DLT or PnP), circle_clicks.csv (throwing circle), a board filmed by every camera "
                    "(--method board --board SPEC: calibration/board/<camera>/) or a wand (--method wand --wand-m "
                    "LENGTH: calibration/wand/<camera>/); or refine the present cameras' poses on out/tracks2d.csv "
                    "(--refine-from-tracks). Writes calibration.toml (the old one kept as calibration.previous.toml) "
                    "and out/calibration_report.txt / .json.",
    )
    p.add_argument("trial", type=Path, help="trial folder (see docs/trial-format.md)")
    p.add_argument("--method", choices=METHODS + RIG_METHODS, default="auto",
                   help="calibration method (default auto: board with --board, wand with --wand-m, else dlt with "
                        "control points, else circle)")
    g = p.add_argument_group("board and wand (rig) methods")
    g.add_argument("--board", type=board_argument, default=None, metavar="SPEC",
                   help="the board: checkerboard:COLSxROWS:SQUARE_M (inner corners) or "
                        "charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT[:legacy][:ids=N] (squares; OpenCV >= 4.6 layout "
                        "unless :legacy)")
    g.add_argument("--wand-m", type=float, default=None, metavar="LENGTH",
                   help="wand method: distance between the centres of the wand's two markers, m")
    g.add_argument("--lens", action="append", default=[], metavar="[CAMERA=]FILE",
                   help="a known lens (lens.toml from kinodigit calibrate-lens, or a calibration.toml): held by the "
                        "rig methods; repeat per file")
    g.add_argument("--principal-point", choices=("free", "centre"), default="free",
                   help="board: estimate the principal points (default) or hold them at the image centre")
    g.add_argument("--aspect", choices=("free", "square"), default="free",
                   help="board: estimate fx and fy (default) or hold them equal")
    g.add_argument("--ground-frame", type=int, default=None, metavar="FRAME",
                   help="board: the board lies on the ground in this frame: the world frame is its (z up)")
    g.add_argument("--board-step", type=int, default=None, metavar="N",
                   help="board: examine every N-th frame (default: all, or about 300 of a long recording)")
    g.add_argument("--max-frames", type=int, default=150,
                   help="board: frames in the bundle adjustment at most (default 150)")
    g.add_argument("--refine-from-tracks", action="store_true",
                   help="refine the present cameras' poses (intrinsics held) on the vouched-for samples of "
                        "out/tracks2d.csv and report the epipolar residuals per camera pair before and after")
    p.add_argument("--circle-diameter-m", type=float, default=CIRCLE_DIAMETERS_M["shot"],
                   help="inner diameter of the throwing circle (2.135 shot/hammer, 2.5 discus)")
    p.add_argument("--distortion", choices=("auto", "none", "k1", "k1k2", "k1k2p", "k1k2pk3"), default=None,
                   help="lens distortion estimated: dlt none|k1|k1k2 (default k1); board any (default auto: chosen "
                        "by the data)")
    p.add_argument("--free-principal-point", action="store_true",
                   help="estimate the principal point (default: the image centre)")
    p.add_argument("--no-leave-one-out", action="store_true", help="skip the leave-one-out check")
    p.add_argument("--checkerboard", type=Path, default=None,
                   help="folder with checkerboard images per camera (DIR/<camera>/*.png) for the lens intrinsics")
    p.add_argument("--board-corners", type=int, nargs=2, metavar=("COLS", "ROWS"), default=(9, 6),
                   help="inner corners of the checkerboard (default 9 6)")
    p.add_argument("--square-m", type=float, default=0.03, help="checkerboard square size in metres (default 0.03)")
    p.add_argument("--use-circle", action="store_true",
                   help="dlt: add the rim clicks to the refinement (circle centred at --circle-center-m, z up)")
    p.add_argument("--circle-center-m", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
                   help="centre of the throwing circle in the control points' frame (default 0 0 0)")
    p.add_argument("--rim-image", default="auto", metavar="auto|frame0|none|DIR",
                   help="find the rim in an image near the rim clicks: auto = calibration_images/<camera>.png "
                        "if present; frame0 = the first frame; none = the clicks only; DIR = DIR/<camera>.png")
    p.add_argument("--bundle", action="store_true",
                   help="refine all cameras with the tracked landmarks of out/tracks2d.csv (bundle adjustment)")
    p.add_argument("--bundle-engine", choices=("scipy", "pycolmap"), default="scipy",
                   help="solver of the bundle adjustment (default scipy)")
    p.add_argument("--bundle-every", type=int, default=5, help="frame step of the samples used by --bundle (default 5)")
    return p


def _rig_method(args) -> str | None:
    """``board`` or ``wand`` if the command asks for a rig method (explicitly, or ``auto`` with its option)."""
    if args.method in RIG_METHODS:
        return args.method
    if args.method == "auto" and args.board is not None and args.checkerboard is None:
        return "board"
    if args.method == "auto" and args.wand_m is not None:
        return "wand"
    return None


def _run_rig(args, progress, method: str) -> TrialCalibration:
    from .calibrate_board import board_calibration
    from .calibrate_wand import wand_calibration
    from .cmd_calibrate_lens import read_lens_options

    folder = Path(args.trial)
    spec = read_trial(folder)
    lenses = read_lens_options(args.lens, spec.camera_names)
    if method == "board":
        if args.board is None:
            raise TrialError("--method board needs --board SPEC (e.g. checkerboard:9x6:0.03)")
        if args.board_step is not None and args.board_step < 1:
            raise TrialError(f"--board-step: expected a positive number of frames, got {args.board_step}")
        return board_calibration(folder, spec, args.board, lenses=lenses, distortion=args.distortion or "auto",
                                 fix_principal_point=args.principal_point == "centre",
                                 fix_aspect_ratio=args.aspect == "square", step=args.board_step,
                                 max_frames=args.max_frames, ground_frame=args.ground_frame,
                                 circle_diameter_m=args.circle_diameter_m, rim_image=args.rim_image,
                                 progress=progress)
    if args.wand_m is None:
        raise TrialError("--method wand needs --wand-m LENGTH (the distance between the wand's marker centres, m)")
    cal = folder / "calibration.toml"
    known = {c.name: c for c in read_calibration(cal)} if cal.is_file() else {}
    known.update(lenses)
    return wand_calibration(folder, spec, known, wand_m=args.wand_m, circle_diameter_m=args.circle_diameter_m,
                            rim_image=args.rim_image, progress=progress)


def run(args, progress) -> int:
    """Run ``kinodigit calibrate``; raises an ``INPUT_ERRORS`` exception on bad input."""
    rig = _rig_method(args)
    if args.refine_from_tracks:
        if args.method != "auto" or rig is not None:
            raise TrialError("--refine-from-tracks refines the present calibration.toml; give it without --method, "
                             "--board or --wand-m (calibrate first, then refine)")
        from .calibrate_tracks import refine_from_tracks

        result = refine_from_tracks(args.trial)
    elif rig is not None:
        result = _run_rig(args, progress, rig)
    else:
        if args.distortion not in (None, "none", "k1", "k1k2"):
            raise TrialError(f"--distortion {args.distortion}: method {args.method} estimates none, k1 or k1k2")
        result = calibrate_trial(args.trial, method=args.method, circle_diameter_m=args.circle_diameter_m,
                                 distortion=args.distortion or "k1", fix_principal_point=not args.free_principal_point,
                                 leave_one_out_check=not args.no_leave_one_out, checkerboard=args.checkerboard,
                                 board_inner_corners=tuple(args.board_corners), board_square_m=args.square_m,
                                 bundle=args.bundle, bundle_every=args.bundle_every, use_circle=args.use_circle,
                                 circle_center_m=tuple(args.circle_center_m), rim_image=args.rim_image,
                                 bundle_engine=args.bundle_engine, board=args.board)
    for path in write_calibration_outputs(args.trial, result):
        print(f"wrote {path}")
    for r in result.reports:
        worst = f", worst point {r.worst_point}" if r.worst_point else ""
        print(f"camera {r.camera.name}: {r.method}, RMS {r.rms_px:.3f} px{worst}")
    for w in result.warnings:
        print(f"warning: {w}")
    return 0
