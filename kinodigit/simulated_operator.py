"""The simulated operator: the clicks a person would make on a synthetic trial, and the rounds of review.

A person digitizing a trial with kinodigit clicks each landmark once per
camera, lets the tracker run, then steps through what the tracker says and
clicks again where it is wrong. The simulated operator does the same against
the synthetic truth (``truth/truth.npz``):

* :func:`simulated_clicks` -- one click per landmark and camera at its first
  visible frame (the seeds);
* :func:`operator_reclicks` -- a click at the first frame of every run of
  frames in which a landmark is in view but has no vouched-for sample (lost
  or flagged);
* :func:`operator_corrections` -- a ``CORRECTED`` click at every visible,
  vouched-for sample that is not itself a click and is more than
  ``max_error_px`` from the truth. Where a landmark is *hidden* (not visible
  in the truth) but the tracker vouches for a sample more than
  ``max_error_px`` from its true, hidden, position, the operator estimates
  where it is (with ``estimate_sigma_px``; :func:`operator_rounds` does): an
  ``ESTIMATED`` click at the truth plus Gaussian noise of that sigma, which
  the pipeline puts there and which flags the tracked run through it
  (:func:`vision.apply_estimates`). The operator's own estimates are
  theirs, not the tracker's errors, and are never counted as gross errors;
* :func:`score_round` -- coverage and gross errors of one run;
* :func:`operator_rounds` -- the whole loop on a trial folder: seed, run,
  re-click and correct, re-run, up to ``rounds`` times, one
  :class:`OperatorRound` per run.

Every click is the truth plus Gaussian click noise (``click_sigma_px`` per
axis: :func:`click_sigma_for`). The operator's own clicks are never
corrected: a person cannot click a point better than their click error, so a
click more than ``max_error_px`` off stays, and counts as a gross error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib import CLICKED, Status, vouched

from .evaluate import load_truth
from .pipeline import RunResult, run_trial
from .trial import Seed, read_trial, write_seeds

__all__ = [
    "FEATURE_CLICK_SIGMA_PX",
    "MARKER_CLICK_SIGMA_PX",
    "OperatorRound",
    "OperatorRounds",
    "ROUND_COLUMNS",
    "RoundScore",
    "click_sigma_for",
    "format_rounds",
    "operator_corrections",
    "operator_reclicks",
    "operator_rounds",
    "round_rows",
    "score_round",
    "simulated_clicks",
]

#: Per-axis error of a simulated click on a marker's centre (px).
MARKER_CLICK_SIGMA_PX = 0.5
#: Per-axis error of a simulated click on a joint centre without a marker (px): a person judging it.
FEATURE_CLICK_SIGMA_PX = 1.0


def click_sigma_for(synth_settings=None) -> float:
    """The simulated operator's click error for a synthetic trial: 0.5 px on markers, 1 px markerless.

    Examples
    --------
    >>> from vision.synth import look_settings
    >>> click_sigma_for(), click_sigma_for(look_settings("markerless"))
    (0.5, 1.0)
    """
    if synth_settings is not None and not synth_settings.markers:
        return FEATURE_CLICK_SIGMA_PX
    return MARKER_CLICK_SIGMA_PX


def _check_sigma(click_sigma_px) -> float:
    if isinstance(click_sigma_px, bool) or not isinstance(click_sigma_px, int | float | np.floating | np.integer):
        raise TypeError(f"click_sigma_px: expected a number of px, got {type(click_sigma_px).__name__}")
    if not np.isfinite(click_sigma_px) or click_sigma_px < 0:
        raise ValueError(f"click_sigma_px: expected a finite number >= 0 px, got {click_sigma_px}")
    return float(click_sigma_px)


def _check_arrays(tracks_px, status2d, points2d_px, visible):
    """The arrays as float / int / bool ndarrays, with matching (C, T, K[, 2]) shapes (ValueError naming them)."""
    tracks = np.asarray(tracks_px, dtype=float)
    truth = np.asarray(points2d_px, dtype=float)
    vis = np.asarray(visible)
    status = np.asarray(status2d)
    if truth.ndim != 4 or truth.shape[-1] != 2 or tracks.shape != truth.shape or vis.shape != truth.shape[:3] \
            or status.shape != truth.shape[:3]:
        raise ValueError(
            f"tracks_px, status2d, points2d_px, visible: expected shapes (C, T, K, 2), (C, T, K), (C, T, K, 2), "
            f"(C, T, K), got {tracks.shape}, {status.shape}, {truth.shape}, {vis.shape}"
        )
    if vis.dtype != bool:
        raise TypeError(f"visible: expected a bool array, got dtype {vis.dtype}")
    if not np.issubdtype(status.dtype, np.integer):
        raise TypeError(f"status2d: expected an integer array of calib.Status codes, got dtype {status.dtype}")
    return tracks, status, truth, vis


def _check_max_error(max_error_px) -> float:
    if isinstance(max_error_px, bool) or not isinstance(max_error_px, int | float | np.floating | np.integer):
        raise TypeError(f"max_error_px: expected a number of px, got {type(max_error_px).__name__}")
    if not np.isfinite(max_error_px) or max_error_px <= 0:
        raise ValueError(f"max_error_px: expected a finite number > 0 px, got {max_error_px}")
    return float(max_error_px)


def simulated_clicks(points2d_px, visible, *, click_sigma_px: float = 0.5, seed: int = 0) -> list[Seed]:
    """Simulated operator clicks: one per landmark and camera, at its first visible frame.

    Parameters
    ----------
    points2d_px : (C, T, K, 2) float, px
        True image positions.
    visible : (C, T, K) bool
    click_sigma_px : float, px
        Standard deviation of the click error per image axis (Gaussian).
    seed : int
        Seed of the ``np.random.default_rng`` that draws the click errors.

    Returns
    -------
    list of Seed
        Landmarks never visible in a camera get no click there.

    Examples
    --------
    >>> pts = np.zeros((1, 3, 1, 2)); vis = np.array([[[False], [True], [True]]])
    >>> [(s.camera, s.frame, s.landmark) for s in simulated_clicks(pts, vis, click_sigma_px=0.0)]
    [(0, 1, 0)]
    """
    pts = np.asarray(points2d_px, dtype=float)
    vis = np.asarray(visible, dtype=bool)
    if pts.ndim != 4 or pts.shape[-1] != 2 or vis.shape != pts.shape[:3]:
        raise ValueError(
            f"points2d_px, visible: expected shapes (C, T, K, 2) and (C, T, K), got {pts.shape} and {vis.shape}"
        )
    sigma = _check_sigma(click_sigma_px)
    rng = np.random.default_rng(seed)
    C, T, K, _ = pts.shape
    seeds = []
    for c in range(C):
        for k in range(K):
            frames = np.flatnonzero(vis[c, :, k])
            if frames.size == 0:
                continue
            t = int(frames[0])
            x, y = pts[c, t, k] + rng.normal(0.0, sigma, 2)
            seeds.append(Seed(c, t, k, float(x), float(y)))
    return seeds


def operator_reclicks(tracks_px, points2d_px, visible, *, click_sigma_px: float = 0.5, seed: int = 0,
                      min_run: int = 3) -> list[Seed]:
    """Clicks a simulated operator adds where the tracker lost a landmark that is in view.

    For every camera and landmark, each run of at least ``min_run`` frames in
    which the landmark is visible but has no tracked position gets one click
    (truth plus Gaussian noise) at the run's first frame, as an operator
    stepping through the flagged gaps would do.

    Parameters
    ----------
    tracks_px : (C, T, K, 2) float, px
        The tracker's output (NaN where lost or missing; pass NaN where it
        does not vouch for the sample either).
    points2d_px : (C, T, K, 2) float, px
        True image positions.
    visible : (C, T, K) bool
    click_sigma_px : float, px
    seed : int
    min_run : int, frames
        Shorter gaps are left to gap filling.

    Returns
    -------
    list of Seed

    Examples
    --------
    >>> truth = np.zeros((1, 6, 1, 2)); vis = np.ones((1, 6, 1), bool)
    >>> tracks = truth.copy(); tracks[0, 2:5] = np.nan
    >>> [s.frame for s in operator_reclicks(tracks, truth, vis, click_sigma_px=0.0)]
    [2]
    """
    tracks = np.asarray(tracks_px, dtype=float)
    truth = np.asarray(points2d_px, dtype=float)
    vis = np.asarray(visible, dtype=bool)
    if tracks.shape != truth.shape or vis.shape != truth.shape[:3]:
        raise ValueError(
            f"tracks_px, points2d_px, visible: expected shapes (C, T, K, 2) twice and (C, T, K), got "
            f"{tracks.shape}, {truth.shape}, {vis.shape}"
        )
    sigma = _check_sigma(click_sigma_px)
    if isinstance(min_run, bool) or not isinstance(min_run, int | np.integer) or min_run < 1:
        raise ValueError(f"min_run: expected a whole number of frames >= 1, got {min_run!r}")
    rng = np.random.default_rng(seed)
    need = vis & ~np.isfinite(tracks).all(axis=-1)
    seeds = []
    C, T, K = vis.shape
    for c in range(C):
        for k in range(K):
            d = np.diff(np.r_[0, need[c, :, k].astype(np.int8), 0])
            for start, stop in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
                if stop - start >= min_run:
                    x, y = truth[c, start, k] + rng.normal(0.0, sigma, 2)
                    seeds.append(Seed(c, int(start), k, float(x), float(y)))
    return seeds


def _wrong(tracks, status, truth, max_error_px):
    """(C, T, K) bool: vouched-for samples farther than ``max_error_px`` from the truth (or with no position);
    the operator's estimates of hidden landmarks are theirs, not wrong samples of the tracker."""
    err = np.linalg.norm(tracks - truth, axis=-1)
    with np.errstate(invalid="ignore"):
        return vouched(status) & (status != Status.ESTIMATED) & ~(err <= max_error_px), err


