"""``mmnn paper`` and ``mmnn sweep-frequency`` on the study engine: same results."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from mmnn.errors import SimulationDiverged
from mmnn.experiments import load_scenario, run_paper
from mmnn.experiments.frequency import frequency_sweep
from mmnn.experiments.sweep import patched
from mmnn.studies import StudyError
from mmnn.studies.parallel import map_grouped, map_runs


def square(x: float) -> float:
    return x * x


def test_map_runs_keeps_the_order_of_the_items():
    """Results come back in the items' order whatever finishes first."""
    items = list(range(12))
    assert map_runs(square, items, workers=2) == [x * x for x in items]


def total(x: np.ndarray) -> float:
    return float(x.sum())


def test_map_runs_sends_large_items_as_data_not_in_the_task_graph():
    """Items of 16 MB each (mmnn paper's figures take full logs): no graph warning.

    Dask warns when a task graph it is sent exceeds 10 MB; items embedded in
    the graph would make it 48 MB.
    """
    items = [np.full(2_000_000, float(k)) for k in range(3)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Sending large graph" would raise here
        assert map_runs(total, items, workers=2) == [2e6 * k for k in range(3)]


def test_map_runs_refuses_zero_workers():
    with pytest.raises(StudyError, match="workers"):
        map_runs(square, [1, 2], workers=0)


def group_sum(key: str, results: list) -> tuple[str, float]:
    return key, sum(results)


@pytest.mark.parametrize("workers", [1, 2])
def test_map_grouped_follows_each_group_with_its_results_in_order(workers):
    """Each group's function gets its items' results, in the group's order."""
    items = list(range(6))
    groups = [("odd", [5, 1, 3]), ("low", [0, 1]), ("all", items)]
    results, followed = map_grouped(square, items, groups, group_sum, workers)
    assert results == [x * x for x in items]
    assert followed == [("odd", 35), ("low", 1), ("all", 55)]


def test_map_grouped_gives_the_items_in_the_order_asked_for_and_results_in_theirs():
    """``order`` sets which items the workers get first, not the results' order."""
    items = list(range(8))
    order = [7, 3, 0, 1, 2, 4, 5, 6]
    results, followed = map_grouped(
        square, items, [("all", items)], group_sum, workers=2, order=order
    )
    assert results == [x * x for x in items] and followed == [("all", 140)]
    with pytest.raises(StudyError, match="permutation"):
        map_grouped(square, items, (), None, workers=2, order=[0, 1])


def test_map_grouped_refuses_an_index_that_is_not_an_item():
    with pytest.raises(StudyError, match="group 'g'"):
        map_grouped(square, [1, 2], [("g", [0, 2])], group_sum, workers=1)
    with pytest.raises(StudyError, match="group 'e'"):
        map_grouped(square, [1, 2], [("e", [])], group_sum, workers=1)
    with pytest.raises(StudyError, match="without a function"):
        map_grouped(square, [1, 2], [("g", [0])], None, workers=1)


def failing_group(key, results):
    raise ValueError(f"group {key} failed")


def test_a_group_that_raises_raises_in_the_caller():
    with pytest.raises(ValueError, match="group g failed"):
        map_grouped(square, [1, 2, 3], [("g", [0, 1])], failing_group, workers=2)


def diverging(duration: float):
    from mmnn.experiments import build_experiment

    scenario = patched(
        load_scenario("paper_a"),
        {"duration": duration, "metrics_window": [0.0, duration], "error_bound": 1e-6},
    )
    return build_experiment(scenario).run()


def test_a_run_that_raises_raises_in_the_caller():
    """A worker's SimulationDiverged reaches the caller as itself."""
    with pytest.raises(SimulationDiverged):
        map_runs(diverging, [0.2, 0.3], workers=2)


def test_the_paper_on_two_workers_equals_one_worker():
    """Every run's metrics, log, coupling and Lyapunov check, bit for bit."""
    kwargs = {
        "duration": 0.4,
        "scenarios": ("paper_a", "paper_b"),
        "cases": ("none", "rbf"),
    }
    one = run_paper(workers=1, **kwargs)
    two = run_paper(workers=2, keep_logs=True, **kwargs)
    assert list(two.runs) == list(one.runs) == ["paper_a", "paper_b"]
    for name, runs in one.runs.items():
        assert list(two.runs[name]) == list(runs)
        for case, a in runs.items():
            b = two.runs[name][case]
            ma, mb = a.metrics.to_dict(), b.metrics.to_dict()
            ma.pop("wall_time_s"), mb.pop("wall_time_s")
            assert ma == mb
            for key, column in a.log.arrays.items():
                np.testing.assert_array_equal(column, b.log.arrays[key], err_msg=key)
            np.testing.assert_array_equal(a.coupling, b.coupling)
            assert [c.to_dict() for c in a.lyapunov] == [
                c.to_dict() for c in b.lyapunov
            ]
            assert a.sensor == b.sensor


def test_the_frequency_sweep_on_two_workers_equals_one_worker():
    scenario = load_scenario("paper_a")
    args = (scenario, [0.8, 1.5], ["rbf"])
    one = frequency_sweep(*args, duration=0.4, workers=1)
    two = frequency_sweep(*args, duration=0.4, workers=2)
    assert one.rms == two.rms
    assert all(np.isfinite(v) for values in one.rms.values() for v in values)


def test_a_workers_error_reaches_the_caller_without_dasks_report(tmp_path):
    """A task that raises: the caller gets the error; no "Compute Failed" first.

    Dask's worker logs each failed task with its traceback at ERROR; the
    local cluster silences it, so that a command's one error line is alone.
    """
    import subprocess
    import sys

    script = (
        "import math\n"
        "from mmnn.studies.parallel import map_runs\n"
        "try:\n"
        "    map_runs(math.sqrt, [-1.0, -2.0, -3.0], workers=2)\n"
        "except ValueError as err:\n"
        "    print('caller got', err)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=240
    )
    assert "caller got math domain error" in done.stdout, done.stderr
    assert "Compute Failed" not in done.stderr
    assert "Traceback" not in done.stderr


def test_importing_the_worker_preload_leaves_ctrl_c_alone():
    """Only a worker's start (Dask's dask_setup hook) ignores SIGINT.

    Importing the module (a test walking the package does) must not: the
    importing process's later children would inherit the ignore, and Ctrl-C
    would stop none of them.
    """
    import importlib
    import signal

    before = signal.getsignal(signal.SIGINT)
    module = importlib.import_module("mmnn.studies.worker_signals")
    assert signal.getsignal(signal.SIGINT) is before
    assert callable(module.dask_setup)
