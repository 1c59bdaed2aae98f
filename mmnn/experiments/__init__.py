"""Scenarios, runs, metrics and the paper's reproduction."""

from .build import Experiment, build_experiment, build_model, with_decoupler
from .metrics import compute_metrics, reduction_factor
from .paper import PAPER_CASES, PAPER_SCENARIOS, paper_summary, run_paper, write_paper
from .runner import RunResult, run_scenario, write_run
from .scenario import Scenario, load_scenario, shipped_scenarios

__all__ = [
    "PAPER_CASES",
    "PAPER_SCENARIOS",
    "Experiment",
    "RunResult",
    "Scenario",
    "build_experiment",
    "build_model",
    "compute_metrics",
    "load_scenario",
    "paper_summary",
    "reduction_factor",
    "run_paper",
    "run_scenario",
    "shipped_scenarios",
    "with_decoupler",
    "write_paper",
    "write_run",
]
