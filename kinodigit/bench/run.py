"""Run a matrix of scenarios and write the report (``kinodigit bench``)."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from ..settings import RunSettings
from ..simulated_operator import operator_rounds as run_operator_rounds
from .report import write_report
from .runner import CLICK_SEED, CLICK_SIGMA_PX, run_scenario
from .scenarios import scenario_matrix

__all__ = ["run_bench"]


def run_bench(out_dir, *, quick: bool = False, scenarios=None, command: str = "kinodigit bench",
              operator_rounds: int = 0, progress=None, log=None):
    """Run ``scenarios`` (default :func:`scenario_matrix`) in ``out_dir/trials/`` and write the report.

    Parameters
    ----------
    out_dir : path
        Where the report, its CSV files and the scenarios' trial folders go.
    quick : bool
        The quick matrix (when ``scenarios`` is not given); the ``skimage``
        and ``csrt`` tracker baselines then run on the first scenario only
        (CSRT is slow), else on every scenario.
    scenarios : sequence of Scenario, optional
        The base first.
    command : str
        Shown in the report.
    operator_rounds : int
        With N > 0, the simulated operator reviews a copy of the first
        scenario's trial (``out_dir/trials/NAME-operator``) for up to N rounds
        (:func:`kinodigit.simulated_operator.operator_rounds`, the scenarios'
        click error and seed) and the report gets its per-round table
        (``operator.csv``). 0: no review.
    progress : callable (stage, done, total), optional
    log : callable (str), optional
        Told each scenario as it starts and ends.

    Returns
    -------
    (list of ScenarioResult, pathlib.Path)
        The results and the report's path.
    """
    if isinstance(operator_rounds, bool) or not isinstance(operator_rounds, int) or operator_rounds < 0:
        raise ValueError(f"operator_rounds: expected a whole number >= 0, got {operator_rounds!r}")
    out = Path(out_dir)
    todo = tuple(scenarios) if scenarios is not None else scenario_matrix(quick=quick)
    if not todo:
        raise ValueError("scenarios: expected at least one scenario")
    t0 = time.perf_counter()
    results = []
    for n, sc in enumerate(todo, start=1):
        if log is not None:
            log(f"scenario {n}/{len(todo)}: {sc.name}")
        t1 = time.perf_counter()
        res = run_scenario(sc, out / "trials" / sc.name.replace("=", "-"), progress=progress,
                           trackers=not quick or n == 1)
        results.append(res)
        if log is not None:
            m = res.metrics["ours"]
            log(f"  {sc.name}: 3-D RMS {m['3d_mm_rms']:.2f} mm, CoM {m['com_mm_rms']:.2f} mm, "
                f"{time.perf_counter() - t1:.0f} s")
    review = None
    if operator_rounds:
        base = todo[0]
        if log is not None:
            log(f"simulated operator: up to {operator_rounds} round(s) on {base.name}")
        folder = out / "trials" / (base.name.replace("=", "-") + "-operator")
        if folder.exists():
            shutil.rmtree(folder)
        shutil.copytree(out / "trials" / base.name.replace("=", "-"), folder)
        review = run_operator_rounds(folder, rounds=operator_rounds, click_sigma_px=CLICK_SIGMA_PX, seed=CLICK_SEED,
                                     run_settings=RunSettings(), progress=progress)
        if log is not None:
            last = review.rounds[-1]
            log(f"  after round {last.round}: {100 * last.clicks_share:.2f} % of the manual clicks, coverage "
                f"{100 * last.coverage:.2f} %, gross {last.gross_visible} visible / {last.gross_hidden} hidden")
    report = write_report(results, out, command=command, wall_s=time.perf_counter() - t0,
                          operator=review, operator_scenario=todo[0].name if review is not None else None)
    return results, report
