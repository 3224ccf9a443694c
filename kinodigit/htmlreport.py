"""Self-contained HTML reports: tables, matplotlib figures embedded as PNG, their data as CSV.

Shared by ``kinodigit bench`` (:mod:`kinodigit.bench.report`) and
``kinodigit report`` (:mod:`kinodigit.trial_report`). Figures are made with
``matplotlib.figure.Figure`` (no pyplot: no global state).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
import os
import platform
import subprocess
from pathlib import Path

import numpy as np

from calib import atomic_write_text

__all__ = ["STYLE", "figure", "fmt_cell", "html_table", "machine_info", "png_base64", "write_csv"]

#: The page's style: plain tables, images no wider than the page.
STYLE = ("body{font:14px/1.4 system-ui,sans-serif;margin:24px;max-width:1200px}"
         "table{border-collapse:collapse;font-size:12px;margin:8px 0 20px}td,th{border:1px solid #ccc;"
         "padding:2px 6px;text-align:right}th{background:#f2f2f2}td:first-child,td:nth-child(2){text-align:left}"
         "img{max-width:100%;border:1px solid #ddd;margin:6px 0 18px}code{background:#f4f4f4;padding:0 3px}")


def machine_info() -> dict:
    """The machine and software the run used (named in the report)."""
    import cv2

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                                cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {"cpu": cpu, "cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "opencv": cv2.__version__, "platform": platform.platform(), "git_commit": commit or "unknown"}




def fmt_cell(v, digits=3) -> str:
    """A table cell: integers as they are, floats to ``digits`` decimals, NaN and inf empty."""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return "" if not math.isfinite(v) else f"{v:.0f}" if abs(v) >= 1000 else f"{v:.{digits}f}"
    return str(v)


def write_csv(path: Path, columns, rows) -> None:
    """Write dict ``rows`` as CSV with ``columns`` (floats exact, as ``repr``; NaN empty), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_exact(row[c]) for c in columns])
    atomic_write_text(path, buf.getvalue())


def _exact(v):
    if isinstance(v, float | np.floating):
        return repr(float(v)) if math.isfinite(v) else ""
    return v


def png_base64(fig) -> str:
    """A matplotlib figure as base64 PNG text for an ``<img src="data:image/png;base64,...">``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def figure(w=6.4, h=3.6):
    """A new ``(Figure, Axes)`` of ``w`` x ``h`` inches, without pyplot."""
    from matplotlib.figure import Figure  # no pyplot: no global state

    fig = Figure(figsize=(w, h))
    return fig, fig.add_subplot(1, 1, 1)


def html_table(header, rows) -> str:
    """An HTML table, every cell escaped."""
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt_cell(v))}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