def operator_corrections(tracks_px, status2d, points2d_px, visible, *, max_error_px: float = 2.0,
                         click_sigma_px: float = 0.5, seed: int = 0,
                         estimate_sigma_px: float | None = None) -> list[Seed]:
    """Corrections a simulated operator makes where the tracker vouches for a wrong position.

    Every sample that is vouched for (``calib.vouched``: seeded, corrected,
    tracked), is not itself a click (``calib.CLICKED``) or an estimate, is
    visible, and lies more than ``max_error_px`` from the truth (or has no
    position) gets a ``Status.CORRECTED`` click at the truth plus Gaussian
    click noise. With ``estimate_sigma_px``, such a sample where the
    landmark is hidden gets a ``Status.ESTIMATED`` click at the truth plus
    Gaussian noise of that sigma (a person's estimate of a point they cannot
    see); without, hidden samples get nothing. The operator's own clicks are
    not corrected.

    Parameters
    ----------
    tracks_px : (C, T, K, 2) float, px
        The tracker's output.
    status2d : (C, T, K) int
        Its ``calib.Status`` codes.
    points2d_px : (C, T, K, 2) float, px
        True image positions.
    visible : (C, T, K) bool
    max_error_px : float, px
        A sample farther than this from the truth is wrong (strictly farther).
    click_sigma_px : float, px
        Standard deviation of the click error per image axis.
    seed : int
        Seed of the ``np.random.default_rng`` that draws the click errors.
    estimate_sigma_px : float, px, optional
        Per-axis error of the operator's estimates of hidden landmarks; None:
        no estimates.

    Returns
    -------
    list of Seed
        Sorted by camera, frame, landmark; ``Status.CORRECTED``, or
        ``Status.ESTIMATED`` where the landmark is hidden.

    Examples
    --------
    >>> truth = np.zeros((1, 3, 1, 2)); vis = np.ones((1, 3, 1), bool)
    >>> tracks = truth.copy(); tracks[0, 2, 0] = (3.0, 0.0)
    >>> status = np.array([[[1], [3], [3]]], np.int8)  # seeded, tracked, tracked
    >>> [(s.frame, s.x_px, s.status) for s in operator_corrections(tracks, status, truth, vis, click_sigma_px=0.0)]
    [(2, 0.0, 2)]
    """
    tracks, status, truth, vis = _check_arrays(tracks_px, status2d, points2d_px, visible)
    limit = _check_max_error(max_error_px)
    sigma = _check_sigma(click_sigma_px)
    est_sigma = None if estimate_sigma_px is None else _check_sigma(estimate_sigma_px)
    wrong, _ = _wrong(tracks, status, truth, limit)
    mine = wrong & ~np.isin(status, CLICKED)
    todo = np.argwhere(mine & (vis if est_sigma is None else np.isfinite(truth).all(axis=-1)))  # C-order
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, (len(todo), 2))
    out = []
    for (c, t, k), (dx, dy) in zip(todo, noise):
        seen = bool(vis[c, t, k])
        g = sigma if seen else est_sigma
        out.append(Seed(int(c), int(t), int(k), float(truth[c, t, k, 0] + g * dx), float(truth[c, t, k, 1] + g * dy),
                        status=int(Status.CORRECTED if seen else Status.ESTIMATED)))
    return out


