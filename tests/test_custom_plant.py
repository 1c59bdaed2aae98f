"""A plant of one's own: state, step and task frame are all it must provide.

The example ``examples/custom_plant.py`` (a SciPy-integrated arm) runs a
shipped scenario's controllers, sensors and disturbance; a privileged
reference or a base IMU refuses a plant that offers no truth.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mmnn.errors import ConfigurationError
from mmnn.experiments import build_experiment, load_scenario, with_decoupler
from mmnn.simulation import Simulator

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "custom_plant.py"


@pytest.fixture(scope="module")
def example(load_script):
    return load_script(EXAMPLE, "custom_plant")


def test_the_custom_plant_example_runs_and_agrees_with_the_shipped_plant(example):
    """paper_a for 0.5 s: the two plants' RMS errors agree to 1e-4 relative.

    Both integrate the same rigid arm (RK4 at 1 ms vs RK45 at 1e-10): the
    integrators' difference is far below 1e-4 of the error.
    """
    out = example.main(["--duration", "0.5"])
    shipped, scipy = out["shipped plant"], out["scipy plant"]
    assert shipped > 0.0
    assert scipy == pytest.approx(shipped, rel=1e-4)


def test_a_privileged_reference_refuses_a_plant_without_truth(example):
    scenario = load_scenario("paper_a").with_duration(0.01)
    model = build_experiment(scenario).model
    for kind in ("oracle", "floor"):
        with pytest.raises(ConfigurationError, match="privileged reference"):
            example.simulate(with_decoupler(scenario, kind), example.ScipyPlant(model))


def test_a_base_imu_refuses_a_plant_without_truth(example):
    scenario = load_scenario("paper_a_realistic_imu").with_duration(0.01)
    experiment = build_experiment(scenario)
    shipped = experiment.simulator
    simulator = Simulator(
        example.ScipyPlant(experiment.model),
        shipped.macro_controller,
        shipped.controller,
        scenario.dt,
        sensor=shipped.sensor,
    )
    with pytest.raises(ConfigurationError, match="IMU"):
        simulator.run(experiment.q0, experiment.v0, scenario.duration)
