"""``kinodigit calibrate-lens IMAGES... --board SPEC``: one camera's lens from board images; writes ``lens.toml``.

``IMAGES`` are image files, folders of images or videos (every ``--step``-th
frame). The board is found in each (``calib.detect_board``), the lens fitted
(``calib.calibrate_lens``: the distortion model chosen by the data unless
``--distortion`` says, the principal point and the aspect ratio optionally
held, bad views rejected by their residuals), and ``lens.toml`` written in
the format of ``calibration.toml`` (one camera, its pose at the origin; an
``[extra]`` table with the board, the views and their residuals). The other
methods take it as a known lens: ``kinodigit calibrate TRIAL --lens
CAMERA=lens.toml`` (:func:`read_lens_options`).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from calib import (
    DISTORTION_MODELS,
    CalibrationError,
    calibrate_lens,
    detect_board,
    parse_board_spec,
    read_calibration,
    write_calibration,
)

from .trial import TrialError

__all__ = ["COMMAND", "MAX_VIEWS", "add_parser", "board_argument", "lens_images", "read_lens_options", "run"]

COMMAND = "calibrate-lens"
#: Views with the board given to the fit at most (spread over the images).
MAX_VIEWS = 60


def board_argument(text: str):
    """An argparse type: a board specification (``calib.parse_board_spec``)."""
    try:
        return parse_board_spec(text)
    except (ValueError, TypeError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def lens_images(paths, *, step: int = 1):
    """``(label, 8-bit grey image)`` pairs of image files, image folders and videos (every ``step``-th frame).

    Raises
    ------
    TrialError
        A path that does not exist, or an image of another size than the first.
    """
    import cv2

    from vision import IMAGE_SUFFIXES, FrameError, list_frame_files, open_frames

    size = None
    for p in (Path(x) for x in paths):
        if not p.exists():
            raise TrialError(f"{p}: no such file or folder (expected board images, folders of them or videos)")
        if p.is_dir():
            items = [(str(f), None) for f in list_frame_files(p)]
        elif p.suffix.lower() in IMAGE_SUFFIXES:
            items = [(str(p), None)]
        else:
            src = open_frames(p)
            items = [(f"{p} frame {i}", (src, i)) for i in range(0, len(src), step)]
        for label, where in items:
            if where is None:
                img = cv2.imread(label, cv2.IMREAD_GRAYSCALE)
                if img is None:
                    raise TrialError(f"{label}: not an image OpenCV can read")
            else:
                try:
                    img = np.clip(np.rint(where[0][where[1]] * 255.0), 0, 255).astype(np.uint8)
                except FrameError:
                    continue
            s = (img.shape[1], img.shape[0])
            if size is not None and s != size:
                raise TrialError(f"{label}: {s[0]}x{s[1]} px, the first image is {size[0]}x{size[1]} px (expected "
                                 "one camera's images, all of one size)")
            size = s
            yield label, img


def read_lens_options(values, camera_names) -> dict:
    """Known lenses from ``--lens`` values: ``FILE`` (its cameras by name) or ``CAMERA=FILE`` (a one-camera file).

    Returns
    -------
    dict camera name -> Camera
        Poses at the origin.

    Raises
    ------
    TrialError
        A missing or malformed file, a camera not in the trial, ``CAMERA=FILE``
        with a file of several cameras.
    """
    out = {}
    names = set(camera_names)
    for value in values or ():
        camera, sep, file = value.partition("=")
        if not sep:
            camera, file = "", value
        path = Path(file)
        cams = read_calibration(path)
        if camera:
            if camera not in names:
                raise TrialError(f"--lens {value}: camera {camera!r} is not in trial.toml")
            if len(cams) != 1:
                raise TrialError(f"{path}: --lens {camera}=FILE expects a file of one camera, it has {len(cams)}")
            out[camera] = cams[0].replace(name=camera, rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
            continue
        known = [c for c in cams if c.name in names]
        if not known:
            raise TrialError(f"{path}: none of its cameras ({', '.join(c.name for c in cams)}) is in trial.toml "
                             "(use --lens CAMERA=FILE)")
        for c in known:
            out[c.name] = c.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
    return out


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``calibrate-lens`` to the ``kinodigit`` sub-commands."""
    p = subparsers.add_parser(
        COMMAND, help="calibrate one camera's lens from board images; write lens.toml",
        description="Find the board in every image (files, folders, or every --step-th frame of videos) and fit the "
                    "lens: focal lengths, principal point, distortion (the model chosen by the data unless "
                    "--distortion says). Writes lens.toml (the format of calibration.toml, one camera), which "
                    "kinodigit calibrate --lens CAMERA=lens.toml uses as the known lens.",
    )
    p.add_argument("images", nargs="+", type=Path, help="board images, folders of them, or videos")
    p.add_argument("--board", required=True, type=board_argument, metavar="SPEC",
                   help="checkerboard:COLSxROWS:SQUARE_M (inner corners) or "
                        "charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT[:legacy][:ids=N] (squares)")
    p.add_argument("--out", type=Path, default=Path("lens.toml"), help="the lens file to write (default ./lens.toml)")
    p.add_argument("--camera", default="lens", help="the camera's name in the file (default lens)")
    p.add_argument("--distortion", choices=("auto",) + tuple(DISTORTION_MODELS), default="auto",
                   help="distortion coefficients estimated (default auto: chosen by the data)")
    p.add_argument("--principal-point", choices=("free", "centre"), default="free",
                   help="estimate the principal point (default) or hold it at the image centre")
    p.add_argument("--aspect", choices=("free", "square"), default="free",
                   help="estimate fx and fy (default) or hold them equal")
    p.add_argument("--step", type=int, default=10, help="every STEP-th frame of a video (default 10)")
    return p


