"""Run a matrix of scenarios and write the report (``kinodigit bench``)."""

from __future__ import annotations

import time
from pathlib import Path

from .report import write_report
from .runner import run_scenario
from .scenarios import scenario_matrix

__all__ = ["run_bench"]


def run_bench(out_dir, *, quick: bool = False, scenarios=None, command: str = "kinodigit bench",
              progress=None, log=None):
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
    progress : callable (stage, done, total), optional
    log : callable (str), optional
        Told each scenario as it starts and ends.

    Returns
    -------
    (list of ScenarioResult, pathlib.Path)
        The results and the report's path.
    """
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
    report = write_report(results, out, command=command, wall_s=time.perf_counter() - t0)
    return results, report