@dataclass(frozen=True)
class RoundScore:
    """How one run's 2-D samples stand against the truth (:func:`score_round`).

    Attributes
    ----------
    coverage : float
        Share of the visible samples that are vouched for and within
        ``max_error_px`` of the truth (0 to 1; NaN with no visible sample).
    gross_visible, gross_hidden : int
        Vouched-for samples more than ``max_error_px`` from the truth (or
        with no position), where the landmark is visible and where it is hidden.
    wrong_outside : int
        Those of them (visible and hidden) that are not at a sample of
        ``clicked``: the wrong samples "elsewhere" than the clicks.
    """

    coverage: float
    gross_visible: int
    gross_hidden: int
    wrong_outside: int


def score_round(tracks_px, status2d, points2d_px, visible, *, clicked=None, max_error_px: float = 2.0) -> RoundScore:
    """Coverage and gross errors of a run's 2-D samples against the truth.

    Parameters
    ----------
    tracks_px : (C, T, K, 2) float, px
    status2d : (C, T, K) int
        ``calib.Status`` codes.
    points2d_px : (C, T, K, 2) float, px
        True image positions.
    visible : (C, T, K) bool
    clicked : (C, T, K) bool, optional
        The samples clicked in the round (left out of ``wrong_outside``);
        default none.
    max_error_px : float, px

    Returns
    -------
    RoundScore

    Examples
    --------
    >>> truth = np.zeros((1, 4, 1, 2)); vis = np.array([True, True, True, False]).reshape(1, 4, 1)
    >>> tracks = truth.copy(); tracks[0, 1:, 0, 0] = (0.5, 2.5, 9.0)
    >>> score_round(tracks, np.full((1, 4, 1), 3, np.int8), truth, vis)
    RoundScore(coverage=0.6666666666666666, gross_visible=1, gross_hidden=1, wrong_outside=2)
    """
    tracks, status, truth, vis = _check_arrays(tracks_px, status2d, points2d_px, visible)
    limit = _check_max_error(max_error_px)
    if clicked is None:
        clicked = np.zeros(vis.shape, bool)
    clicked = np.asarray(clicked)
    if clicked.shape != vis.shape or clicked.dtype != bool:
        raise ValueError(f"clicked: expected a bool array of shape {vis.shape}, got {clicked.dtype} {clicked.shape}")
    wrong, err = _wrong(tracks, status, truth, limit)
    n_visible = int(vis.sum())
    with np.errstate(invalid="ignore"):
        good = vis & vouched(status) & (err <= limit)
    coverage = float(good.sum()) / n_visible if n_visible else float("nan")
    return RoundScore(coverage, int((wrong & vis).sum()), int((wrong & ~vis).sum()), int((wrong & ~clicked).sum()))