def run(args, progress) -> int:
    """Run ``kinodigit calibrate-lens``; raises an ``INPUT_ERRORS`` exception on bad input."""
    if args.step < 1:
        raise TrialError(f"--step: expected a positive number of frames, got {args.step}")
    labels, views, size = [], [], None
    board = args.board
    for label, img in lens_images(args.images, step=args.step):
        size = (img.shape[1], img.shape[0])
        v = detect_board(img, board)
        labels.append(label)
        views.append(v)
    if not labels:
        raise TrialError("no images given")
    found = [k for k, v in enumerate(views) if v is not None]
    if not found:
        raise TrialError(f"{args.images[0]}: the board {board} was never found in {len(labels)} images (checkerboards "
                         "count inner corners, ChArUco boards squares; check the dictionary and the legacy flag)")
    if len(found) > MAX_VIEWS:
        found = [found[int(round(i))] for i in np.linspace(0, len(found) - 1, MAX_VIEWS)]
    obj = board.object_points_m
    try:
        lens = calibrate_lens([views[k].corners_px for k in found], [obj[views[k].ids] for k in found],
                              image_size=size, name=args.camera, model=args.distortion,
                              fix_principal_point=args.principal_point == "centre",
                              fix_aspect_ratio=args.aspect == "square")
    except CalibrationError as exc:
        raise TrialError(f"{args.images[0]}: {exc}") from None
    used = [labels[k] for k, u in zip(found, lens.used) if u]
    rejected = [labels[k] for k, u in zip(found, lens.used) if not u]
    extra = {"board": str(board), "images": len(labels), "views_found": len([v for v in views if v is not None]),
             "views_used": len(used), "rms_px": lens.rms_px, "distortion_model": lens.model,
             "model_scores": {k: float(v) for k, v in lens.model_scores.items()},
             "views": [{"image": labels[k], "rms_px": float(r), "used": bool(u)}
                       for k, r, u in zip(found, lens.view_rms_px, lens.used) if math.isfinite(r)],
             "not_found": [labels[k] for k, v in enumerate(views) if v is None]}
    path = write_calibration(args.out, [lens.camera], extra=extra)
    cam = lens.camera
    print(f"camera {cam.name}: focal {cam.fx_px:.2f} x {cam.fy_px:.2f} px, principal point ({cam.cx_px:.2f}, "
          f"{cam.cy_px:.2f}) px, distortion {lens.model} {[round(float(d), 6) for d in cam.dist]}")
    print(f"board found in {extra['views_found']} of {len(labels)} images, {len(used)} used, RMS {lens.rms_px:.3f} px")
    for label in rejected:
        print(f"rejected by its residual: {label}")
    print(f"wrote {path}")
    return 0
