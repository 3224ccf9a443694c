"""``kinodigit sync TRIAL``: measure the cameras' time offsets from the tracked landmarks and write them.

A thin shell over :func:`kinodigit.alignment.estimate_trial_offsets`: it
reads ``out/tracks2d.csv`` (the vouched-for samples; ``kinodigit track``
writes it), maps each camera's samples into its reference geometry where its
frames move (the registration of ``kinodigit.alignment``, cached), finds
each camera's offset relative to the first (``docs/alignment.md``), writes
them into ``trial.toml`` (an offset within ``sync.significance_sigma`` of its
uncertainty of zero as 0) as ``[[cameras]] time_offset_s`` (the old file kept
as ``trial.previous.toml``) and prints them. ``kinodigit run`` then
triangulates every camera's samples at the trial's common times.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

__all__ = ["COMMAND", "PREVIOUS_FILE", "add_parser", "format_offsets", "run"]

COMMAND = "sync"
#: The ``trial.toml`` that ``kinodigit sync`` replaced.
PREVIOUS_FILE = "trial.previous.toml"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        COMMAND, help="measure the cameras' time offsets from the tracked landmarks; write them into trial.toml",
        description="Find when each camera's frame 0 was exposed relative to the first camera's, from the "
                    "landmarks in out/tracks2d.csv (the offset that makes the cameras' viewing rays meet best: "
                    "whole frames first, then sub-frame, with its uncertainty), write them into trial.toml as "
                    "[[cameras]] time_offset_s (the old file kept as trial.previous.toml) and print them.",
    )
    p.add_argument("trial", type=Path, help="trial folder (see docs/trial-format.md), already tracked")
    p.add_argument("--dry-run", action="store_true", help="print the offsets; do not change trial.toml")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", dest="assignments",
                   help="set one key of the settings tree (e.g. sync.max_offset_s=0.5; repeat as needed)")
    return p


def format_offsets(names, fps, offsets) -> str:
    """A text table of :class:`kinematics.TimeOffsets` (one line per camera, then per pair)."""
    lines = [f"{'camera':<12}{'offset (ms)':>13}{'sigma (ms)':>12}{'frames':>10}"]
    for name, f, o, s in zip(names, fps, offsets.offsets_s, offsets.sigma_s):
        if math.isfinite(o):
            lines.append(f"{name:<12}{1e3 * o:>13.3f}{1e3 * s:>12.3f}{o * f:>10.3f}")
        else:
            lines.append(f"{name:<12}{'unknown':>13}")
    for p in offsets.pairs:
        lines.append(f"pair {names[p.i]}-{names[p.j]}: {1e3 * p.offset_s:.3f} +- {1e3 * p.sigma_s:.3f} ms from "
                     f"{p.n_samples} landmark-frames, RMS ray gap {1e3 * p.rms_gap_m:.2f} mm")
    lines += [f"note: {n}" for n in offsets.notes]
    return "\n".join(lines)


def run(args, progress) -> int:
    from calib import atomic_write_bytes

    from .alignment import estimate_trial_offsets, register_inputs, to_reference_coordinates
    from .pipeline import load_trial_inputs
    from .settings import apply_overrides
    from .tracks_io import read_tracks2d
    from .trial import TrialError, write_trial

    folder = Path(args.trial)
    inputs = load_trial_inputs(folder)
    spec = inputs.spec
    try:
        settings = apply_overrides(spec.settings, args.assignments)
    except ValueError as exc:
        raise TrialError(str(exc)) from None
    if len(spec.cameras) < 2:
        raise TrialError(f"{folder / 'trial.toml'}: one camera: there is nothing to synchronise it with")
    path = folder / "out" / "tracks2d.csv"
    if not path.is_file():
        raise TrialError(f"{path}: no tracks (expected out/tracks2d.csv: run kinodigit track {folder} first)")
    xy, _, sigma, status = read_tracks2d(path, spec, inputs.n_frames)
    registrations = register_inputs(inputs, settings=settings, progress=progress)
    xy_ref, _ = to_reference_coordinates(xy, sigma, registrations)
    offsets = estimate_trial_offsets(spec, inputs.cameras, xy_ref, status, settings)
    progress.close()
    print(format_offsets(spec.camera_names, spec.camera_fps, offsets))
    unknown = [n for n, o in zip(spec.camera_names, offsets.offsets_s) if not math.isfinite(o)]
    if unknown:
        raise TrialError(f"{path}: camera(s) {', '.join(unknown)}: too few landmark-frames seen together with the "
                         f"other cameras at any offset within +-{settings.sync.max_offset_s:g} s (track more of "
                         "them, or raise sync.max_offset_s)")
    if args.dry_run:
        return 0
    base = spec.cameras[0].time_offset_s
    zero = [abs(o) <= settings.sync.significance_sigma * s for o, s in zip(offsets.offsets_s, offsets.sigma_s)]
    for name, z, o in zip(spec.camera_names[1:], zero[1:], offsets.offsets_s[1:]):
        if z:
            print(f"camera {name}: {1e3 * o:.3f} ms is within {settings.sync.significance_sigma:g} sigma of zero; "
                  "written as in step with the first camera")
    cameras = tuple(dataclasses.replace(c, time_offset_s=round(base + (0.0 if z else float(o)), 7))
                    for c, o, z in zip(spec.cameras, offsets.offsets_s, zero))
    trial_toml = folder / "trial.toml"
    atomic_write_bytes(folder / PREVIOUS_FILE, trial_toml.read_bytes())
    write_trial(folder, dataclasses.replace(spec, cameras=cameras))
    print(f"wrote {trial_toml} (the old one kept as {folder / PREVIOUS_FILE})")
    return 0
