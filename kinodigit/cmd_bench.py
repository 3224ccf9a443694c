"""``kinodigit bench [--quick] [--operator-rounds N] [OUT]``: synthetic scenarios end to end, and a report against the truth.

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
    p.add_argument("--operator-rounds", type=_rounds, default=1, metavar="N",
                   help="review rounds of the simulated operator on a copy of the first scenario (re-clicks of "
                        "lost runs, corrections of vouched-for samples more than 2 px off, re-runs; the report's "
                        "per-round table and operator.csv); 0 skips it (default 1)")
    return p


def _rounds(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {n}")
    return n


def run(args, progress) -> int:
    from .bench import run_bench

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    command = ("kinodigit bench" + (" --quick" if args.quick else "") + f" --operator-rounds {args.operator_rounds}"
               + f" {args.out}")
    _, report = run_bench(args.out, quick=args.quick, command=command, operator_rounds=args.operator_rounds,
                          progress=progress, log=log)
    print(f"wrote {report}")
    return 0
