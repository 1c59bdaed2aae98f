"""One study run on a worker: build it from (scenario, changes), run, reduce.

A study keeps one row per run, so a run computes what the row needs and
nothing more: no time series, no Lyapunov check, no figures, and the true
coupling and the flange motion only over the metrics window (the only
rows the metrics read). The metrics are those of ``metrics.json``, bit for
bit (:func:`mmnn.experiments.metrics.compute_metrics` on the same rows).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..analysis.coupling import full_states
from ..errors import InvalidParameter, MmnnError, SimulationDiverged
from ..experiments.build import Experiment, build_experiment
from ..experiments.metrics import Metrics, compute_metrics, reduction_factor
from ..experiments.scenario import Scenario
from ..experiments.sweep import patched
from ..simulation import SimulationLog
from .plan import RunSpec
from .schema import flatten_sensor


def run_row(base: Scenario, run: RunSpec, reference: dict | None = None) -> dict:
    """Run one study run and return its results row.

    Args:
        base: the study's scenario.
        run: the run (its changes are applied to ``base`` here, on the
            worker, so that any worker builds the same run).
        reference: the row of the paired ``none`` run, when the study has
            one (for ``reduction_factor``).

    Returns:
        The row: identity, path values, metrics, sensor record, outcome.

    Raises:
        MmnnError: the run could not be built (divergence is a result, not
            an error).
    """
    start = time.perf_counter()
    scenario = patched(base, run.changes)
    experiment = build_experiment(scenario)
    row = {
        "run_id": run.run_id,
        "point": run.point,
        "sample": run.sample,
        "decoupler": run.decoupler,
        **run.values,
        "seed": scenario.seed,
        **flatten_sensor(experiment.simulator.sensor.describe()),
        "diverged": False,
        "diverged_t_s": None,
        "diverged_reason": None,
    }
    try:
        log = experiment.run()
    except SimulationDiverged as err:
        row.update(diverged=True, diverged_t_s=err.t, diverged_reason=err.reason)
    else:
        metrics = window_metrics(experiment, log)
        row.update(scalar_metrics(metrics))
        row["reduction_factor"] = _reduction(run, metrics, reference)
    row["wall_time_s"] = time.perf_counter() - start
    return row


def check_runs(base: Scenario, runs: list[RunSpec]) -> list[tuple[str, str]]:
    """Build each run without running it; ``(run_id, message)`` of those that fail."""
    failures = []
    for run in runs:
        try:
            build_experiment(patched(base, run.changes))
        except MmnnError as err:
            failures.append((run.run_id, str(err)))
    return failures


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
    for k in rows:
        coupling[k] = model.coupling_residual_unchecked(q[k], v[k], a[k, :nm]).total
        flange[k] = model.flange_position(q[k])
    return compute_metrics(log, window, coupling, flange)


def scalar_metrics(metrics: Metrics) -> dict:
    """The metrics' scalar fields (the decoupler and the lists left out)."""
    out = metrics.to_dict()
    return {
        key: value
        for key, value in out.items()
        if key != "decoupler" and not isinstance(value, list)
    }


def _reduction(run: RunSpec, metrics: Metrics, reference: dict | None):
    """RMS(none) / RMS(run) against the paired none run; None when unknown."""
    if run.decoupler == "none":
        return reduction_factor(metrics.rms_error_m, metrics.rms_error_m)
    if reference is None or reference.get("diverged", True):
        return None
    base = reference.get("rms_error_m")
    if base is None or not math.isfinite(base):
        return None
    return reduction_factor(base, metrics.rms_error_m)