@dataclass(frozen=True)
class OperatorRound:
    """One run of :func:`operator_rounds`: the clicks that led to it, and how it stands.

    Attributes
    ----------
    round : int
        0 for the run on the first clicks, then 1, 2, ... for the review rounds.
    new_seeds, corrections : int
        Clicks added before this run: seeds (round 0: one per landmark and
        camera; later: re-clicks of lost runs) and ``CORRECTED`` clicks.
    clicks : int
        All clicks so far (every round's, this one's included).
    clicks_share : float
        ``clicks`` over the clicks of a fully manual digitization (every
        visible sample once: ``truth.visible.sum()``), 0 to 1.
    coverage : float
        Share of the visible samples vouched for and within ``max_error_px``.
    gross_visible, gross_hidden : int
        Vouched-for samples more than ``max_error_px`` off, visible and hidden.
    wrong_outside : int
        Those (visible and hidden) outside the samples clicked in this round.
    wrong_outside_before : int or None
        The same samples' count in the run before (None in round 0): a
        round converges where ``wrong_outside <= wrong_outside_before``.
    """

    round: int
    new_seeds: int
    corrections: int
    clicks: int
    clicks_share: float
    coverage: float
    gross_visible: int
    gross_hidden: int
    wrong_outside: int
    wrong_outside_before: int | None

    @property
    def clean(self) -> bool:
        """No vouched-for sample more than ``max_error_px`` off, visible or hidden."""
        return self.gross_visible == 0 and self.gross_hidden == 0


