"""The paper's two experiments, under three sensor sets, with every decoupler.

``mmnn paper`` runs experiments A (sinusoidal disturbance) and B (random
disturbance) with ideal sensors (the paper's setting), a realistic end-point
sensor (10 um, 2 ms, 1 kHz) and a poor one (50 um, 5 ms, 250 Hz), each with
no decoupler, the paper's adaptive RBF network, mmnn's default
(prediction-error) decoupler, the model-based oracle and the sensor-limited
floor, and reports each case's true end-point error and its reduction factor
RMS(none) / RMS(case).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..config import json_safe
from ..decouplers import DECOUPLERS, DEFAULT_DECOUPLER
from .build import build_model, with_decoupler
from .runner import RunResult, run_scenario, write_run
from .scenario import Scenario, load_scenario

PAPER_SCENARIOS = (
    "paper_a",
    "paper_b",
    "paper_a_realistic",
    "paper_b_realistic",
    "paper_a_stress",
    "paper_b_stress",
)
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

#: How each case is named in the summary.
CASE_LABELS = {name: entry.label for name, entry in DECOUPLERS.items()}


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
) -> PaperResults:
    """Run every scenario with every decoupler.

    Args:
        progress: progress factory (see :func:`run_scenario`).
        duration: override the scenarios' duration [s] (the metrics window
            is scaled with it); for quick looks, not for the reported numbers.
        scenarios: scenario names or paths.
        cases: decoupler types.
    """
    results = PaperResults()
    for name in scenarios:
        scenario = load_scenario(name)
        if duration is not None:
            scenario = _shortened(scenario, duration)
        results.scenarios[scenario.name] = scenario
        model = build_model(scenario)
        results.runs[scenario.name] = {
            case: run_scenario(
                with_decoupler(scenario, case), progress, baseline=False, model=model
            )
            for case in cases
        }
    return results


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
        summary["scenarios"][name] = {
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
    """The reproduction tables as Markdown: one per experiment, sensors side by side."""
    blocks = summary["scenarios"]
    groups: dict[str, list[str]] = {}
    for name in blocks:
        groups.setdefault(name.split("_")[1], []).append(name)
    lines = []
    for experiment, names in groups.items():
        header = " | ".join(_sensor_label(n) for n in names)
        lines += [
            f"**Experiment {experiment.upper()}** — RMS true error [um] "
            "(RMS(none)/RMS)",
            "",
            f"| decoupler | {header} |",
            "|---|" + "---:|" * len(names),
        ]
        cases = list(dict.fromkeys(c for n in names for c in blocks[n]["cases"]))
        for case in cases:
            cells = []
            for name in names:
                row = blocks[name]["cases"].get(case)
                if row is None:
                    cells.append("")
                    continue
                rms, factor = row["rms_error_m"] * 1e6, row["reduction_factor"]
                cells.append(f"{rms:.3g} ({factor:.1f})")
            lines.append(
                f"| {CASE_LABELS.get(case, case)} | " + " | ".join(cells) + " |"
            )
        lines.append("")
    seeds = ", ".join(f"{n}: {b['seed']}" for n, b in blocks.items())
    windows = sorted(
        {f"{b['window_s'][0]:g}-{b['window_s'][1]:g} s" for b in blocks.values()}
    )
    lines += [
        f"True end-point error over the metrics window ({', '.join(windows)}); "
        f"seeds: {seeds}. mmnn {summary['mmnn_version']}.",
    ]
    return "\n".join(lines) + "\n"


def _sensor_label(name: str) -> str:
    if name.endswith("_realistic"):
        return "realistic sensor (10 um, 2 ms, 1 kHz)"
    if name.endswith("_stress"):
        return "stress sensor (50 um, 5 ms, 250 Hz)"
    return "ideal sensors"


def write_paper(results: PaperResults, out_dir: str | Path) -> dict[str, Path]:
    """Write every run's files and ``summary.json`` / ``summary.md``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, runs in results.runs.items():
        for case, run in runs.items():
            write_run(run, out / name / case)
    summary = paper_summary(results)
    paths = {"summary_json": out / "summary.json", "summary_md": out / "summary.md"}
    paths["summary_json"].write_text(json.dumps(json_safe(summary), indent=2) + "\n")
    paths["summary_md"].write_text(paper_summary_markdown(summary))
    return paths
