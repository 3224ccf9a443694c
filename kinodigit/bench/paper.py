"""The paper's Tables 1, 2 and 3: the printed values beside what its formulas (or its own data) give.

Table 1 (length distortion near the field margin) and Table 2 (scale error
of a tilted pattern) are recomputed with :func:`calib.margin_length_distortion`
and :func:`calib.tilt_scale_error` (derived afresh in ``calib.paper_errors``).
Table 3 (the dispersion of a forearm's length over 14 frames, unsmoothed,
3-point Gram, Butterworth) prints only 8 of its 14 values; their spread is
computed here against the printed "sigma" row.
"""

from __future__ import annotations

import math

import numpy as np

from calib import margin_length_distortion, tilt_scale_error

__all__ = ["table1_rows", "table2_rows", "table3_rows", "PAPER_TABLE3"]

#: The printed Table 1: beta (deg) -> d(beta) (%), with the objective's half field a = 2.5 deg.
PAPER_TABLE1 = {0.0: 0.0, 10.0: 1.5, 20.0: 3.7, 30.0: 5.8, 40.0: 9.6}
#: The printed Table 2: tilt (deg) -> scale error (%).
PAPER_TABLE2 = {1.0: 0.02, 2.0: 0.06, 5.0: 0.4, 10.0: 1.5, 20.0: 6.0}
#: The printed Table 3 (mm): the 8 frames shown of 14, the printed mean and "sigma", per column,
#: and the printed maximal deviations (%).
PAPER_TABLE3 = {
    "no smoothing": {"shown": (324, 263, 255, 317, 305, 283, 338, 286), "mean": 286.3, "sigma": 7.6, "max_dev_pct": 18},
    "3-point Gram": {"shown": (318, 274, 272, 287, 292, 277, 282, 297), "mean": 275.9, "sigma": 5.1, "max_dev_pct": 15},
    "Butterworth": {"shown": (323, 285, 277, 290, 297, 290, 283, 288), "mean": 280.2, "sigma": 4.8, "max_dev_pct": 15},
}


def _decimals(printed: float) -> int:
    text = repr(float(printed))
    return max(len(text.split(".")[1].rstrip("0")), 1)


def _check(printed: float, computed: float) -> dict:
    """``rounds_to_print``: the computed value rounds to the printed one; ``misprint``: more than one unit off."""
    n = _decimals(printed)
    return {"rounds_to_print": abs(round(computed, n) - printed) < 1e-9,
            "misprint": abs(computed - printed) > 10.0**-n + 1e-9}


def table1_rows() -> list[dict]:
    """Table 1: beta, printed d, recomputed d (%), whether it rounds to the print, and misprints.

    A misprint is more than one unit of the printed last digit away.

    Examples
    --------
    >>> [(r["beta_deg"], r["rounds_to_print"], r["misprint"]) for r in table1_rows()][1:3]
    [(10.0, False, False), (20.0, False, True)]
    """
    rows = []
    for beta, printed in PAPER_TABLE1.items():
        d = 100.0 * float(margin_length_distortion(beta, half_field_deg=2.5))
        rows.append({"beta_deg": beta, "printed_pct": printed, "computed_pct": d, **_check(printed, d)})
    return rows


def table2_rows() -> list[dict]:
    """Table 2: tilt, printed and recomputed scale error (%), and misprints (none: the print is rounded).

    Examples
    --------
    >>> all(r["rounds_to_print"] and not r["misprint"] for r in table2_rows())
    True
    """
    rows = []
    for tilt, printed in PAPER_TABLE2.items():
        e = 100.0 * float(tilt_scale_error(tilt))
        rows.append({"tilt_deg": tilt, "printed_pct": printed, "computed_pct": e, **_check(printed, e)})
    return rows


def table3_rows(ours: dict | None = None) -> list[dict]:
    """Table 3 per column: the printed mean and sigma, and the spread of the printed values.

    Parameters
    ----------
    ours : dict column -> (mean_mm, sd_mm), optional
        The same statistic from a benchmark run (the left forearm over the
        trial's frames), shown beside the paper's.

    Returns
    -------
    list of dict
        ``column``, ``printed_mean_mm``, ``printed_sigma_mm``,
        ``shown_sd_mm`` (sample SD of the 8 printed values),
        ``max_dev_mm`` (the printed maximal deviation, in mm of the printed
        mean), ``max_dev_over_sigma``, and ``ours_mean_mm``, ``ours_sd_mm``.

    Examples
    --------
    >>> r = table3_rows()[0]
    >>> round(r["shown_sd_mm"], 1), round(r["max_dev_over_sigma"], 1)
    (29.5, 6.8)
    """
    rows = []
    for col, p in PAPER_TABLE3.items():
        shown = np.asarray(p["shown"], float)
        dev = p["max_dev_pct"] / 100.0 * p["mean"]
        mine = (ours or {}).get(col, (math.nan, math.nan))
        rows.append({"column": col, "printed_mean_mm": p["mean"], "printed_sigma_mm": p["sigma"],
                     "shown_sd_mm": float(np.std(shown, ddof=1)), "max_dev_mm": dev,
                     "max_dev_over_sigma": dev / p["sigma"], "ours_mean_mm": mine[0], "ours_sd_mm": mine[1]})
    return rows
