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

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..config import json_safe
from ..decouplers import DEFAULT_DECOUPLER, LEAGUE
from ..errors import SimulationDiverged
from ..outputs import write_text_atomic
from .build import build_model, with_decoupler
from .runner import DivergedRun, RunResult, run_scenario, write_diverged, write_run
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
#: Every decoupler ``mmnn paper`` runs on each scenario.
PAPER_CASES = LEAGUE
#: The cases a scenario's runs start with on the cluster: the longest (4 s
#: runs, one after another: the floor 2.3-3.9 s, mmnn's default 1.3-1.6 s,
#: the others 0.4-1.4 s), so that none is left running alone at the end.
START_FIRST = ("floor", DEFAULT_DECOUPLER)


@dataclass
class PaperResults:
    """Every run of the reproduction.

    Attributes:
        scenarios: scenario settings by name.
        runs: ``runs[scenario][case]``, the runs that completed.
        diverged: ``diverged[scenario][case]``, the runs that stopped as
            diverged (their partial logs kept); a diverged case is a result
            of the table, not a failure of the command.
        after: by scenario name, what each of :func:`run_paper`'s ``after``
            functions returned for it, in their order.
    """

    scenarios: dict[str, Scenario] = field(default_factory=dict)
    runs: dict[str, dict[str, RunResult]] = field(default_factory=dict)
    diverged: dict[str, dict[str, DivergedRun]] = field(default_factory=dict)
    after: dict[str, list] = field(default_factory=dict)

    def add(self, name: str, case: str, run: RunResult | DivergedRun) -> None:
        """File one run under ``runs`` or, if it diverged, ``diverged``."""
        table = self.diverged if isinstance(run, DivergedRun) else self.runs
        table.setdefault(name, {})[case] = run


def run_paper(
    progress=None,
    duration: float | None = None,
    scenarios=PAPER_SCENARIOS,
    cases=PAPER_CASES,
    workers: int | None = 1,
    out_dir: str | Path | None = None,
    after: Sequence[Callable] = (),
    client=None,
) -> PaperResults:
    """Run every scenario with every decoupler.

    Args:
        progress: called as ``progress(done, total)`` after each run.
        duration: override the scenarios' duration [s] (the metrics window
            is scaled with it); for quick looks, not for the reported numbers.
        scenarios: scenario names or paths.
        cases: decoupler types.
        workers: processes the runs are spread over (1: here, one after
            another; None: the core count; see
            :func:`mmnn.studies.parallel.map_grouped`); the results are the
            same.
        out_dir: when given, each run's files are written to
            ``out_dir/<scenario>/<case>/`` as soon as it is done, by the
            process that ran it (then ``write_paper(..., runs=False)``).
        after: functions ``f(scenario, runs)``, each computed for each
            scenario as soon as its runs are done, with its completed runs by
            case (on the cluster, each as its own task: module-level
            functions or partials of them); their results are kept in
            :attr:`PaperResults.after`.
        client: a Dask client to run on (then ``workers`` is not used), e.g.
            one whose workers started while the scenarios were loaded.
    """
    results = PaperResults()
    for name in scenarios:
        scenario = load_scenario(name)
        if duration is not None:
            scenario = scenario.with_duration(duration)
        results.scenarios[scenario.name] = scenario
        results.runs[scenario.name] = {}
    if workers != 1 or client is not None:
        return _in_parallel(results, cases, workers, progress, out_dir, after, client)
    total, done = len(results.scenarios) * len(cases), 0
    for scenario in results.scenarios.values():
        model = build_model(scenario)
        for case in cases:
            run = run_paper_case((scenario, case, out_dir), model=model)
            results.add(scenario.name, case, run)
            done += 1
            if progress is not None:
                progress(done, total)
        runs = results.runs[scenario.name]
        results.after[scenario.name] = [f(scenario, runs) for f in after]
    return results


