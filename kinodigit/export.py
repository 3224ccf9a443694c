"""``kinodigit export TRIAL --format c3d|trc``: the 3-D landmarks for other tools.

Reads ``TRIAL/out/points3d.csv`` (smoothed positions by default, ``--raw``
for the triangulated ones) and writes ``TRIAL/out/points3d.c3d`` (ezc3d;
metres, the project's z-up world) or ``TRIAL/out/points3d.trc`` (OpenSim;
``Y`` up by default, see ``kinematics.write_trc``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kinematics import write_c3d, write_trc

from .outputs import read_points3d
from .trial import read_trial

__all__ = ["COMMAND", "add_parser", "export_trial", "run"]

COMMAND = "export"


def export_trial(folder, *, fmt: str, raw: bool = False, axes: str = "opensim", out=None) -> Path:
    """Write the trial's 3-D landmarks as C3D or TRC; returns the path written.

    Parameters
    ----------
    folder : str or Path
        The trial folder (``trial.toml``, ``out/points3d.csv``).
    fmt : {"c3d", "trc"}
    raw : bool
        Export the triangulated (unsmoothed) positions instead of the smoothed ones.
    axes : {"opensim", "world"}
        TRC only: ``Y`` up for OpenSim, or the project's ``z`` up.
    out : str or Path, optional
        Output file; default ``TRIAL/out/points3d.<fmt>``.
    """
    if fmt not in ("c3d", "trc"):
        raise ValueError(f"fmt: expected 'c3d' or 'trc', got {fmt!r}")
    folder = Path(folder)
    spec = read_trial(folder)
    data = read_points3d(folder / "out" / "points3d.csv", spec.landmarks)
    pts = data["raw_m"] if raw else data["smooth_m"]
    path = Path(out) if out is not None else folder / "out" / f"points3d.{fmt}"
    if fmt == "c3d":
        return write_c3d(path, pts, fps=spec.fps, landmarks=spec.landmarks)
    return write_trc(path, pts, fps=spec.fps, landmarks=spec.landmarks, axes=axes)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``export`` to the ``kinodigit`` sub-commands."""
    p = subparsers.add_parser(
        COMMAND, help="export out/points3d.csv as C3D or TRC (OpenSim)",
        description="Write TRIAL/out/points3d.c3d or .trc from TRIAL/out/points3d.csv (smoothed positions).",
    )
    p.add_argument("trial", type=Path, help="trial folder (see docs/trial-format.md)")
    p.add_argument("--format", dest="fmt", choices=("c3d", "trc"), required=True, help="file format")
    p.add_argument("--raw", action="store_true", help="export the unsmoothed triangulated positions")
    p.add_argument("--axes", choices=("opensim", "world"), default="opensim",
                   help="TRC axes: opensim (Y up, default) or world (z up)")
    p.add_argument("--out", type=Path, default=None, help="output file (default TRIAL/out/points3d.<format>)")
    return p


def run(args, progress) -> int:
    """Run ``kinodigit export``; raises an ``INPUT_ERRORS`` exception on bad input."""
    path = export_trial(args.trial, fmt=args.fmt, raw=args.raw, axes=args.axes, out=args.out)
    print(f"wrote {path}")
    return 0
