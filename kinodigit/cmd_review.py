"""``kinodigit review TRIAL``: the local review page to seed, correct and re-track landmarks.

A thin shell over :func:`kinodigit.review.serve_review`: prints the page's
URL (with its token), opens a browser where one exists, and serves until
Ctrl-C. Every click is saved at once to ``seeds.csv`` and ``edits.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["COMMAND", "add_parser", "run"]

COMMAND = "review"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        COMMAND, help="open the review page: seed, correct and re-track landmarks in a local web page",
        description="Serve the trial's review page on 127.0.0.1 (a free port unless --port is given) with a random "
                    "token in its URL, and open it in a browser. Clicks are saved to seeds.csv at once; re-track "
                    "writes out/tracks2d.csv. Stop with Ctrl-C.",
    )
    p.add_argument("trial", type=Path, help="trial folder (see docs/trial-format.md)")
    p.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL only; do not open a browser")
    return p


def run(args, progress) -> int:
    from .review import serve_review
    from .trial import TrialError

    if not (0 <= args.port <= 65535):
        raise TrialError(f"--port: expected 0..65535, got {args.port}")
    if not Path(args.trial).is_dir():
        raise TrialError(f"{args.trial}: no such trial folder")

    def announce(url: str) -> None:
        print(f"review page: {url}", flush=True)
        print("stop with Ctrl-C", file=sys.stderr, flush=True)

    serve_review(args.trial, port=args.port, open_browser=not args.no_browser, announce=announce)
    return 0
