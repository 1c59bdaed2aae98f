"""The paper's two experiments, under every sensor set, with every decoupler.

``mmnn paper`` runs experiments A (sinusoidal disturbance) and B (random
disturbance) with ideal sensors (the paper's setting), hardware-faithful
sensors (the realistic default) and poor ones (stress), and the realistic
default's variants (ideal joints, a robust plant, a flexible macro, a base
IMU), each with no decoupler, the paper's adaptive RBF network, mmnn's
default, the alternatives an engineer would try (DOB, TDE, ESO, the
mini-model feedforward) and the privileged references (oracle, floor), and
reports each case's true end-point error, its reduction factor RMS(none) /
RMS(case) and its effort (the correction's RMS).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..config import json_safe
from ..decouplers import DEFAULT_DECOUPLER
from ..outputs import write_text_atomic
from .build import build_model, with_decoupler
from .runner import RunResult, run_scenario, write_run
from .scenario import Scenario, load_scenario
from .tables import (
    scenario_variant,
    summary_csv,
    summary_markdown,
    table_layout,
)

#: The reproduction table: the paper's experiments under three sensor sets.
REPRODUCTION_SCENARIOS = (
    "paper_a",
    "paper_b",
    "paper_a_realistic",
    "paper_b_realistic",
    "paper_a_stress",
    "paper_b_stress",
)
#: The hardware table beyond the realistic default.
HARDWARE_SCENARIOS = (
    "paper_a_ideal_joints",
    "paper_b_ideal_joints",
    "paper_a_robust",
    "paper_b_robust",
    "paper_a_flexible",
    "paper_a_realistic_imu",
    "paper_b_realistic_imu",
)
#: Every scenario ``mmnn paper`` runs.
PAPER_SCENARIOS = REPRODUCTION_SCENARIOS + HARDWARE_SCENARIOS
PAPER_CASES = (
    "none",
    "rbf",
    "prediction_error",
    "dob",
    "tde",
    "eso",
    "feedforward",
    "oracle",
    "floor",
)


@dataclass
class PaperResults:
    """Every run of the reproduction.

    Attributes:
        scenarios: scenario settings by name.
        runs: ``runs[scenario][case]``.
    """

    scenarios: dict[str, Scenario] = field(default_factory=dict)
    runs: dict[str, dict[str, RunResult]] = field(default_factory=dict)


def run_paper(
    progress=None,
    duration: float | None = None,
    scenarios=PAPER_SCENARIOS,
    cases=PAPER_CASES,
    workers: int | None = 1,
) -> PaperResults:
    """Run every scenario with every decoupler.

    Args:
        progress: progress factory (see :func:`run_scenario`).
        duration: override the scenarios' duration [s] (the metrics window
            is scaled with it); for quick looks, not for the reported numbers.
        scenarios: scenario names or paths.
        cases: decoupler types.
        workers: processes the runs are spread over (1: here, one after
            another; None: the core count; see
            :func:`mmnn.studies.parallel.map_runs`); the results are the same.
    """
    results = PaperResults()
    for name in scenarios:
        scenario = load_scenario(name)
        if duration is not None:
            scenario = _shortened(scenario, duration)
        results.scenarios[scenario.name] = scenario
    if workers != 1:
        return _in_parallel(results, cases, workers, progress)
    for scenario in results.scenarios.values():
        model = build_model(scenario)
        results.runs[scenario.name] = {
            case: run_scenario(
                with_decoupler(scenario, case), progress, baseline=False, model=model
            )
            for case in cases
        }
    return results


def _in_parallel(results: PaperResults, cases, workers, progress) -> PaperResults:
    """Every (scenario, case) run on the study engine's cluster, full logs kept."""
    from ..studies.parallel import map_runs

    jobs = [(name, case) for name in results.scenarios for case in cases]
    runs = map_runs(
        run_case,
        [with_decoupler(results.scenarios[name], case) for name, case in jobs],
        workers,
        None if progress is None else progress("runs"),
    )
    for (name, case), run in zip(jobs, runs, strict=True):
        results.runs.setdefault(name, {})[case] = run
    return results


def run_case(scenario: Scenario) -> RunResult:
    """One run of the reproduction: analysed, without its no-decoupler twin."""
    return run_scenario(scenario, baseline=False)


def _shortened(scenario: Scenario, duration: float) -> Scenario:
    scale = duration / scenario.duration
    start, stop = scenario.metrics_window
    return dataclasses.replace(
        scenario, duration=duration, metrics_window=(start * scale, stop * scale)
    )


def paper_summary(results: PaperResults) -> dict:
    """Per scenario and case: RMS and max error, reduction factor, seed."""
    summary = {
        "mmnn_version": __version__,
        "default_decoupler": DEFAULT_DECOUPLER,
        "tables": table_layout(),
        "scenarios": {},
    }
    for name, runs in results.runs.items():
        scenario = results.scenarios[name]
        base = runs["none"].metrics.rms_error_m if "none" in runs else math.nan
        cases = {}
        for case, run in runs.items():
            rms = run.metrics.rms_error_m
            cases[case] = {
                "rms_error_m": rms,
                "max_error_m": run.metrics.max_error_m,
                "reduction_factor": base / rms if rms > 0 else math.inf,
                "macro_amplitude_rad": run.metrics.macro_amplitude_rad,
                "weights_norm_max": run.metrics.weights_norm_max,
                "correction_rms_m_s2": run.metrics.correction_rms_m_s2,
                "coupling_rms_m_s2": run.metrics.coupling_rms_m_s2,
                "mini_torque_rms_nm": run.metrics.mini_torque_rms_nm,
                "lyapunov_inside": [
                    {
                        "axis": c.axis,
                        "eq38": c.inside_38,
                        "eq40": c.inside_40,
                        "eq41": c.inside_41,
                    }
                    for c in run.lyapunov
                ],
            }
        experiment, variant = scenario_variant(name)
        summary["scenarios"][name] = {
            "experiment": experiment,
            "variant": variant,
            "description": scenario.description,
            "seed": scenario.seed,
            "duration_s": scenario.duration,
            "window_s": list(scenario.metrics_window),
            "decoupler": _decoupler_brief(scenario),
            "cases": cases,
        }
    return summary


def _decoupler_brief(scenario: Scenario) -> dict:
    """The decoupler settings of the scenario (as given in its file)."""
    return scenario.decoupler.to_table()


def paper_summary_markdown(summary: dict) -> str:
    """The summary's tables as Markdown (see :mod:`.tables`)."""
    return summary_markdown(summary)


def write_paper(results: PaperResults, out_dir: str | Path) -> dict[str, Path]:
    """Write every run's files and ``summary.json`` / ``summary.md``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, runs in results.runs.items():
        for case, run in runs.items():
            write_run(run, out / name / case)
    summary = paper_summary(results)
    paths = {
        "summary_json": out / "summary.json",
        "summary_md": out / "summary.md",
        "summary_csv": out / "summary.csv",
    }
    write_text_atomic(paths["summary_md"], paper_summary_markdown(summary))
    write_text_atomic(paths["summary_csv"], summary_csv(summary))
    # the summary last: its presence says the rest is there
    write_text_atomic(
        paths["summary_json"], json.dumps(json_safe(summary), indent=2) + "\n"
    )
    return paths
