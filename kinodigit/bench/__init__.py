"""``kinodigit bench``: synthetic scenarios run end to end, measured against their ground truth.

:func:`scenario_matrix` lists the scenarios, :func:`run_scenario` renders,
calibrates, seeds, runs and evaluates one (with the manual-digitizing and
paper's-processing baselines), :func:`run_bench` runs a matrix and
:func:`write_report` writes ``report.html`` and its CSV files (with, on
request, the simulated operator's rounds on the first scenario:
:func:`operator_section`).
"""

from .report import machine_info, operator_section, scenario_rows, write_report
from .run import run_bench
from .runner import METHODS, ScenarioResult, operator_sigma_px, run_scenario
from .scenarios import BASE_OPTIONS, QUICK_OPTIONS, Scenario, scenario_matrix

__all__ = [
    "BASE_OPTIONS",
    "METHODS",
    "QUICK_OPTIONS",
    "Scenario",
    "ScenarioResult",
    "machine_info",
    "operator_section",
    "operator_sigma_px",
    "run_bench",
    "run_scenario",
    "scenario_matrix",
    "scenario_rows",
    "write_report",
]