def _in_parallel(
    results: PaperResults, cases, workers, progress, out_dir, after, client
) -> PaperResults:
    """Every (scenario, case) run on the study engine's cluster, full logs kept.

    The scenarios' runs are started one scenario after another, each
    scenario's longest first (:data:`START_FIRST`); each of its ``after``
    functions is started as soon as its runs are done, while the other
    scenarios' runs go on.
    """
    from ..studies.parallel import map_grouped

    jobs = [
        (scenario, case, out_dir)
        for scenario in results.scenarios.values()
        for case in cases
    ]
    n = len(cases)
    groups = [
        ((f, scenario, tuple(cases)), range(k * n, (k + 1) * n))
        for k, scenario in enumerate(results.scenarios.values())
        for f in after
    ]
    first = {case: rank for rank, case in enumerate(START_FIRST)}
    order = sorted(
        range(len(jobs)), key=lambda i: (i // n, first.get(jobs[i][1], len(first)))
    )
    runs, followed = map_grouped(
        run_paper_case,
        jobs,
        groups,
        _after_scenario,
        workers,
        progress,
        order=order,
        client=client,
    )
    for (scenario, case, _), run in zip(jobs, runs, strict=True):
        results.add(scenario.name, case, run)
    for name in results.scenarios:
        results.after[name] = []
    for ((_, scenario, _), _), value in zip(groups, followed, strict=True):
        results.after[scenario.name].append(value)
    return results


def _after_scenario(key, runs: list):
    """``f(scenario, completed runs by case)`` from a scenario's runs.

    Args:
        key: ``(f, scenario, cases)``.
        runs: the scenario's runs, in the order of ``cases``.
    """
    after, scenario, cases = key
    completed = {
        case: run
        for case, run in zip(cases, runs, strict=True)
        if not isinstance(run, DivergedRun)
    }
    return after(scenario, completed)


def run_paper_case(job, model=None) -> RunResult | DivergedRun:
    """One run of :func:`run_paper`, its files written if asked.

    Args:
        job: ``(scenario, case, out_dir)``: the scenario as loaded, the
            decoupler type, and where its files go (``out_dir/<scenario>/
            <case>/``; None: not written).
        model: the scenario's arm, when already loaded.
    """
    scenario, case, out_dir = job
    run = run_case(with_decoupler(scenario, case), model=model)
    if out_dir is not None:
        write_case(run, Path(out_dir) / scenario.name / case)
    return run


def write_case(run: RunResult | DivergedRun, folder: Path) -> None:
    """One run's files: its metrics and log, or its divergence record."""
    if isinstance(run, DivergedRun):
        folder.mkdir(parents=True, exist_ok=True)
        write_diverged(run, run.scenario, folder)
    else:
        write_run(run, folder)


def run_case(scenario: Scenario, progress=None, model=None) -> RunResult | DivergedRun:
    """One run of the reproduction: analysed, without its no-decoupler twin.

    A run that diverges is returned as its :class:`DivergedRun` (with the
    partial log), so that one unstable case does not lose the others.
    """
    try:
        return run_scenario(scenario, progress, baseline=False, model=model)
    except SimulationDiverged as err:
        return DivergedRun.from_error(scenario, err)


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
        diverged = {
            case: run.to_dict() for case, run in results.diverged.get(name, {}).items()
        }
        summary["scenarios"][name] = {
            "experiment": experiment,
            "variant": variant,
            "description": scenario.description,
            "seed": scenario.seed,
            "duration_s": scenario.duration,
            "window_s": list(scenario.metrics_window),
            "decoupler": _decoupler_brief(scenario),
            "cases": cases,
            "diverged": diverged,
        }
    return summary


def _decoupler_brief(scenario: Scenario) -> dict:
    """The decoupler settings of the scenario (as given in its file)."""
    return scenario.decoupler.to_table()


def paper_summary_markdown(summary: dict) -> str:
    """The summary's tables as Markdown (see :mod:`.tables`)."""
    return summary_markdown(summary)


def write_paper(
    results: PaperResults, out_dir: str | Path, runs: bool = True
) -> dict[str, Path]:
    """Write every run's files and ``summary.json`` / ``summary.md``.

    Args:
        results: the runs.
        out_dir: the output directory.
        runs: write each run's files (False: the summaries only, the runs
            having been written by ``run_paper(out_dir=...)``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if runs:
        for table in (results.runs, results.diverged):
            for name, cases in table.items():
                for case, run in cases.items():
                    write_case(run, out / name / case)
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
