"""``kinodigit demo``: render a synthetic trial, seed it like an operator, run it, review it, measure it.

The simulated operator (:mod:`kinodigit.simulated_operator`) clicks each
landmark once per camera (truth plus 0.5 px noise at its first visible frame;
1 px in a markerless trial, where a person judges where a joint centre is:
:func:`~kinodigit.simulated_operator.click_sigma_for`), lets the tracker run,
then, like a person stepping through the review, clicks again where a landmark
in view has no sample the tracker vouches for (lost or flagged) and corrects
every vouched-for sample more than 2 px off, and re-runs
(:func:`~kinodigit.simulated_operator.operator_rounds`). The table reports
the errors of the last run, then per round the clicks (as a share of a fully
manual digitization of every visible sample), the coverage and the gross errors.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .evaluate import evaluate_run, format_table, load_truth
from .pipeline import write_outputs
from .settings import RunSettings
from .simulated_operator import OperatorRounds, click_sigma_for, format_rounds, operator_rounds
from .synthtrial import make_synthetic_trial

__all__ = ["DemoResult", "run_demo"]


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` did.

    Attributes
    ----------
    folder : pathlib.Path
        The trial folder.
    evaluation : dict
        :func:`kinodigit.evaluate_run` of the last run.
    timings_s : dict stage -> s
        Summed over the runs.
    table : str
        The printed table.
    clicks : tuple of int
        Clicks added per round (round 0 first).
    full_manual_clicks : int
        Clicks of a fully manual digitization (every visible sample).
    operator : OperatorRounds
        The simulated operator's rounds.
    """

    folder: Path
    evaluation: dict
    timings_s: dict
    table: str
    clicks: tuple[int, ...]
    full_manual_clicks: int
    operator: OperatorRounds


def run_demo(out, *, synth_settings=None, run_settings: RunSettings | None = None,
             click_sigma_px: float | None = None, review_rounds: int = 2, seed: int = 0,
             progress=None) -> DemoResult:
    """Render a default trial into ``out``, seed it with simulated clicks, run it and measure its errors.

    Parameters
    ----------
    out : str or os.PathLike
        The trial folder to create: absent, empty, or an earlier synthetic
        trial (which is replaced).
    synth_settings : vision.synth.SynthSettings, optional
    run_settings : RunSettings, optional
    click_sigma_px : float, px, optional
        Click error of the simulated operator (per axis); default
        :func:`click_sigma_for` the trial (0.5 px, or 1 px markerless).
    review_rounds : int
        After the first run, how many times at most the simulated operator
        re-clicks the landmarks the tracker lost while in view, corrects the
        vouched-for samples more than 2 px off, and the trial is run again
        (:func:`~kinodigit.simulated_operator.operator_rounds`; it stops
        early once every visible sample is covered and none is wrong). 0
        runs once on one click per landmark and camera.
    seed : int
        Seed of the click errors.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    DemoResult
    """
    if isinstance(review_rounds, bool) or not isinstance(review_rounds, int) or review_rounds < 0:
        raise ValueError(f"review_rounds: expected a whole number >= 0, got {review_rounds!r}")
    timings = {}
    t0 = time.perf_counter()
    folder = make_synthetic_trial(out, settings=synth_settings, replace=True, progress=progress)
    timings["render synthetic trial"] = time.perf_counter() - t0
    if click_sigma_px is None:
        click_sigma_px = click_sigma_for(synth_settings)
    rounds = operator_rounds(folder, rounds=review_rounds, click_sigma_px=click_sigma_px, seed=seed,
                             run_settings=run_settings, progress=progress)
    timings.update(rounds.timings_s)
    result = rounds.last_run
    t0 = time.perf_counter()
    write_outputs(folder, result)
    timings["write outputs"] = time.perf_counter() - t0
    evaluation = evaluate_run(result, load_truth(folder))
    clicks = tuple(r.new_seeds + r.corrections for r in rounds.rounds)
    full = rounds.full_manual_clicks
    table = format_table(evaluation, timings)
    table += (f"\n\nclicks: {sum(clicks)} ({' + '.join(map(str, clicks))} over {len(clicks)} round(s)), "
              f"{100.0 * sum(clicks) / full:.1f}% of the {full} a fully manual digitization needs\n\n"
              f"simulated operator, per round:\n{format_rounds(rounds)}")
    return DemoResult(Path(folder), evaluation, timings, table, clicks, full, rounds)
