"""One study run on a worker: build it from (scenario, changes), run, reduce.

A study keeps one row per run, so a run computes what the row needs and
nothing more: no time series (unless the study asks for them:
``timeseries = true``), no Lyapunov check, no figures, and the true
coupling and the flange motion only over the metrics window (the only
rows the metrics read). The metrics are those of ``metrics.json``, bit for
bit (:func:`mmnn.experiments.metrics.compute_metrics` on the same rows).

Runs that the batched loop supports (:mod:`mmnn.simulation.batch`) and
that share a true arm, period and length go through it together
(:func:`run_batch`); their rows equal the single-run rows bit for bit.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..analysis.coupling import full_states
from ..errors import InvalidParameter, MmnnError, SimulationDiverged
from ..experiments.build import Experiment, build_experiment
from ..experiments.metrics import (
    Metrics,
    compute_metrics,
    reduction_factor,
    window_metrics_from_rows,
)
from ..experiments.scenario import Scenario
from ..experiments.sweep import patched
from ..simulation import SimulationLog
from ..simulation.batch import (
    BatchedLoop,
    BatchOutcome,
    batch_groups,
    batch_signature,
)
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
    row = _single_row(run, experiment, reference, log)
    row["wall_time_s"] = time.perf_counter() - start
    return row


#: The row key under which :func:`run_row` returns the log it was asked for;
#: the client writes it to its own file and it is not a column.
LOG = "__log"


def _single_row(
    run: RunSpec, experiment: Experiment, reference: dict | None, log: bool = False
) -> dict:
    """The row of a built run, through the single-run simulator."""
    start = time.perf_counter()
    row = _row_head(run, experiment)
    try:
        result = experiment.run()
    except SimulationDiverged as err:
        row.update(diverged=True, diverged_t_s=err.t, diverged_reason=err.reason)
        result = err.log
    else:
        metrics = window_metrics(experiment, result)
        row.update(scalar_metrics(metrics))
        row["reduction_factor"] = _reduction(run, metrics, reference)
    if log and result is not None:
        row[LOG] = result
    row["wall_time_s"] = time.perf_counter() - start
    return row


def run_batch(
    base: Scenario, runs: list[RunSpec], references: dict | None = None
) -> list[dict]:
    """Run several study runs, those that can together; their rows, in order.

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
    rows: list[dict | None] = [None] * len(runs)
    batched = set()
    for members in batch_groups(experiments):
        outcomes = BatchedLoop([experiments[i] for i in members]).run()
        for i, outcome in zip(members, outcomes, strict=True):
            rows[i] = _batched_row(runs[i], experiments[i], outcome)
            batched.add(i)
    for i, run in enumerate(runs):
        if i not in batched:
            rows[i] = _single_row(run, experiments[i], None)
    nones = dict(references or {})
    for run, row in zip(runs, rows, strict=True):
        if run.decoupler == "none":
            nones[run.pair] = row
    for run, row in zip(runs, rows, strict=True):
        if not row["diverged"] and run.decoupler != "none":
            row["reduction_factor"] = _reduction_from_rows(row, nones.get(run.pair))
    wall = (time.perf_counter() - start) / max(len(runs), 1)
    for i in batched:
        rows[i]["wall_time_s"] = wall
    return rows


def _batched_row(run: RunSpec, experiment: Experiment, outcome: BatchOutcome) -> dict:
    """The row of a run of the batched loop (reduction against itself for none)."""
    row = _row_head(run, experiment)
    if outcome.diverged is not None:
        t, reason = outcome.diverged
        row.update(diverged=True, diverged_t_s=t, diverged_reason=reason)
        return row
    scenario = experiment.scenario
    model = experiment.plant.model
    nm = model.n_macro
    coupling, flange = model.coupling_and_flange_rows(
        outcome.q, outcome.v, outcome.a[:, :nm]
    )
    metrics = window_metrics_from_rows(
        outcome.error,
        outcome.q[:, :nm],
        outcome.correction,
        outcome.tau[:, nm:],
        scenario.metrics_window,
        outcome.weights_norm_max,
        outcome.steps,
        {
            "decoupler": scenario.decoupler.kind,
            "seed": scenario.seed,
            "wall_time_s": outcome.wall_time_s,
        },
        coupling,
        flange,
    )
    row.update(scalar_metrics(metrics))
    if run.decoupler == "none":
        row["reduction_factor"] = reduction_factor(
            metrics.rms_error_m, metrics.rms_error_m
        )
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
        **flatten_sensor(experiment.simulator.sensor.describe()),
        "diverged": False,
        "diverged_t_s": None,
        "diverged_reason": None,
    }


def check_runs(
    base: Scenario, runs: list[RunSpec]
) -> list[tuple[str, str | None, str]]:
    """Build each run without running it.

    Returns:
        Per run ``(run_id, batch key or None, failure message or "")``:
        runs with equal keys can share the batched loop (same true arm,
        period and length, nothing :func:`batch_obstacle` names).
    """
    out = []
    for run in runs:
        try:
            experiment = build_experiment(patched(base, run.changes))
        except MmnnError as err:
            out.append((run.run_id, None, str(err)))
            continue
        out.append((run.run_id, batch_key(experiment), ""))
    return out


def batch_key(experiment: Experiment) -> str | None:
    """A run's :func:`~mmnn.simulation.batch.batch_signature` as text, or None."""
    signature = batch_signature(experiment)
    return None if signature is None else repr(signature)


def window_metrics(experiment: Experiment, log: SimulationLog) -> Metrics:
    """The run's metrics, the true coupling and flange computed on the window only.

    Equal to the metrics of :func:`mmnn.experiments.run_scenario`: the
    rows outside the window, which :func:`compute_metrics` does not read,
    are left NaN.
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
    plant = experiment.plant
    model = plant.model
    q, v, a = full_states(model, log, plant.passive_names)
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


def _reduction(run: RunSpec, metrics: Metrics, reference: dict | None):
    """RMS(none) / RMS(run) against the paired none run; None when unknown."""
    if run.decoupler == "none":
        return reduction_factor(metrics.rms_error_m, metrics.rms_error_m)
    return _reduction_from_rows({"rms_error_m": metrics.rms_error_m}, reference)
