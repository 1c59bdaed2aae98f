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
from ..outputs import write_text_atomic
from .build import build_model, with_decoupler
from .runner import DivergedRun, RunResult, run_cases, write_diverged, write_run
from .scenario import Scenario, load_scenario
from .tables import (
    notes_markdown,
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
#: The scenarios that take longest (a base IMU, the stress sensors' slow
#: paths), started first on the cluster so that none is left running alone
#: at the end.
START_FIRST = (
    "paper_a_realistic_imu",
    "paper_b_realistic_imu",
    "paper_a_flexible",
    "paper_a_robust",
    "paper_b_robust",
)


@dataclass
class PaperResults:
    """Every run of the reproduction.

    Attributes:
        scenarios: scenario settings by name.
        runs: ``runs[scenario][case]``, the runs that completed (their logs
            kept when :func:`run_paper` is asked to).
        diverged: ``diverged[scenario][case]``, the runs that stopped as
            diverged; a diverged case is a result of the table, not a
            failure of the command.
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


@dataclass(frozen=True)
class PaperJob:
    """One scenario of :func:`run_paper`: its runs, files and ``after`` functions.

    Attributes:
        scenario: the scenario as loaded.
        cases: the decoupler types to run.
        out_dir: where each run's files go (``out_dir/<scenario>/<case>/``),
            or None.
        timeseries: also write each run's ``timeseries.npz``.
        after: functions ``f(scenario, runs)`` computed once the runs are
            done (figures, say).
        keep_logs: return the runs with their logs.
    """

    scenario: Scenario
    cases: tuple[str, ...]
    out_dir: Path | None = None
    timeseries: bool = False
    after: tuple[Callable, ...] = ()
    keep_logs: bool = True


def run_paper(
    progress=None,
    duration: float | None = None,
    scenarios=PAPER_SCENARIOS,
    cases=PAPER_CASES,
    workers: int | None = 1,
    out_dir: str | Path | None = None,
    after: Sequence[Callable] = (),
    client=None,
    timeseries: bool = False,
    keep_logs: bool | None = None,
) -> PaperResults:
    """Run every scenario with every decoupler.

    The decouplers of one scenario run together, as the environments of one
    simulator (:func:`mmnn.experiments.batch.run_experiments`); each
    scenario is one task.

    Args:
        progress: True (a bar on stderr), False, a tqdm bar, or a callback
            ``progress(done, total)`` after each scenario.
        duration: override the scenarios' duration [s] (the metrics window
            is scaled with it); for quick looks, not for the reported numbers.
        scenarios: scenario names or paths.
        cases: decoupler types.
        workers: processes the scenarios are spread over (1: here, one after
            another; None: the core count; see
            :func:`mmnn.studies.parallel.map_runs`); the results are the same.
        out_dir: when given, each run's files are written to
            ``out_dir/<scenario>/<case>/`` as soon as it is done, by the
            process that ran it (then ``write_paper(..., runs=False)``).
        after: functions ``f(scenario, runs)``, each computed for each
            scenario as soon as its runs are done, with its completed runs by
            case, in the same task (module-level functions or partials of
            them); their results are kept in :attr:`PaperResults.after`.
        client: a Dask client to run on (then ``workers`` is not used), e.g.
            one whose workers started while the scenarios were loaded.
        timeseries: also write each run's ``timeseries.npz`` (with
            ``out_dir``).
        keep_logs: keep each run's log in the results (default: when the
            runs are computed here).
    """
    from ..studies.parallel import map_runs

    results = PaperResults()
    jobs = []
    parallel = workers != 1 or client is not None
    keep = (not parallel) if keep_logs is None else keep_logs
    for name in scenarios:
        scenario = load_scenario(name)
        if duration is not None:
            scenario = scenario.with_duration(duration)
        results.scenarios[scenario.name] = scenario
        results.runs[scenario.name] = {}
        jobs.append(
            PaperJob(
                scenario,
                tuple(cases),
                None if out_dir is None else Path(out_dir),
                timeseries,
                tuple(after),
                keep,
            )
        )
    first = {name: rank for rank, name in enumerate(START_FIRST)}
    order = sorted(
        range(len(jobs)),
        key=lambda i: (first.get(jobs[i].scenario.name, len(first)), i),
    )
    done = map_runs(
        run_paper_scenario,
        jobs,
        workers=workers if not parallel or client is None else None,
        progress=progress,
        order=order,
        client=client,
    )
    for job, (runs, followed) in zip(jobs, done, strict=True):
        name = job.scenario.name
        for case, run in runs.items():
            results.add(name, case, run)
        results.after[name] = followed
    return results


def run_paper_scenario(job: PaperJob) -> tuple[dict, list]:
    """One scenario of :func:`run_paper`: every case, files, ``after`` functions.

    Returns:
        ``(runs, followed)``: each case's :class:`RunResult` or
        :class:`DivergedRun` (their logs dropped unless ``job.keep_logs``),
        and what each ``after`` function returned.
    """
    scenario = job.scenario
    model = build_model(scenario)
    runs = dict(
        zip(
            job.cases,
            run_cases([with_decoupler(scenario, case) for case in job.cases], model),
            strict=True,
        )
    )
    if job.out_dir is not None:
        for case, run in runs.items():
            write_case(run, job.out_dir / scenario.name / case, job.timeseries)
    completed = {
        case: run for case, run in runs.items() if not isinstance(run, DivergedRun)
    }
    followed = [f(scenario, completed) for f in job.after]
    if not job.keep_logs:
        runs = {case: run.without_log() for case, run in runs.items()}
    return runs, followed


def write_case(
    run: RunResult | DivergedRun, folder: Path, timeseries: bool = False
) -> None:
    """One run's files: its metrics (and its log), or its divergence record.

    A run that diverged always keeps what it computed up to then
    (``timeseries_partial.npz``): it is the evidence of where it went wrong.
    """
    if isinstance(run, DivergedRun):
        folder.mkdir(parents=True, exist_ok=True)
        write_diverged(run, run.scenario, folder, log=True)
    else:
        write_run(run, folder, timeseries=timeseries)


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


def paper_summary_markdown(summary: dict, notes: list[str] | tuple = ()) -> str:
    """The summary's tables as Markdown, then ``notes`` (see :mod:`.tables`)."""
    return summary_markdown(summary, notes)


