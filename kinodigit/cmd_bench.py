"""``kinodigit bench [--quick] [OUT]``: synthetic scenarios end to end, and a report against the truth.

A thin shell over :func:`kinodigit.bench.run_bench`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["COMMAND", "add_parser", "run"]

COMMAND = "bench"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        COMMAND, help="run synthetic scenarios end to end and write OUT/report.html against their ground truth",
        description="Render a matrix of synthetic scenarios (camera angle, distance, noise, blur, lens distortion, "
                    "frame rate, two or three cameras, true or estimated calibration), run the whole pipeline on "
                    "each with one simulated click per landmark and camera, and measure every stage against the "
                    "truth beside two baselines (manual digitizing with the paper's operator error; the paper's "
                    "processing). Writes OUT/report.html and CSV files.",
    )
    p.add_argument("out", type=Path, nargs="?", default=Path("kinodigit-bench"),
                   help="output folder (default ./kinodigit-bench; its trials/ holds the rendered scenarios)")
    p.add_argument("--quick", action="store_true", help="a small matrix of short trials (a few minutes)")
    return p


def run(args, progress) -> int:
    from .bench import run_bench

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    command = "kinodigit bench" + (" --quick" if args.quick else "") + f" {args.out}"
    _, report = run_bench(args.out, quick=args.quick, command=command, progress=progress, log=log)
    print(f"wrote {report}")
    return 0
