"""benchmarks/tick.py feeds the controller what the closed-loop run fed it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mmnn import Controller
from mmnn.experiments import load_scenario

BENCHMARK = Path(__file__).resolve().parents[1] / "benchmarks" / "tick.py"


@pytest.fixture(scope="module")
def tick(load_script):
    return load_script(BENCHMARK, "tick_benchmark")


def test_the_replay_computes_the_runs_torques_bit_for_bit(tick):
    scenario = load_scenario("paper_a_realistic")
    recorded, logged = tick.record_readings(scenario, 400)
    assert len(recorded) == 400 and logged.shape == (400, 2)
    # the readings arrive as the run's controller saw them: some are new
    assert any(fresh for snapshot in recorded for (_, _, fresh) in snapshot)
    times, torques = tick.time_ticks(
        Controller.from_scenario(scenario), recorded, scenario.dt
    )
    assert times.shape == (400,) and np.all(times > 0.0)
    assert np.all(np.isfinite(torques))
    np.testing.assert_array_equal(torques, logged)
    tick.check_replay("prediction_error", torques, logged)


def test_a_replay_that_differs_stops_the_benchmark(tick):
    logged = np.zeros((3, 2))
    with pytest.raises(SystemExit, match="differ"):
        tick.check_replay("x", logged + 1e-9, logged)
    with pytest.raises(SystemExit, match="not finite"):
        tick.check_replay("x", np.full((3, 2), np.nan), logged)
