"""Parameter sweeps: one scenario, many settings, run in parallel processes.

Settings are changed by dotted paths into the scenario, e.g.
``{"decoupler.rbf.adaptation_gain": 1e3, "disturbance.0.frequency": 2.0}``;
each value is checked against the field's type like a scenario file.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from ..config import replace_path
from ..errors import SimulationDiverged
from .build import build_experiment, build_model
from .metrics import compute_metrics
from .scenario import Scenario


def patched(scenario: Scenario, changes: Mapping[str, object]) -> Scenario:
    """A copy of ``scenario`` with the dotted-path settings replaced.

    Raises:
        ScenarioError: unknown path or a value of the wrong type.
    """
    for path, value in changes.items():
        scenario = replace_path(scenario, path.split("."), value, path)
    return scenario


def run_point(scenario: Scenario) -> dict:
    """Run one scenario and return its metrics (or why it diverged)."""
    experiment = build_experiment(scenario, build_model(scenario))
    try:
        log = experiment.run()
    except SimulationDiverged as err:
        return {"diverged": True, "t": err.t, "reason": err.reason}
    metrics = compute_metrics(log, scenario.metrics_window).to_dict()
    metrics["diverged"] = False
    return metrics


def run_sweep(
    scenario: Scenario,
    points: Sequence[Mapping[str, object]],
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Run ``scenario`` patched with each point; metrics in the same order.

    Args:
        scenario: the base scenario.
        points: one mapping of dotted-path changes per run.
        workers: processes (default: the CPU count, at most the points).
        progress: called as ``progress(done, total)`` after each run.

    Returns:
        One dict per point: the point's changes under ``"point"`` and the
        metrics (or ``diverged``, ``t``, ``reason``).
    """
    scenarios = [patched(scenario, point) for point in points]
    workers = max(1, min(workers or os.cpu_count() or 1, len(scenarios)))
    results: list[dict] = [{} for _ in scenarios]
    if workers == 1:
        for i, s in enumerate(scenarios):
            results[i] = run_point(s)
            if progress:
                progress(i + 1, len(scenarios))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_point, s): i for i, s in enumerate(scenarios)}
            for done, future in enumerate(as_completed(futures), start=1):
                results[futures[future]] = future.result()
                if progress:
                    progress(done, len(scenarios))
    for result, point in zip(results, points, strict=True):
        result["point"] = dict(point)
    return results
