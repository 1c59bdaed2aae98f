"""Parameter sweeps: one scenario, many settings, run on a local Dask cluster.

Settings are changed by dotted paths into the scenario, e.g.
``{"decoupler.rbf.adaptation_gain": 1e3, "disturbance.0.frequency": 2.0}``;
each value is checked against the field's type like a scenario file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from ..config import to_table
from ..decouplers import DECOUPLERS
from ..errors import ScenarioError, SimulationDiverged
from .runner import run_scenario
from .scenario import Scenario, scenario_from_table


def patched(scenario: Scenario, changes: Mapping[str, object]) -> Scenario:
    """A copy of ``scenario`` with the dotted-path settings replaced.

    The changes are applied to the scenario's table (as a scenario file
    would hold it, ``extends`` resolved) and the result is read back as a
    scenario, so every value is checked against its field's type and the
    scenario is validated once, with all changes made (a new duration and
    a new metrics window together, say). ``decoupler.<type>.<key>`` reaches
    a type's table, created when the scenario has none.

    Raises:
        ScenarioError: unknown path or a value of the wrong type.
    """
    table = to_table(scenario)
    for path, value in changes.items():
        set_path(table, path.split("."), value, path)
    return scenario_from_table(table, f"{scenario.name} (changed by {list(changes)})")


def set_path(table: dict, parts: list[str], value, path: str) -> None:
    """Set ``table[parts[0]][parts[1]]...`` = ``value``, in place.

    Raises:
        ScenarioError: a part of the path that the table does not have.
    """
    node = table
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            try:
                index = int(part)
                node[index]
            except (ValueError, IndexError) as err:
                raise ScenarioError(
                    f"{path}: {part!r} is not an index of {len(node)} entries"
                ) from err
            if last:
                node[index] = value
                return
            node = node[index]
            continue
        if not isinstance(node, dict):
            raise ScenarioError(f"{path}: cannot go into {node!r}")
        parent = parts[depth - 1] if depth else None
        if part not in node:
            if parent == "decoupler" and part in DECOUPLERS:
                node[part] = {}  # a type's table the scenario does not give
            elif not (last and (parent in DECOUPLERS or parent == "notes")):
                # (a type's own keys are checked when the table is read back)
                raise ScenarioError(
                    f"{path}: {part!r} is not one of {', '.join(sorted(node))}"
                )
        if last:
            node[part] = value
            return
        node = node[part]


def run_point(scenario: Scenario) -> dict:
    """Run one scenario and return its metrics (or why it diverged).

    The metrics of :class:`~mmnn.experiments.metrics.Metrics`, the true
    coupling's RMS among them, as a dict with ``diverged`` False; or
    ``diverged`` True with the time ``t`` and the ``reason``.
    """
    try:
        result = run_scenario(scenario, baseline=False)
    except SimulationDiverged as err:
        return {"diverged": True, "t": err.t, "reason": err.reason}
    metrics = result.metrics.to_dict()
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
        workers: processes of the local Dask cluster (default: the core
            count; 1 runs here, one after another), see
            :func:`mmnn.studies.parallel.map_runs`.
        progress: called as ``progress(done, total)`` after each run.

    Returns:
        One dict per point: the point's changes under ``"point"`` and the
        metrics (or ``diverged``, ``t``, ``reason``).
    """
    from ..studies.parallel import map_runs

    scenarios = [patched(scenario, point) for point in points]
    results = map_runs(run_point, scenarios, workers, progress)
    for result, point in zip(results, points, strict=True):
        result["point"] = dict(point)
    return results
