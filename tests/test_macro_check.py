"""The macro's pre-run diagnosis (:mod:`mmnn.experiments.macro_check`).

The sampled loop's known limit, the refusal threshold, the joint it names
against the run that blows up, and that a good run is unchanged by it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mmnn.errors import MacroLoopUnstable, SimulationDiverged
from mmnn.experiments import build as build_module
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.macro_check import GROWTH_LIMIT, grows_too_much, sampled_loop

DT_S = 0.001  # the scenarios' step [s]


def test_the_sampled_loop_has_its_known_damping_limit():
    """One joint, no stiffness: eigenvalue 1 - kd dt / m, unstable past 2."""
    m, dt = 0.5, 1e-3
    for ratio in (1.9, 2.1):
        loop = sampled_loop(
            np.zeros((1, 1)), np.array([[ratio * m / dt]]), np.array([[1 / m]]), dt
        )
        rho = np.abs(np.linalg.eigvals(loop)).max()
        assert rho == pytest.approx(max(1.0, abs(1.0 - ratio)), abs=1e-12)


def _ur5_with(**gains):
    """ur5_spatial_sinusoid for 0.5 s with macro gains scaled: ``kd=[factors]``."""
    scenario = load_scenario("ur5_spatial_sinusoid")
    settings = scenario.macro_controller
    changed = {
        key: tuple(f * g for f, g in zip(factors, getattr(settings, key), strict=True))
        for key, factors in gains.items()
    }
    mc = type(settings)(**{**settings.__dict__, **changed})
    return scenario.replace(macro_controller=mc).with_duration(0.5)


def test_a_huge_kp_stops_before_the_run_naming_its_joint():
    """Elbow kp x 1e5: MacroLoopUnstable names [macro_controller] and the elbow."""
    scenario = _ur5_with(kp=[1, 1, 1e5, 1, 1, 1])
    with pytest.raises(MacroLoopUnstable, match=r"\[macro_controller\]") as info:
        build_experiment(scenario)
    assert info.value.joint == "elbow_joint"
    assert "'elbow_joint'" in str(info.value)
    assert info.value.kp * DT_S**2 / info.value.inertia > 4.0  # its sampled limit


def test_the_named_joint_is_the_one_that_blows_up(monkeypatch):
    """Every kd x 50: the joint named leads the velocities when the run diverges."""
    scenario = _ur5_with(kd=[50] * 6)
    with pytest.raises(MacroLoopUnstable) as info:
        build_experiment(scenario)
    monkeypatch.setattr(build_module, "check_macro_loop", lambda *a, **k: 1.0)
    experiment = build_experiment(scenario)
    with pytest.raises(SimulationDiverged) as diverged:
        experiment.run()
    assert diverged.value.t < 0.05  # it blows up within a few steps
    n = experiment.model.n_macro
    fastest = int(np.argmax(np.abs(diverged.value.v[:n])))
    assert info.value.joint == experiment.model.macro_joints[fastest]


@pytest.mark.parametrize(
    "name", ["paper_a", "paper_a_flexible", "ur5_rtde", "panda_spatial_sinusoid"]
)
def test_shipped_scenarios_pass_the_check(name):
    """The shipped scenarios build: their macro loops are stable."""
    build_experiment(load_scenario(name).with_duration(0.2))


def test_the_check_changes_nothing_in_a_good_run(monkeypatch):
    """A good run is the same, bit for bit, with the check and without it."""
    scenario = load_scenario("ur5_spatial_sinusoid").with_duration(0.2)
    checked = build_experiment(scenario).run()
    monkeypatch.setattr(build_module, "check_macro_loop", lambda *a, **k: 1.0)
    unchecked = build_experiment(scenario).run()
    assert np.array_equal(checked.q, unchecked.q)
    assert np.array_equal(checked.tau, unchecked.tau)


def test_a_slow_growth_within_the_run_is_left_to_the_run():
    """Barely unstable (1.0001x per step): refused only if it grows 1e6x in the run."""
    steps = math.ceil(math.log(GROWTH_LIMIT) / math.log(1.0001))
    assert not grows_too_much(1.0001, 1000)  # x 1.1 in 1 s
    assert not grows_too_much(1.0001, steps - 1)
    assert grows_too_much(1.0001, steps)
    assert not grows_too_much(0.999, 10**9)
