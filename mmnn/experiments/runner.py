"""Run a scenario, analyse it, and write its results to a directory.

``DIR/metrics.json`` holds the figures of merit (true end-point error),
the reduction factor against the no-decoupler twin, the Lyapunov check and
the settings used; ``DIR/timeseries.npz`` holds every logged signal. When a
run diverges, what was computed so far is written as
``DIR/timeseries_partial.npz`` before the error propagates.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._version import __version__
from ..analysis import lyapunov_check
from ..analysis.coupling import coupling_and_flange_series
from ..config import json_safe, to_table
from ..errors import MmnnError, SimulationDiverged
from ..networks import AdaptiveDecoupler
from ..outputs import OutputDirectory, write_text_atomic
from ..progress import step_factory
from ..simulation import SimulationLog
from .batch import run_experiments
from .build import (
    Experiment,
    build_experiment,
    build_model,
    model_files,
    sensor_record,
    with_decoupler,
)
from .metrics import Metrics, compute_metrics, reduction_factor
from .scenario import Scenario


@dataclass
class RunResult:
    """One run and what was computed from it.

    Attributes:
        scenario: settings of the run.
        log: the time series.
        metrics: figures of merit (:class:`~mmnn.experiments.metrics.Metrics`).
        coupling: true coupling residual per step, (steps, m) [m/s^2].
        activations: network activations per step (adaptive runs only).
        lyapunov: per-axis bound checks (adaptive runs only).
        lyapunov_error: why the check could not be made, if it could not.
        sensor: the suite as used (``metrics.json["sensor"]``).
        baseline: the same scenario without decoupler, if it was run.
        baseline_diverged: the twin's divergence, when it diverged.
        supervisor: what the default decoupler's supervisor did
            (``metrics.json["supervisor"]``), or None for another decoupler.
    """

    scenario: Scenario
    log: SimulationLog | None
    metrics: Metrics
    coupling: np.ndarray | None = None
    activations: np.ndarray | None = None
    lyapunov: list = field(default_factory=list)
    lyapunov_error: str | None = None
    sensor: dict = field(default_factory=dict)
    baseline: RunResult | None = None
    baseline_diverged: DivergedRun | None = None
    supervisor: dict | None = None

    def without_log(self) -> RunResult:
        """The same result without its per-step arrays (log, coupling, activations)."""
        return dataclasses.replace(self, log=None, coupling=None, activations=None)

    @property
    def reduction(self) -> float | None:
        """RMS(none) / RMS(this run), when the baseline was run."""
        if self.baseline is None:
            return None
        return reduction_factor(
            self.baseline.metrics.rms_error_m, self.metrics.rms_error_m
        )


@dataclass
class DivergedRun:
    """A run that stopped as diverged, kept with what it computed.

    Attributes:
        scenario: settings of the run.
        t: simulated time where it stopped [s].
        reason: what was detected.
        state_t: time of the last finite state [s].
        log: the partial log (up to the last valid step), or None.
        error: the :class:`~mmnn.errors.SimulationDiverged` it came from.
    """

    scenario: Scenario
    t: float
    reason: str
    state_t: float
    log: SimulationLog | None = None
    error: SimulationDiverged | None = field(default=None, repr=False)

    @classmethod
    def from_error(cls, scenario: Scenario, err: SimulationDiverged) -> DivergedRun:
        """The record of ``err``, raised by a run of ``scenario``."""
        return cls(scenario, err.t, err.reason, err.state_t, err.log, err)

    def without_log(self) -> DivergedRun:
        """The same record without its partial log."""
        return dataclasses.replace(self, log=None, error=None)

    def to_dict(self) -> dict:
        """``{"t": ..., "reason": ..., "state_t": ...}``."""
        return {"t": self.t, "reason": self.reason, "state_t": self.state_t}


def run_scenario(
    scenario: Scenario,
    progress=None,
    baseline: bool = True,
    out_dir: str | Path | None = None,
    model=None,
    extra=None,
) -> RunResult:
    """Run a scenario (and its no-decoupler twin), analyse, optionally write.

    Args:
        scenario: what to run.
        progress: True (a bar on stderr), False or None (silence), a tqdm
            bar, or a callback ``progress(done, total)`` of the steps (both
            runs counted); a factory ``progress(label) -> callback(step,
            n_steps)`` is still taken.
        baseline: also run the scenario with ``decoupler = none`` (skipped
            when the scenario itself has none).
        out_dir: write ``metrics.json`` and ``timeseries.npz`` here, as an
            :class:`~mmnn.outputs.OutputDirectory`: complete files only, the
            previous run's files that this one does not write removed, a
            manifest; an interrupted run leaves the previous output as it was.
        model: reuse a loaded model of the same arm.
        extra: ``extra(result, directory)`` writes more files (figures, an
            animation) into the output before it is committed, so that they
            belong to its manifest; only with ``out_dir``.

    Raises:
        SimulationDiverged: a run diverged; its partial log and a
            ``metrics.json`` that says so are written to ``out_dir`` first.
    """
    progress, reporter = step_factory(progress)
    try:
        if out_dir is None:
            return compute_run(scenario, progress, baseline, model)
        with OutputDirectory(out_dir, settings=to_table(scenario)) as out:
            try:
                result = compute_run(scenario, progress, baseline, model)
            except SimulationDiverged as err:
                write_diverged(err, scenario, out.staging, Path(out_dir))
                out.commit()
                raise
            write_run(result, out.staging)
            if extra is not None:
                extra(result, out.staging)
        return result
    finally:
        if reporter is not None:
            reporter.close()


def compute_run(scenario: Scenario, progress=None, baseline: bool = True, model=None):
    """Run a scenario (and its twin, together) and analyse it; write nothing.

    Raises:
        SimulationDiverged: the scenario's run diverged (a twin that
            diverged is recorded in ``baseline_diverged``).
    """
    cases = [scenario]
    if baseline and scenario.decoupler.kind != "none":
        cases.append(with_decoupler(scenario, "none"))
    runs = run_cases(cases, model or build_model(scenario), progress)
    result = runs[0]
    if isinstance(result, DivergedRun):
        raise result.error
    if len(runs) > 1:
        if isinstance(runs[1], DivergedRun):
            result.baseline_diverged = runs[1]
        else:
            result.baseline = runs[1]
    return result


def run_cases(
    scenarios, model, progress=None, window: bool = False
) -> list[RunResult | DivergedRun]:
    """Run scenarios of one arm together (:mod:`.batch`) and analyse each.

    Args:
        scenarios: the scenarios (e.g. one scenario's decouplers).
        model: their arm, loaded once.
        progress: a factory ``progress(label) -> callback(step, n_steps)``,
            or None; the steps of every run are counted.
        window: keep only the metrics windows' steps in the logs.

    Returns:
        Per scenario, its analysed run or the record of its divergence.
    """
    experiments = [build_experiment(s, model) for s in scenarios]
    callback = None
    if progress is not None:
        names = ", ".join(f"{s.name} [{s.decoupler.kind}]" for s in scenarios)
        report = progress(names)
        count = len(experiments)

        def callback(step, n_steps):
            report(step * count, n_steps * count)

    outcomes = run_experiments(experiments, window, callback)
    return [
        DivergedRun.from_error(e.scenario, outcome)
        if isinstance(outcome, SimulationDiverged)
        else analyse(e, outcome)
        for e, outcome in zip(experiments, outcomes, strict=True)
    ]


def write_diverged(
    err: SimulationDiverged | DivergedRun,
    scenario: Scenario,
    directory: Path,
    shown: Path | None = None,
    log: bool = True,
) -> None:
    """The partial log and a ``metrics.json`` that records the divergence.

    Args:
        err: the divergence (with its partial log), or its record.
        scenario: what was run.
        directory: where to write.
        shown: the directory the user will find them in; the error's message
            is extended to say so (when ``err`` is the error).
        log: write the partial log.
    """
    record = (
        err if isinstance(err, DivergedRun) else DivergedRun.from_error(scenario, err)
    )
    if log and record.log is not None:
        record.log.save(directory / "timeseries_partial.npz")
    content = {
        "scenario": scenario.name,
        "mmnn_version": __version__,
        "diverged": record.to_dict(),
        "steps": None if record.log is None else record.log.steps,
        "scenario_file": scenario.source,
        "model_files": model_files(scenario),
        "settings": _settings(scenario),
    }
    write_text_atomic(
        directory / "metrics.json", json.dumps(json_safe(content), indent=2) + "\n"
    )
    if shown is not None and isinstance(err, SimulationDiverged):
        err.args = (
            f"{err.args[0]} (partial log written to {shown}/timeseries_partial.npz)",
        )


def analyse(experiment: Experiment, log: SimulationLog) -> RunResult:
    """A completed run's result: its metrics, true coupling, Lyapunov check."""
    scenario = experiment.scenario
    truth = experiment.plant.truth  # the true arm, effects included
    coupling, flange = coupling_and_flange_series(truth.model, log, truth.passive_names)
    metrics = compute_metrics(log, scenario.metrics_window, coupling, flange)
    result = RunResult(
        scenario,
        log,
        metrics,
        coupling=coupling,
        sensor=sensor_record(experiment),
        supervisor=log.meta.get("supervisor"),
    )
    decoupler = experiment.controller.decoupler
    if isinstance(decoupler, AdaptiveDecoupler):
        result.activations = recorded_activations(log, decoupler)
        mini = scenario.mini_controller
        try:
            result.lyapunov = lyapunov_check(
                log,
                coupling,
                mini.kp,
                mini.kd,
                mini.lam,
                float(decoupler.law.sigma[0]),
                decoupler.law.gain[0],
                scenario.metrics_window,
                activations=result.activations,
            )
        except MmnnError as err:  # e.g. gains outside Assumption 3
            result.lyapunov_error = str(err)
    return result


def recorded_activations(
    log: SimulationLog, decoupler: AdaptiveDecoupler
) -> np.ndarray:
    """The network's activations at every logged step, (steps, n_units)."""
    out = np.empty((log.steps, decoupler.network.n_units))
    decoupler.inputs.reset()
    for k, (meas, x_ref) in enumerate(log.measurements()):
        out[k] = decoupler.network.compute_activations(decoupler.inputs(meas, x_ref))[0]
    decoupler.inputs.reset()
    return out


def result_summary(result: RunResult) -> dict:
    """The content of ``metrics.json``."""
    out = result.metrics.to_dict()
    out["scenario"] = result.scenario.name
    out["mmnn_version"] = __version__
    if result.baseline_diverged is not None:
        out["reduction_factor"] = None
        out["baseline_diverged"] = result.baseline_diverged.to_dict()
    if result.baseline is not None:
        base = result.baseline.metrics
        out["baseline_rms_error_m"] = base.rms_error_m
        out["baseline_max_error_m"] = base.max_error_m
        out["baseline_macro_amplitude_rad"] = base.macro_amplitude_rad
        out["baseline_flange_peak_to_peak_m"] = base.flange_peak_to_peak_m
        out["reduction_factor"] = result.reduction
    if result.lyapunov:
        out["lyapunov"] = [check.to_dict() for check in result.lyapunov]
    if result.lyapunov_error is not None:
        out["lyapunov_error"] = result.lyapunov_error
    if result.supervisor is not None:
        out["supervisor"] = result.supervisor
    out["sensor"] = result.sensor
    out["scenario_file"] = result.scenario.source
    out["model_files"] = model_files(result.scenario)
    out["notes"] = dict(result.scenario.notes)
    out["settings"] = _settings(result.scenario)
    return json_safe(out)


def _settings(scenario: Scenario) -> dict:
    """The scenario as a table, without its source (recorded apart)."""
    settings = to_table(dataclasses.replace(scenario, source=None))
    settings.pop("source", None)
    return settings


def write_run(
    result: RunResult, out_dir: str | Path, timeseries: bool = True
) -> dict[str, Path]:
    """Write ``metrics.json`` and ``timeseries.npz`` (and the baseline's).

    Args:
        result: the run.
        out_dir: where.
        timeseries: also the logs (``timeseries.npz``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"metrics": out / "metrics.json"}
    write_text_atomic(
        paths["metrics"], json.dumps(result_summary(result), indent=2) + "\n"
    )
    if timeseries:
        paths["timeseries"] = out / "timeseries.npz"
        result.log.save(paths["timeseries"], _extras(result))
        if result.baseline is not None:
            paths["baseline"] = out / "baseline_timeseries.npz"
            result.baseline.log.save(paths["baseline"], _extras(result.baseline))
    return paths


def _extras(result: RunResult) -> dict[str, np.ndarray]:
    return {} if result.coupling is None else {"coupling": result.coupling}