@dataclass(frozen=True)
class OperatorRounds:
    """What :func:`operator_rounds` did and measured.

    Attributes
    ----------
    rounds : tuple of OperatorRound
        One per run, round 0 first.
    full_manual_clicks : int
        Clicks of a fully manual digitization: every visible sample once.
    seeds : tuple of Seed
        The clicks of the last run (seeds.csv as written).
    last_run : RunResult
        The last run's result (not written to ``out/``).
    timings_s : dict stage -> s
        Wall time per pipeline stage, summed over the runs.
    max_error_px, coverage_target : float
        The thresholds the rounds were measured and stopped with.
    """

    rounds: tuple
    full_manual_clicks: int
    seeds: tuple
    last_run: RunResult
    timings_s: dict
    max_error_px: float
    coverage_target: float

    @property
    def converged(self) -> bool:
        """The last run covers at least ``coverage_target`` of the visible samples and has no gross error."""
        last = self.rounds[-1]
        return last.coverage >= self.coverage_target and last.clean


def _child_seed(seed: int, round_: int, kind: int) -> int:
    """An independent click-noise seed per round and kind of click, from ``seed``."""
    return int(np.random.SeedSequence([seed, round_, kind]).generate_state(1)[0])


def operator_rounds(folder, *, rounds: int = 4, click_sigma_px: float = 0.5, seed: int = 0,
                    max_error_px: float = 2.0, coverage_target: float = 0.99, min_run: int = 1,
                    estimate_sigma_px: float | None = None, run_settings=None, progress=None) -> OperatorRounds:
    """Seed a synthetic trial like an operator, run it, and review it for up to ``rounds`` rounds.

    Round 0 writes :func:`simulated_clicks` to ``folder/seeds.csv``
    (replacing what is there) and runs the trial (:func:`kinodigit.run_trial`).
    Each review round then adds, from the last run, :func:`operator_reclicks`
    (at the first frame of every run of ``min_run`` or more frames in which
    a visible landmark has no vouched-for sample) and :func:`operator_corrections` (where a visible,
    vouched-for sample that is not a click is more than ``max_error_px``
    off), writes the seeds and runs the trial again. A click replaces
    whatever click is at its camera, frame and landmark (seeds.csv holds one).
    The rounds stop early when the coverage reaches ``coverage_target`` with
    no gross error, or when the operator finds nothing to click.

    Parameters
    ----------
    folder : str or os.PathLike
        A synthetic trial (with ``truth/truth.npz``); its ``seeds.csv`` is
        written, ``out/`` is not (see :func:`kinodigit.write_outputs`).
    rounds : int
        Review rounds after the first run, at most (0: one run).
    click_sigma_px : float, px
        Click error per axis (:func:`click_sigma_for`).
    seed : int
        Seed of the click errors (each round and kind of click draws its own stream).
    max_error_px : float, px
        A vouched-for sample farther than this from the truth is wrong.
    coverage_target : float
        Share of visible samples (0 to 1] that counts as complete coverage.
    min_run : int, frames
        Shortest lost run the operator re-clicks (default 1: every run of
        visible samples with no vouched-for one gets a click at its first frame).
    estimate_sigma_px : float, px, optional
        Error of the operator's estimates of hidden landmarks the tracker
        vouched for wrongly (:func:`operator_corrections`); default the run's
        ``tracking.template.estimated_sigma_px`` (the sigma the pipeline
        gives an estimate).
    run_settings : RunSettings, optional
        The pipeline's settings (default the trial's own).
    progress : callable (stage, done, total), optional

    Returns
    -------
    OperatorRounds
    """
    if isinstance(rounds, bool) or not isinstance(rounds, int | np.integer) or rounds < 0:
        raise ValueError(f"rounds: expected a whole number >= 0, got {rounds!r}")
    sigma = _check_sigma(click_sigma_px)
    limit = _check_max_error(max_error_px)
    if isinstance(coverage_target, bool) or not isinstance(coverage_target, int | float | np.floating) \
            or not 0.0 < coverage_target <= 1.0:
        raise ValueError(f"coverage_target: expected a share in (0, 1], got {coverage_target!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise TypeError(f"seed: expected an int, got {type(seed).__name__}")
    folder = Path(folder)
    truth = load_truth(folder)
    spec = read_trial(folder)
    full = int(truth.visible.sum())
    pts, vis = truth.points2d_px, truth.visible
    clicks: dict[tuple, Seed] = {}
    records, timings = [], {}
    new = simulated_clicks(pts, vis, click_sigma_px=sigma, seed=seed)
    n_seeds, n_corr, total, before = len(new), 0, 0, None
    for round_ in range(int(rounds) + 1):
        clicked = np.zeros(vis.shape, bool)
        for s in new:
            clicks[(s.camera, s.frame, s.landmark)] = s
            clicked[s.camera, s.frame, s.landmark] = True
        total += len(new)
        seeds = list(clicks.values())
        write_seeds(folder, seeds, spec)
        result = run_trial(folder, settings=run_settings, progress=progress)
        for stage, seconds in result.timings_s.items():
            timings[stage] = timings.get(stage, 0.0) + seconds
        score = score_round(result.tracks_px, result.status2d, pts, vis, clicked=clicked, max_error_px=limit)
        records.append(OperatorRound(round_, n_seeds, n_corr, total, total / full if full else float("nan"),
                                     score.coverage, score.gross_visible, score.gross_hidden, score.wrong_outside,
                                     before))
        if (records[-1].clean and score.coverage >= coverage_target) or round_ == rounds:
            break
        ok = vouched(result.status2d)
        more = operator_reclicks(np.where(ok[..., None], result.tracks_px, np.nan), pts, vis, click_sigma_px=sigma,
                                 seed=_child_seed(seed, round_ + 1, 0), min_run=min_run)
        est = result.settings.tracking.template.estimated_sigma_px if estimate_sigma_px is None else estimate_sigma_px
        fixes = operator_corrections(result.tracks_px, result.status2d, pts, vis, max_error_px=limit,
                                     click_sigma_px=sigma, seed=_child_seed(seed, round_ + 1, 1),
                                     estimate_sigma_px=est)
        new = more + fixes
        if not new:
            break
        n_seeds, n_corr = len(more), len(fixes)
        # the next run's wrong samples away from the clicks it gets, counted now on this run
        next_clicked = np.zeros(vis.shape, bool)
        for s in new:
            next_clicked[s.camera, s.frame, s.landmark] = True
        before = score_round(result.tracks_px, result.status2d, pts, vis, clicked=next_clicked,
                             max_error_px=limit).wrong_outside
    return OperatorRounds(tuple(records), full, tuple(seeds), result, timings, limit, float(coverage_target))


#: The columns of :func:`round_rows` (the per-round table of the demo, the bench report and the benchmark).
ROUND_COLUMNS = ("round", "new_seeds", "corrections", "clicks", "clicks_pct", "coverage_pct", "gross_visible",
                 "gross_hidden", "wrong_outside", "wrong_outside_before")


def round_rows(result: OperatorRounds) -> list[dict]:
    """One dict per round, keys :data:`ROUND_COLUMNS` (shares in %; ``wrong_outside_before`` None in round 0)."""
    if not isinstance(result, OperatorRounds):
        raise TypeError(f"result: expected an OperatorRounds, got {type(result).__name__}")
    return [{"round": r.round, "new_seeds": r.new_seeds, "corrections": r.corrections, "clicks": r.clicks,
             "clicks_pct": 100.0 * r.clicks_share, "coverage_pct": 100.0 * r.coverage,
             "gross_visible": r.gross_visible, "gross_hidden": r.gross_hidden, "wrong_outside": r.wrong_outside,
             "wrong_outside_before": r.wrong_outside_before} for r in result.rounds]


def format_rounds(result: OperatorRounds) -> str:
    """A plain-text table of :func:`round_rows`, with the full manual count and the thresholds under it."""
    head = ("round", "seeds", "corr.", "clicks", "clicks %", "coverage %", "gross vis.", "gross hid.",
            "wrong outside", "(before)")
    widths = [max(len(h), 6) for h in head]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    for row in round_rows(result):
        before = row["wrong_outside_before"]
        cells = (row["round"], row["new_seeds"], row["corrections"], row["clicks"], f"{row['clicks_pct']:.2f}",
                 f"{row['coverage_pct']:.2f}", row["gross_visible"], row["gross_hidden"], row["wrong_outside"],
                 "-" if before is None else before)
        lines.append("  ".join(str(c).rjust(w) for c, w in zip(cells, widths)))
    lines.append(f"clicks % of the {result.full_manual_clicks} of a fully manual digitization; coverage: visible "
                 f"samples vouched for within {result.max_error_px:g} px; gross: vouched for and more than "
                 f"{result.max_error_px:g} px off; wrong outside: gross samples away from that round's clicks "
                 f"(before: the same samples in the run before)")
    return "\n".join(lines)