def supervised_runs(results: PaperResults) -> dict[tuple[str, str], dict]:
    """``{(scenario, case): record}`` of the runs whose supervisor acted.

    The record is the supervisor's (``metrics.json["supervisor"]``).
    """
    return {
        (name, case): run.supervisor
        for name, runs in results.runs.items()
        for case, run in runs.items()
        if run.supervisor is not None and run.supervisor.get("actions")
    }


def write_paper(
    results: PaperResults,
    out_dir: str | Path,
    runs: bool = True,
    timeseries: bool = False,
    warnings: list[str] | tuple = (),
) -> dict[str, Path]:
    """Write every run's files and ``summary.json`` / ``summary.md``.

    Args:
        results: the runs.
        out_dir: the output directory.
        runs: write each run's files (False: the summaries only, the runs
            having been written by ``run_paper(out_dir=...)``).
        timeseries: with ``runs``, also each run's log (``timeseries.npz``).
        warnings: the command's warnings, for the notes of ``summary.md``
            (:meth:`mmnn.terminal.WarningDigest.details`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if runs:
        for table in (results.runs, results.diverged):
            for name, cases in table.items():
                for case, run in cases.items():
                    write_case(run, out / name / case, timeseries)
    summary = paper_summary(results)
    paths = {
        "summary_json": out / "summary.json",
        "summary_md": out / "summary.md",
        "summary_csv": out / "summary.csv",
    }
    notes = notes_markdown(summary, supervised_runs(results), warnings)
    write_text_atomic(paths["summary_md"], paper_summary_markdown(summary, notes))
    write_text_atomic(paths["summary_csv"], summary_csv(summary))
    # the summary last: its presence says the rest is there
    write_text_atomic(
        paths["summary_json"], json.dumps(json_safe(summary), indent=2) + "\n"
    )
    return paths
