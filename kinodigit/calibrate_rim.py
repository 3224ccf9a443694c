"""Rim and circle helpers of ``kinodigit calibrate``: rim points from an image, cameras related on one circle.

:func:`rim_points` finds the rim near the clicks in a camera's image
(``calib.find_rim_edges``); :func:`circle_rig_step` poses several cameras on
the one circle with the points they see in common (``calib.circle_rig``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from calib import (
    CONTROL_CLICKS_FILE,
    CalibrationError,
    Camera,
    circle_rig,
    find_rim_edges,
    read_control_clicks,
    vouched,
)

from .trial import TrialError, frames_path

__all__ = ["circle_rig_step", "common_points", "rim_points"]


def rim_points(folder: Path, src, clicks_px, camera: Camera, rim_image: str, rim_path: Path):
    """The rim points of a camera and a note for the report.

    ``rim_image``: ``"auto"`` (``calibration_images/<camera>.png`` if there, else
    the clicks), ``"frame0"``, ``"none"`` (the clicks) or a folder with
    ``<camera>.png``.
    """
    import cv2

    if rim_image == "none":
        return clicks_px, {"rim_source": "clicks"}
    if rim_image == "frame0":
        from vision import open_frames

        where = frames_path(folder, src)
        image = open_frames(where, camera=src.name)[0]
        where = f"{where} frame 0"
    else:
        base = folder / "calibration_images" if rim_image == "auto" else Path(rim_image)
        path = base / f"{src.name}.png"
        if not path.is_file():
            if rim_image == "auto":
                return clicks_px, {"rim_source": "clicks"}
            raise TrialError(f"{path}: no such file (--rim-image {rim_image}: expected the image of camera {src.name!r})")
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise TrialError(f"{path}: not a readable image (camera {src.name!r})")
        where = str(path)
    try:
        edges = find_rim_edges(image, clicks_px, camera)
    except CalibrationError as exc:
        raise TrialError(f"{rim_path}: camera {src.name!r}: rim in {where}: {exc}") from None
    return edges.points_px, {"rim_source": f"image {where}", "rim_points_found": edges.n_points,
                             "rim_samples": edges.n_samples, "rim_edge_rms_px": edges.rms_px}


def common_points(folder: Path, spec, *, every: int = 5):
    """Points seen by several cameras, ``(C, N, 2)`` px, and where they come from; None if there are none.

    The clicks of ``control_clicks.csv`` (by point name; surveyed positions
    are not needed), else the seeded, corrected and tracked samples of every
    ``every``-th frame of ``out/tracks2d.csv``.
    """
    names = [c.name for c in spec.cameras]
    cc = folder / CONTROL_CLICKS_FILE
    if cc.is_file():
        clicks = read_control_clicks(cc)
        points = sorted({p for cam in clicks.values() for p in cam[0]})
        out = np.full((len(names), len(points), 2), np.nan)
        index = {p: i for i, p in enumerate(points)}
        for c, name in enumerate(names):
            for p, xy in zip(*clicks.get(name, ((), ()))):
                out[c, index[p]] = xy
        return out, str(cc)
    tracks = folder / "out" / "tracks2d.csv"
    if tracks.is_file():
        from vision import open_frames

        from .tracks_io import read_tracks2d

        n_frames = len(open_frames(frames_path(folder, spec.cameras[0]), camera=spec.cameras[0].name))
        xy, _, _, status = read_tracks2d(tracks, spec, n_frames)
        good = vouched(status)
        xy = np.where(good[..., None], xy, np.nan)[:, ::every]
        return xy.reshape(len(names), -1, 2), str(tracks)
    return None


def circle_rig_step(folder: Path, spec, known: dict, rims: dict, reports, diameter_m: float):
    """Relate the circle-posed cameras by their common points: (cameras, reports, notes).

    Cameras and reports are None when there are no common points or too few.
    """
    found = common_points(folder, spec)
    if found is None:
        return None, None, []
    common, source = found
    names = [c.name for c in spec.cameras]
    try:
        rig = circle_rig([rims[n] for n in names], [known[n] for n in names], common, diameter_m=diameter_m)
    except CalibrationError as exc:  # the cameras stay posed one by one; the report says why
        return None, None, [f"{source}: the common points could not relate the cameras ({exc})"]
    out = []
    for c, (r, cam, pose) in enumerate(zip(reports, rig.cameras, rig.poses)):
        fig = dict(r.checks["circle"])
        fig.update({"common_points": source, "azimuth_deg": float(rig.azimuth_deg[c]),
                    "vertical_hint_agrees": bool(rig.hint_agrees[c]), "branch_margin": rig.margin})
        fig.update({"expected_scale_error_percent": 100 * pose.scale_sigma, "expected_tilt_error_deg": pose.tilt_sigma_deg})
        if c:
            fig["expected_azimuth_error_deg"] = float(rig.azimuth_sigma_deg[c])
        if c:
            fig["common_rms_px"] = float(rig.rms_px[c])
        out.append(dataclasses.replace(r, camera=cam, method="circle+common", rms_px=pose.rms_px,
                                       point_errors_px=pose.residuals_px, checks={**r.checks, "circle": fig}))
    notes = []
    if rig.margin < 2.0:
        notes.append(f"circle: the two-fold ambiguity is decided by a margin of only {rig.margin:.2f} "
                     f"(common points of {source}); check those points")
    overruled = [n for n, ok in zip(names, rig.hint_agrees) if not ok]
    if overruled:
        notes.append(f"circle: the common points overrule the vertical hint for cameras {', '.join(overruled)} "
                     "(a camera rolled or looking steeply down?)")
    return tuple(rig.cameras), out, notes
