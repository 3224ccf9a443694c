"""``kinodigit report TRIAL``: ``out/report.html`` of a run on a trial (no truth needed).

A thin shell over :func:`kinodigit.trial_report.write_trial_report`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["COMMAND", "add_parser", "run"]

COMMAND = "report"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        COMMAND, help="write out/report.html of a run: reprojection, ray gaps, flags, segment lengths, CoM",
        description="Read the outputs of `kinodigit run` in TRIAL/out/ and write TRIAL/out/report.html "
                    "(self-contained) with the reprojection errors and ray gaps of the 3-D points, what the tracker "
                    "flagged and lost, the rigid segments' lengths, the trajectories and the centre of mass with its "
                    "uncertainty; each figure's data as out/report_*.csv.",
    )
    p.add_argument("trial", type=Path, help="trial folder with the outputs of `kinodigit run`")
    return p


def run(args, progress) -> int:
    from .trial import TrialError
    from .trial_report import write_trial_report

    if not Path(args.trial).is_dir():
        raise TrialError(f"{args.trial}: no such trial folder")
    print(f"wrote {write_trial_report(args.trial)}")
    return 0
