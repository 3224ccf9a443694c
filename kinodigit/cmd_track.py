"""``kinodigit track TRIAL``: track every camera, write ``out/tracks2d.csv`` and a tracking summary.

A thin shell over :func:`kinodigit.pipeline.track_inputs` and
:func:`vision.multiview.tracking.track_summary`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from calib import Status, atomic_write_text

__all__ = ["COMMAND", "add_parser", "run", "format_track_summary", "report_agreement", "report_body", "report_skipped"]

COMMAND = "track"


def add_parser(subparsers) -> argparse.ArgumentParser:
    from .cli import add_tracking_arguments

    p = subparsers.add_parser(
        COMMAND, help="track the seeded landmarks of every camera; write out/tracks2d.csv and a summary",
        description="Track the landmarks seeded in seeds.csv through every camera's frames (one process per "
                    "camera), re-acquire lost landmarks from the other cameras, flag what they contradict, and "
                    "write out/tracks2d.csv and out/track_summary.json (with the settings tree used). An "
                    "interrupted run resumes.",
    )
    p.add_argument("trial", type=Path, help="trial folder (see docs/trial-format.md)")
    add_tracking_arguments(p)
    return p


def format_track_summary(summary: dict) -> str:
    """A short text report of :func:`vision.multiview.tracking.track_summary`."""
    lines = [f"{'camera':<12}{'tracked':>9}{'flagged':>9}{'lost':>9}  (fractions of frames with a sample)"]
    for cam, per in summary["per_camera"].items():
        n = sum(v["frames"] for v in per.values()) or 1
        tr = sum(v["tracked"] * v["frames"] for v in per.values()) / n
        fl = sum(v["flagged"] * v["frames"] for v in per.values()) / n
        lo = sum(v["lost"] * v["frames"] for v in per.values()) / n
        lines.append(f"{cam:<12}{tr:>9.3f}{fl:>9.3f}{lo:>9.3f}")
    worst = sorted(((v["tracked"], c, lm) for c, per in summary["per_camera"].items() for lm, v in per.items()))[:5]
    if worst:
        lines.append("least tracked: " + ", ".join(f"{c}/{lm} {tr:.2f}" for tr, c, lm in worst))
    if summary["look_first"]:
        lines.append("look first at frames: " + ", ".join(str(d["frame"]) for d in summary["look_first"]))
    lines.append(f"cross-camera anchors: {summary['anchors']} in {summary['rounds']} round(s)")
    for msg in summary["skipped"]:
        lines.append(f"skipped: {msg}")
    return "\n".join(lines)


def report_body(body, trial) -> None:
    """One line on stderr for each thing the body model could not do in this trial (``BodyMap.notes``).

    Nothing for ``[body] model = "none"``: the user asked for no anatomy.
    """
    if body is None or body.body.model == "none":
        return
    for note in body.notes:
        print(f"kinodigit: note: {Path(trial) / 'trial.toml'}: {note}", file=sys.stderr)


def report_agreement(tracks, camera_names, trial) -> None:
    """One line on stderr for each camera pair whose calibration disagrees with the tracks (``camera_agreement``)."""
    for p in getattr(tracks, "agreement", ()):
        if p.disagrees:
            print(f"kinodigit: note: {Path(trial) / 'calibration.toml'}: cameras {camera_names[p.a]!r} and "
                  f"{camera_names[p.b]!r} disagree with the footage: the tracks of the same landmarks are "
                  f"{p.offset_px:+.2f} px off each other's epipolar lines (median of {p.n}; spread {p.spread_px:.2f} "
                  f"px, the tracks' sigma allows {p.expected_px:.2f} px); the cross-check allows for it, but the "
                  "3-D points carry it: refine the calibration", file=sys.stderr)


def report_skipped(skipped) -> int:
    """Tell stderr what was skipped, one line each; the exit code: 3 if anything was, else 0."""
    for msg in skipped:
        print(f"kinodigit: skipped: {msg}", file=sys.stderr)
    if skipped:
        print(f"kinodigit: {len(skipped)} input(s) skipped (listed above and in summary.json); the results cover "
              "the rest. Fix or remove them and run again for complete results.", file=sys.stderr)
        return 3
    return 0


def run(args, progress) -> int:
    from vision.multiview import track_summary

    from .cli import cli_settings
    from .pipeline import load_trial_inputs, track_inputs, trial_body
    from .settings import settings_to_dict
    from .tracks_io import write_tracks2d
    from .trial import TrialError

    inputs = load_trial_inputs(args.trial)
    spec = inputs.spec
    try:
        settings = cli_settings(args, spec.settings)
    except ValueError as exc:
        raise TrialError(str(exc)) from None
    tracks = track_inputs(inputs, settings=settings, workers=args.workers, resume=not args.no_resume,
                          progress=progress)
    body = trial_body(spec, settings)
    out = Path(args.trial) / "out"
    out.mkdir(exist_ok=True)
    paths = [write_tracks2d(out / "tracks2d.csv", spec, tracks.xy_px, tracks.score, tracks.sigma_px, tracks.status)]
    summary = track_summary(tracks, spec.camera_names, spec.landmarks)
    summary["skipped"] = list(inputs.skipped) + summary["skipped"]
    summary = {"format_version": 1, "trial": spec.name, "n_frames": int(tracks.status.shape[1]),
               "status_counts": {st.label: int((tracks.status == st).sum()) for st in Status},
               "median_sigma_px": float(np.nanmedian(np.where(tracks.status == Status.TRACKED, tracks.sigma_px, np.nan)))
               if (tracks.status == Status.TRACKED).any() else None,
               **summary, "body": body.summary(), "settings": settings_to_dict(settings),
               "timings_s": tracks.timings_s}
    paths.append(atomic_write_text(out / "track_summary.json", json.dumps(summary, indent=2) + "\n"))
    progress.close()
    print(format_track_summary(summary))
    for p in paths:
        print(f"wrote {p}")
    if not body.rigid_pairs:
        report_body(body, args.trial)
    report_agreement(tracks, spec.camera_names, args.trial)
    return report_skipped(summary["skipped"])
