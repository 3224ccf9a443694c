"""Accuracy of 2-D tracks against the ground truth of a synthetic trial.

:func:`tracking_accuracy` turns a tracker's output (positions, status codes,
uncertainties) and the true image points into the figures of the tracker's
acceptance criteria: how many truly visible samples were tracked without a
further click, how large the errors of the confident samples are, whether
every gross error is flagged, whether ``sigma_px`` is calibrated, and how
soon a landmark is found again after an occlusion. Pure functions on
arrays; nothing is read or written.

Definitions (every count is over cameras, frames and landmarks together):

* **confident** sample: status ``SEEDED``, ``CORRECTED`` or ``TRACKED`` with
  a finite position -- a sample a person would not look at again.
  ``PREDICTED`` (a doubtful match), ``INTERPOLATED``, ``LOST`` and
  ``MISSING`` samples are flagged, hence not confident.
* **positioned** sample: any finite position, whatever its status
  (``PREDICTED`` and ``INTERPOLATED`` included).
* **error**: the 2-D distance ``|xy - truth|`` px.
* **gross** error: a confident, visible sample with an error above
  ``gross_px``; a confident sample where the landmark is *not* visible
  (on the synthetic trials: less than half of the marker shows) is counted
  apart (``n_confident_invisible``), and so are those of them more than
  ``gross_px`` from the landmark's true projection (``n_gross_invisible``).
  ``n_gross`` and ``n_gross_invisible`` should be 0: every gross error is
  flagged.
* **sigma calibration**, on the confident visible samples with a finite
  ``sigma_px > 0``: ``sigma_px`` is a per-axis standard deviation, so for
  Gaussian errors each axis error lies within 1 and 2 sigma with
  probabilities ``erf(1 / sqrt 2) = 68.27 %`` and ``erf(2 / sqrt 2) =
  95.45 %``. The radial error ``r`` of an isotropic 2-D Gaussian follows a
  Rayleigh law, ``P(r <= q sigma) = 1 - exp(-q**2 / 2)``, so the radii that
  hold the same probabilities are ``q = sqrt(-2 ln(1 - p))``: 1.515 sigma
  (68.27 %) and 2.486 sigma (95.45 %).
* **occlusion**: a run of frames in which a landmark is not visible in a
  camera, with visible frames before *and* after it (a landmark that only
  enters the view later was never lost, so the first appearance is not an
  occlusion). Its **re-acquisition delay** is the number of frames from the
  first visible frame after it to the first confident sample within that
  visible run (0: confident at once). An occlusion whose following visible
  run has no confident sample is *not re-acquired*.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from calib import Status

__all__ = [
    "RAYLEIGH_1SIGMA",
    "RAYLEIGH_2SIGMA",
    "TrackingAccuracy",
    "accuracy_table",
    "tracking_accuracy",
]

CONFIDENT_STATUSES = (Status.SEEDED, Status.CORRECTED, Status.TRACKED)

#: Gaussian probability of ``|e| <= 1 sigma`` and ``<= 2 sigma`` on one axis.
P_1SIGMA = math.erf(1.0 / math.sqrt(2.0))
P_2SIGMA = math.erf(2.0 / math.sqrt(2.0))
#: Radii (in units of the per-axis sigma) of a 2-D isotropic Gaussian holding
#: the same probabilities: the Rayleigh quantiles ``sqrt(-2 ln(1 - p))``.
RAYLEIGH_1SIGMA = math.sqrt(-2.0 * math.log(1.0 - P_1SIGMA))
RAYLEIGH_2SIGMA = math.sqrt(-2.0 * math.log(1.0 - P_2SIGMA))


@dataclass(frozen=True)
class TrackingAccuracy:
    """The figures of :func:`tracking_accuracy` (the module docstring defines them).

    Attributes
    ----------
    n_visible : int
        Truly visible samples.
    n_confident : int
        Confident visible samples (the error statistics are over these).
    confident_fraction : float
        ``n_confident / n_visible``: visible samples tracked without a
        further click.
    positioned_fraction : float
        Fraction of visible samples with any finite position (``PREDICTED``
        included).
    rms_px, p50_px, p95_px, p99_px, max_px : float, px
        RMS, median, 95th and 99th percentile and maximum of the 2-D error
        of the confident visible samples (NaN when there are none).
    gross_px : float, px
        The gross-error threshold used.
    n_gross : int
        Confident visible samples with an error above ``gross_px``.
    n_confident_invisible : int
        Confident samples where the landmark is not visible.
    n_gross_invisible : int
        Of those, the ones more than ``gross_px`` from the true projection.
    n_sigma : int
        Confident visible samples with a finite ``sigma_px > 0`` (the sigma
        calibration is over these).
    axis_within_1sigma, axis_within_2sigma : float
        Fraction of per-axis errors within 1 and 2 ``sigma_px`` (targets
        68.27 % and 95.45 %).
    radial_within_1sigma, radial_within_2sigma : float
        Fraction of 2-D errors within :data:`RAYLEIGH_1SIGMA` and
        :data:`RAYLEIGH_2SIGMA` times ``sigma_px`` (same targets).
    n_occlusions : int
        Occlusions (invisible runs between visible frames).
    n_reacquired : int
        Occlusions followed by a confident sample in the next visible run.
    reacquire_median_frames, reacquire_max_frames : float, frames
        Median and maximum re-acquisition delay of the re-acquired
        occlusions (NaN when there are none).
    reacquire_within : int, frames
        The delay bound of ``reacquired_within_fraction``.
    reacquired_within_fraction : float
        Fraction of all occlusions re-acquired within ``reacquire_within``
        frames (the not re-acquired ones count against it; NaN without
        occlusions).
    flag_wrong_px : float, px
        A flagged sample is rightly flagged when it is farther than this from
        the truth.
    n_flagged : int
        Flagged samples (``PREDICTED``: a position the tracker doubts),
        visible or not.
    n_flagged_wrong : int
        Of those, the ones more than ``flag_wrong_px`` from the true
        projection (or with no true position).
    flag_precision : float
        ``n_flagged_wrong / n_flagged``: how often a flag points at a wrong
        sample, so that a person's look at it is not wasted (NaN without flags).
    """

    n_visible: int
    n_confident: int
    confident_fraction: float
    positioned_fraction: float
    rms_px: float
    p50_px: float
    p95_px: float
    p99_px: float
    max_px: float
    gross_px: float
    n_gross: int
    n_confident_invisible: int
    n_gross_invisible: int
    n_sigma: int
    axis_within_1sigma: float
    axis_within_2sigma: float
    radial_within_1sigma: float
    radial_within_2sigma: float
    n_occlusions: int
    n_reacquired: int
    reacquire_median_frames: float
    reacquire_max_frames: float
    reacquire_within: int
    reacquired_within_fraction: float
    flag_wrong_px: float = 5.0
    n_flagged: int = 0
    n_flagged_wrong: int = 0
    flag_precision: float = math.nan

    @property
    def n_not_reacquired(self) -> int:
        """Occlusions after which the landmark was never confident again in that visible run."""
        return self.n_occlusions - self.n_reacquired

    def as_dict(self) -> dict:
        """The figures as a plain ``dict`` (JSON-ready; NaN stays a float)."""
        return asdict(self)

    def format_table(self, *, title: str = "tracking accuracy") -> str:
        """A plain-text table of the figures (see :func:`accuracy_table`)."""
        return accuracy_table({title: self})


def _fraction(num, den) -> float:
    return float(num) / float(den) if den else math.nan


def _occlusion_delays(visible: np.ndarray, confident: np.ndarray) -> tuple[int, list[int]]:
    """Number of occlusions and the re-acquisition delays of those re-acquired, over ``(C, T, K)``."""
    C, _, K = visible.shape
    n_occ = 0
    delays: list[int] = []
    for c in range(C):
        for k in range(K):
            vis = visible[c, :, k]
            # edges of visible runs: +1 where a visible run starts, -1 after it ends
            d = np.diff(np.r_[0, vis.astype(np.int8), 0])
            starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
            # every visible run but the first follows an invisible run that follows a visible one
            for start, stop in zip(starts[1:], stops[1:]):
                n_occ += 1
                hit = np.flatnonzero(confident[c, start:stop, k])
                if hit.size:
                    delays.append(int(hit[0]))
    return n_occ, delays


def _gross_hidden(xy, truth, hidden, gross_px: float) -> int:
    """The samples of mask ``hidden`` more than ``gross_px`` from their true projection (one without a true
    position counts)."""
    d = np.hypot(*(xy[hidden] - truth[hidden]).T)
    return int((~(d <= gross_px)).sum())


def tracking_accuracy(xy_px, status, sigma_px, truth_xy_px, visible, *, gross_px: float = 2.0,
                      reacquire_within: int = 3, flag_wrong_px: float = 5.0) -> TrackingAccuracy:
    """Accuracy, flagging, sigma calibration and re-acquisition of 2-D tracks against the truth.

    Parameters
    ----------
    xy_px : (C, T, K, 2) float ndarray, px
        Tracked image points (NaN where missing or lost).
    status : (C, T, K) int ndarray
        ``calib.Status`` codes of the samples.
    sigma_px : (C, T, K) float ndarray, px
        The tracker's per-axis uncertainty (NaN where it has none).
    truth_xy_px : (C, T, K, 2) float ndarray, px
        True image points; finite wherever ``visible``.
    visible : (C, T, K) bool ndarray
        Whether the landmark is truly in view (not occluded, inside the image).
    gross_px : float, px
        Errors above this are gross (> 0).
    reacquire_within : int, frames
        The delay bound for the re-acquired fraction (>= 0).
    flag_wrong_px : float, px
        A flagged sample farther than this from the truth is rightly flagged
        (> 0; issue 21's flag precision uses 5 px).

    Returns
    -------
    TrackingAccuracy
        See the module docstring for the definitions.

    Raises
    ------
    ValueError
        For mismatched shapes, a status code outside ``calib.Status``, a
        visible sample without a finite true position, or a bad option.
    TypeError
        For a non-integer ``status`` or a non-boolean ``visible``.

    Examples
    --------
    One camera, one landmark, 6 frames: hidden at frames 2-3, found again at
    frame 5 (one frame late); the frame-1 sample is 0.3 px off, the others exact.

    >>> T = 6
    >>> truth = np.zeros((1, T, 1, 2))
    >>> vis = np.array([1, 1, 0, 0, 1, 1], bool).reshape(1, T, 1)
    >>> xy = truth.copy(); xy[0, 1, 0, 0] = 0.3; xy[0, 2:5] = np.nan
    >>> st = np.array([1, 3, 6, 6, 6, 3], np.int8).reshape(1, T, 1)
    >>> sig = np.full((1, T, 1), 0.5)
    >>> acc = tracking_accuracy(xy, st, sig, truth, vis)
    >>> acc.n_visible, acc.n_confident, acc.confident_fraction
    (4, 3, 0.75)
    >>> round(acc.max_px, 3), acc.n_gross, acc.n_occlusions, acc.reacquire_max_frames
    (0.3, 0, 1, 1.0)
    >>> round(RAYLEIGH_1SIGMA, 3), round(RAYLEIGH_2SIGMA, 3)
    (1.515, 2.486)
    """
    xy = np.asarray(xy_px, dtype=float)
    truth = np.asarray(truth_xy_px, dtype=float)
    st = np.asarray(status)
    sig = np.asarray(sigma_px, dtype=float)
    vis = np.asarray(visible)
    if xy.ndim != 4 or xy.shape[-1] != 2:
        raise ValueError(f"xy_px: expected shape (C, T, K, 2), got {xy.shape}")
    shape = xy.shape[:3]
    for name, arr, want in (("truth_xy_px", truth, xy.shape), ("status", st, shape),
                            ("sigma_px", sig, shape), ("visible", vis, shape)):
        if arr.shape != want:
            raise ValueError(f"{name}: expected shape {want} like xy_px, got {arr.shape}")
    if not np.issubdtype(st.dtype, np.integer):
        raise TypeError(f"status: expected an integer array of calib.Status codes, got dtype {st.dtype}")
    if st.size and (st.min() < 0 or st.max() > max(Status)):
        raise ValueError(f"status: expected codes in 0..{int(max(Status))}, got {st.min()}..{st.max()}")
    if vis.dtype != bool:
        raise TypeError(f"visible: expected a bool array, got dtype {vis.dtype}")
    bad = vis & ~np.isfinite(truth).all(axis=-1)
    if bad.any():
        c, t, k = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"truth_xy_px: visible samples need a finite true position; camera {c}, frame {t}, "
                         f"landmark {k} is visible but NaN ({int(bad.sum())} such samples)")
    if isinstance(gross_px, bool) or not isinstance(gross_px, int | float) or not (
            math.isfinite(gross_px) and gross_px > 0):
        raise ValueError(f"gross_px: expected a finite number > 0 px, got {gross_px!r}")
    if isinstance(reacquire_within, bool) or not isinstance(reacquire_within, int | np.integer) or reacquire_within < 0:
        raise ValueError(f"reacquire_within: expected an integer >= 0 frames, got {reacquire_within!r}")
    if isinstance(flag_wrong_px, bool) or not isinstance(flag_wrong_px, int | float) or not (
            math.isfinite(flag_wrong_px) and flag_wrong_px > 0):
        raise ValueError(f"flag_wrong_px: expected a finite number > 0 px, got {flag_wrong_px!r}")

    finite = np.isfinite(xy).all(axis=-1)
    confident = finite & np.isin(st, np.asarray(CONFIDENT_STATUSES, dtype=st.dtype))
    conf_vis = confident & vis
    n_visible = int(vis.sum())
    n_conf = int(conf_vis.sum())

    diff = xy[conf_vis] - truth[conf_vis]  # (n_conf, 2)
    err = np.hypot(diff[:, 0], diff[:, 1])
    if err.size:
        p50, p95, p99 = (float(v) for v in np.percentile(err, [50, 95, 99]))
        rms, emax = float(np.sqrt(np.mean(err**2))), float(err.max())
    else:
        rms = p50 = p95 = p99 = emax = math.nan

    s = sig[conf_vis]
    ok = np.isfinite(s) & (s > 0)
    z_axis = np.abs(diff[ok]) / s[ok, None]  # (n_sigma, 2)
    z_rad = err[ok] / s[ok]
    n_sigma = int(ok.sum())

    n_occ, delays = _occlusion_delays(vis, confident)
    dl = np.asarray(delays, dtype=float)
    flagged = finite & (st == Status.PREDICTED)
    n_flag_wrong = _gross_hidden(xy, truth, flagged, flag_wrong_px)
    return TrackingAccuracy(
        n_visible=n_visible,
        n_confident=n_conf,
        confident_fraction=_fraction(n_conf, n_visible),
        positioned_fraction=_fraction((finite & vis).sum(), n_visible),
        rms_px=rms,
        p50_px=p50,
        p95_px=p95,
        p99_px=p99,
        max_px=emax,
        gross_px=float(gross_px),
        n_gross=int((err > gross_px).sum()),
        n_confident_invisible=int((confident & ~vis).sum()),
        n_gross_invisible=_gross_hidden(xy, truth, confident & ~vis, gross_px),
        n_sigma=n_sigma,
        axis_within_1sigma=_fraction((z_axis <= 1.0).sum(), z_axis.size),
        axis_within_2sigma=_fraction((z_axis <= 2.0).sum(), z_axis.size),
        radial_within_1sigma=_fraction((z_rad <= RAYLEIGH_1SIGMA).sum(), n_sigma),
        radial_within_2sigma=_fraction((z_rad <= RAYLEIGH_2SIGMA).sum(), n_sigma),
        n_occlusions=n_occ,
        n_reacquired=len(delays),
        reacquire_median_frames=float(np.median(dl)) if dl.size else math.nan,
        reacquire_max_frames=float(dl.max()) if dl.size else math.nan,
        reacquire_within=int(reacquire_within),
        reacquired_within_fraction=_fraction((dl <= reacquire_within).sum(), n_occ),
        flag_wrong_px=float(flag_wrong_px),
        n_flagged=int(flagged.sum()),
        n_flagged_wrong=n_flag_wrong,
        flag_precision=_fraction(n_flag_wrong, flagged.sum()),
    )


def _pct(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{100 * v:.2f} %"


def _px(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.3f}"


def _frames(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:g}"


_ROWS = (
    ("visible samples", lambda a: f"{a.n_visible:d}"),
    ("tracked without a click", lambda a: _pct(a.confident_fraction)),
    ("  any position (+predicted)", lambda a: _pct(a.positioned_fraction)),
    ("RMS error (px)", lambda a: _px(a.rms_px)),
    ("p50 error (px)", lambda a: _px(a.p50_px)),
    ("p95 error (px)", lambda a: _px(a.p95_px)),
    ("p99 error (px)", lambda a: _px(a.p99_px)),
    ("max error (px)", lambda a: _px(a.max_px)),
    ("unflagged error > gross", lambda a: f"{a.n_gross:d}"),
    ("confident while hidden", lambda a: f"{a.n_confident_invisible:d}"),
    ("  of them > gross", lambda a: f"{a.n_gross_invisible:d}"),
    ("|axis err| <= 1 sigma (68.3)", lambda a: _pct(a.axis_within_1sigma)),
    ("|axis err| <= 2 sigma (95.4)", lambda a: _pct(a.axis_within_2sigma)),
    ("radial <= 1.515 sigma (68.3)", lambda a: _pct(a.radial_within_1sigma)),
    ("radial <= 2.486 sigma (95.4)", lambda a: _pct(a.radial_within_2sigma)),
    ("occlusions", lambda a: f"{a.n_occlusions:d}"),
    ("  not re-acquired", lambda a: f"{a.n_not_reacquired:d}"),
    ("  re-acq. delay median (fr)", lambda a: _frames(a.reacquire_median_frames)),
    ("  re-acq. delay max (fr)", lambda a: _frames(a.reacquire_max_frames)),
    ("  re-acquired within N fr", lambda a: _pct(a.reacquired_within_fraction)),
    ("flagged (predicted)", lambda a: f"{a.n_flagged:d}"),
    ("  flags rightly (> N px off)", lambda a: _pct(a.flag_precision)),
)


def accuracy_table(results) -> str:
    """A plain-text table with one column per :class:`TrackingAccuracy`.

    Parameters
    ----------
    results : mapping str -> TrackingAccuracy
        Column title -> figures, in column order.

    Returns
    -------
    str
        One row per figure; ``-`` where a figure is undefined (NaN).

    Examples
    --------
    >>> truth = np.zeros((1, 2, 1, 2)); vis = np.ones((1, 2, 1), bool)
    >>> acc = tracking_accuracy(truth, np.full((1, 2, 1), 3, np.int8), np.ones((1, 2, 1)), truth, vis)
    >>> print(accuracy_table({"ours": acc}).splitlines()[3])
    tracked without a click           100.00 %
    """
    items = list(dict(results).items())
    if not items:
        raise ValueError("results: expected at least one TrackingAccuracy, got none")
    for name, acc in items:
        if not isinstance(acc, TrackingAccuracy):
            raise TypeError(f"results[{name!r}]: expected a TrackingAccuracy, got {type(acc).__name__}")
    width = max(12, *(len(str(n)) + 2 for n, _ in items))
    label_w = 30
    lines = [f"{'':<{label_w}}" + "".join(f"{n!s:>{width}}" for n, _ in items)]
    lines.append("-" * len(lines[0]))
    for label, fmt in _ROWS:
        if label.startswith("unflagged"):
            label = f"unflagged error > {items[0][1].gross_px:g} px"
        if label.endswith("within N fr"):
            label = label.replace("N", str(items[0][1].reacquire_within))
        lines.append(f"{label:<{label_w}}" + "".join(f"{fmt(a):>{width}}" for _, a in items))
    return "\n".join(lines)
