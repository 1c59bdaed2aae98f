"""One study run on a worker: build it from (scenario, changes), run, reduce.

A study keeps one row per run, so a run computes what the row needs and
nothing more: only its metrics window's steps are kept (unless the study
asks for the time series: ``timeseries = true``), no Lyapunov check, no
figures, and the true coupling and the flange motion only over the window
(the only rows the metrics read). The metrics are those of
``metrics.json``, bit for bit
(:func:`mmnn.experiments.metrics.compute_metrics` on the same rows).

Runs that share a true arm, period and length are stepped together by the
one simulator (:func:`run_batch`, :mod:`mmnn.experiments.batch`); a run
gives the same row alone or in a batch.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..analysis.coupling import full_states
from ..errors import InvalidParameter, MmnnError, SimulationDiverged
from ..experiments.batch import batch_key, run_experiments
from ..experiments.build import Experiment, build_experiment, sensor_record
from ..experiments.metrics import Metrics, compute_metrics, reduction_factor
from ..experiments.scenario import Scenario
from ..experiments.sweep import patched
from ..simulation import SimulationLog
from .plan import RunSpec
from .schema import flatten_sensor


def run_row(
    base: Scenario, run: RunSpec, reference: dict | None = None, log: bool = False
) -> dict:
    """Run one study run and return its results row.

    Args:
        base: the study's scenario.
        run: the run (its changes are applied to ``base`` here, on the
            worker, so that any worker builds the same run).
        reference: the row of the paired ``none`` run, when the study has
            one (for ``reduction_factor``).
        log: also return the run's log (a study with ``timeseries = true``),
            under :data:`LOG`: the whole run, or up to the divergence.

    Returns:
        The row: identity, path values, metrics, sensor record, outcome.

    Raises:
        MmnnError: the run could not be built (divergence is a result, not
            an error).
    """
    start = time.perf_counter()
    experiment = build_experiment(patched(base, run.changes))
    outcome = run_experiments([experiment], window=not log)[0]
    row = _row(run, experiment, outcome)
    if not row["diverged"]:
        row["reduction_factor"] = _reduction_from_rows(row, reference)
        if run.decoupler == "none":
            row["reduction_factor"] = reduction_factor(
                row["rms_error_m"], row["rms_error_m"]
            )
    if log:
        row[LOG] = outcome.log if isinstance(outcome, SimulationDiverged) else outcome
    row["wall_time_s"] = time.perf_counter() - start
    return row


#: The row key under which :func:`run_row` returns the log it was asked for;
#: the client writes it to its own file and it is not a column.
LOG = "__log"


def run_batch(
    base: Scenario, runs: list[RunSpec], references: dict | None = None
) -> list[dict]:
    """Run several study runs, together where they can; their rows, in order.

    Args:
        base: the study's scenario.
        runs: the runs; a pair's ``none`` run, when the study has one, is
            among them or in ``references``.
        references: persisted ``none`` rows by pair (a resumed study).

    Returns:
        One row per run, as :func:`run_row` gives it.
    """
    start = time.perf_counter()
    experiments = [build_experiment(patched(base, run.changes)) for run in runs]
    outcomes = run_experiments(experiments, window=True)
    rows = [
        _row(run, experiment, outcome)
        for run, experiment, outcome in zip(runs, experiments, outcomes, strict=True)
    ]
    nones = dict(references or {})
    for run, row in zip(runs, rows, strict=True):
        if run.decoupler == "none":
            nones[run.pair] = row
    for run, row in zip(runs, rows, strict=True):
        if row["diverged"]:
            continue
        if run.decoupler == "none":
            row["reduction_factor"] = reduction_factor(
                row["rms_error_m"], row["rms_error_m"]
            )
        else:
            row["reduction_factor"] = _reduction_from_rows(row, nones.get(run.pair))
    wall = (time.perf_counter() - start) / max(len(runs), 1)
    for row in rows:
        row["wall_time_s"] = wall
    return rows


def _row(run: RunSpec, experiment: Experiment, outcome) -> dict:
    """A run's row from its outcome: its window's metrics, or its divergence."""
    row = _row_head(run, experiment)
    if isinstance(outcome, SimulationDiverged):
        row.update(
            diverged=True, diverged_t_s=outcome.t, diverged_reason=outcome.reason
        )
        return row
    row.update(scalar_metrics(window_metrics(experiment, outcome)))
    return row


def _row_head(run: RunSpec, experiment: Experiment) -> dict:
    """A row's identity, path values, seed, sensor record and a clean outcome."""
    return {
        "run_id": run.run_id,
        "point": run.point,
        "sample": run.sample,
        "decoupler": run.decoupler,
        **run.values,
        "seed": experiment.scenario.seed,
        **flatten_sensor(sensor_record(experiment)),
        "diverged": False,
        "diverged_t_s": None,
        "diverged_reason": None,
    }


def check_runs(
    base: Scenario, runs: list[RunSpec]
) -> list[tuple[str, str | None, str]]:
    """Build each run without running it.

    Returns:
        Per run ``(run_id, batch key, failure message or "")``: runs with
        equal keys can be stepped together (:func:`mmnn.experiments.batch.batch_key`).
    """
    out = []
    for run in runs:
        try:
            experiment = build_experiment(patched(base, run.changes))
        except MmnnError as err:
            out.append((run.run_id, None, str(err)))
            continue
        out.append((run.run_id, repr(batch_key(experiment)), ""))
    return out


def window_metrics(experiment: Experiment, log: SimulationLog) -> Metrics:
    """The run's metrics, from the rows of its log inside the metrics window.

    Equal to the metrics of :func:`mmnn.experiments.run_scenario`, which
    computes them from the same rows.
    """
    scenario = experiment.scenario
    window = scenario.metrics_window
    rows = np.flatnonzero(log.window(*window))
    if rows.size == 0:
        raise InvalidParameter(
            "metrics_window",
            list(window),
            f"holds no step of the run (0 to {log.duration:g} s)",
        )
    truth = experiment.plant.truth
    model = truth.model
    q, v, a = full_states(model, log, truth.passive_names)
    nm = model.n_macro
    coupling = np.full((log.steps, model.task_dim), np.nan)
    flange = np.full((log.steps, 3), np.nan)
    coupling[rows], flange[rows] = model.coupling_and_flange_rows(
        q[rows], v[rows], a[rows, :nm]
    )
    return compute_metrics(log, window, coupling, flange)


def scalar_metrics(metrics: Metrics) -> dict:
    """The metrics' scalar fields (the decoupler and the lists left out)."""
    out = metrics.to_dict()
    return {
        key: value
        for key, value in out.items()
        if key != "decoupler" and not isinstance(value, list)
    }


def _reduction_from_rows(row: dict, reference: dict | None):
    """RMS(none) / RMS(run) from two rows; None when the none run is unknown."""
    if reference is None or reference.get("diverged", True):
        return None
    base = reference.get("rms_error_m")
    if base is None or not math.isfinite(base):
        return None
    return reduction_factor(base, row["rms_error_m"])
