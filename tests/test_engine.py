"""The one engine: N runs stepped together equal each run stepped alone.

Every piece of the closed loop steps all its environments at once
(:mod:`mmnn.stacking`), and :mod:`mmnn.experiments.batch` stacks the runs
of one arm into one simulator. A run's numbers must not depend on its
batch: every logged array of every environment is compared bit for bit
(quantised encoders turn a rounding difference into a count, so nothing
less is a meaningful equality).
"""

from __future__ import annotations

import numpy as np
import pytest

from mmnn.decouplers import LEAGUE
from mmnn.errors import SimulationDiverged
from mmnn.experiments import build_experiment, load_scenario, with_decoupler
from mmnn.experiments.batch import batch_groups, run_experiments, stacked_simulator
from mmnn.experiments.sweep import patched
from mmnn.studies.plan import RunSpec
from mmnn.studies.run import run_batch, run_row


def _assert_same_outcome(batched, alone) -> None:
    """Two outcomes (a log or a divergence) equal bit for bit."""
    assert type(batched) is type(alone)
    if isinstance(alone, SimulationDiverged):
        assert (batched.t, batched.reason, batched.state_t) == (
            alone.t,
            alone.reason,
            alone.state_t,
        )
        np.testing.assert_array_equal(batched.q, alone.q)
        batched, alone = batched.log, alone.log
    assert batched.steps == alone.steps
    assert set(batched.arrays) == set(alone.arrays)
    for name, array in alone.arrays.items():
        np.testing.assert_array_equal(batched.arrays[name], array, err_msg=name)
    if alone.weights is not None:
        np.testing.assert_array_equal(batched.weights, alone.weights)


def _league(name: str, duration: float):
    base = load_scenario(name).with_duration(duration)
    return [with_decoupler(base, case) for case in LEAGUE]


@pytest.mark.parametrize(
    ("name", "duration"),
    [
        ("paper_a", 0.3),  # ideal sensors
        ("paper_b_realistic", 0.3),  # hardware-faithful sensors, random shaking
        ("paper_a_stress", 0.3),  # slow, late paths (held samples)
        ("paper_a_robust", 0.2),  # plant effects: friction, payload, model error
        ("paper_a_flexible", 0.25),  # a passive joint; TDE diverges at 0.206 s
        ("paper_a_realistic_imu", 0.2),  # a base IMU, IMU modulators
        ("ur5_rtde", 0.2),  # a 6-joint macro at 500 Hz
    ],
)
def test_every_decoupler_of_a_scenario_in_one_batch_equals_each_run_alone(
    name, duration
):
    """The league of a scenario as the environments of one simulator."""
    scenarios = _league(name, duration)
    experiments = [build_experiment(s) for s in scenarios]
    assert batch_groups(experiments) == [list(range(len(experiments)))]
    together = run_experiments(experiments)
    for scenario, batched in zip(scenarios, together, strict=True):
        alone = run_experiments([build_experiment(scenario)])[0]
        _assert_same_outcome(batched, alone)


def test_runs_that_differ_in_their_settings_share_a_batch():
    """Seeds, noise, encoder counts, filters and gains differ per environment."""
    base = load_scenario("paper_a_realistic").with_duration(0.3)
    changes = [
        {"seed": 3},
        {"seed": 4, "sensor.end_point.noise_m": 30e-6},
        {"seed": 5, "sensor.macro_joints.counts_per_rev": 4096},
        {"seed": 6, "sensor.mini_joints.velocity_cutoff_hz": 80.0},
        {"seed": 7, "decoupler.prediction_error.memory": 2.0},
        {"seed": 8, "mini_controller.kp": 300.0},
    ]
    scenarios = [patched(base, c) for c in changes]
    experiments = [build_experiment(s) for s in scenarios]
    assert len(batch_groups(experiments)) == 1
    together = run_experiments(experiments)
    different = set()
    for scenario, batched in zip(scenarios, together, strict=True):
        alone = run_experiments([build_experiment(scenario)])[0]
        _assert_same_outcome(batched, alone)
        different.add(batched.x[-1].tobytes())
    assert len(different) == len(scenarios)  # the settings did change the runs


def test_runs_that_end_leave_the_others_unchanged():
    """Error bound and singular Jacobian: same time and reason; others go on."""
    base = load_scenario("paper_a").with_duration(0.3)
    scenarios = [
        with_decoupler(base, "rbf"),
        patched(with_decoupler(base, "none"), {"error_bound": 2e-6}),
        patched(with_decoupler(base, "none"), {"initial.q": [0.0, 0.6, 0.0]}),
        patched(with_decoupler(base, "rbf"), {"disturbance.0.frequency": 0.7}),
    ]
    together = run_experiments([build_experiment(s) for s in scenarios])
    assert [isinstance(o, SimulationDiverged) for o in together] == [
        False,
        True,
        True,
        False,
    ]
    assert "exceeds the bound" in together[1].reason
    assert "singular" in together[2].reason
    assert together[1].t > 0.0
    for scenario, batched in zip(scenarios, together, strict=True):
        _assert_same_outcome(batched, run_experiments([build_experiment(scenario)])[0])


def test_a_run_that_ends_leaves_the_others_their_held_samples():
    """Slow, late paths: a survivor keeps the samples it holds between deliveries.

    paper_a_stress's joints arrive every few steps; when a run of the batch
    ends (an error bound, here at about 0.02 s) the others go on holding
    their last samples, as each would alone (the controller's measurement
    is state, not a buffer: dropping a row must keep the other rows').
    """
    base = load_scenario("paper_a_stress").with_duration(0.2)
    scenarios = [
        with_decoupler(base, "prediction_error"),
        patched(with_decoupler(base, "none"), {"error_bound": 2e-6}),
        with_decoupler(base, "dob"),
        with_decoupler(base, "none"),
    ]
    together = run_experiments([build_experiment(s) for s in scenarios])
    assert [isinstance(o, SimulationDiverged) for o in together] == [
        False,
        True,
        False,
        False,
    ]
    assert together[1].t < 0.1
    for scenario, batched in zip(scenarios, together, strict=True):
        _assert_same_outcome(batched, run_experiments([build_experiment(scenario)])[0])


def test_only_runs_of_one_arm_period_and_length_share_a_batch():
    """Different arms, control periods or lengths make different batches."""
    a = load_scenario("paper_a").with_duration(0.2)
    experiments = [
        build_experiment(a),
        build_experiment(with_decoupler(a, "dob")),
        build_experiment(load_scenario("paper_a_realistic").with_duration(0.2)),
        build_experiment(a.with_duration(0.3)),
        build_experiment(patched(a, {"dt": 0.0005})),
        build_experiment(load_scenario("ur5_rtde").with_duration(0.2)),
    ]
    assert batch_groups(experiments) == [[0, 1], [2], [3], [4], [5]]


def test_a_batch_orders_its_environments_by_the_mini_side():
    """Controllers first by structure, decouplers of one kind together."""
    scenarios = _league("paper_a", 0.1)
    simulator, order = stacked_simulator([build_experiment(s) for s in scenarios])
    assert sorted(order) == list(range(len(scenarios)))
    kinds = [scenarios[i].decoupler.kind for i in order]
    # the references run the controller's law but are pieces of their own
    assert len(simulator.parts) == 3
    assert kinds[-2:] == ["oracle", "floor"] or set(kinds[-2:]) == {"oracle", "floor"}


def test_a_window_keeps_the_rows_of_the_full_log():
    """The metrics window's rows of a window log = those rows of the full log."""
    scenario = load_scenario("paper_b_realistic").with_duration(0.4)
    scenario = patched(scenario, {"metrics_window": [0.1, 0.3]})
    full = run_experiments([build_experiment(scenario)])[0]
    window = run_experiments([build_experiment(scenario)], window=True)[0]
    rows = full.window(0.1, 0.3)
    assert window.steps == int(rows.sum()) == 200
    for name, array in window.arrays.items():
        if name == "weights_norm":  # a window log keeps the largest norm only
            continue
        np.testing.assert_array_equal(array, full.arrays[name][rows], err_msg=name)
    assert window.meta["run_steps"] == full.steps


def _rows(name, runs, duration=0.4):
    """Rows of ``runs`` (point, decoupler, changes) through run_batch and run_row."""
    base = patched(
        load_scenario(name),
        {"duration": duration, "metrics_window": [duration / 2, duration]},
    )
    specs = [
        RunSpec(f"p{point}-s0-{case}", point, 0, case, values)
        for point, case, values in runs
    ]
    return run_batch(base, specs), [run_row(base, spec) for spec in specs]


def test_study_rows_of_a_batch_equal_single_run_rows():
    """run_batch's rows (metrics, coupling, flange) = run_row's, bit for bit."""
    batched, single = _rows(
        "paper_a_realistic",
        [
            (0, "none", {"disturbance.0.frequency": 1.1}),
            (0, "prediction_error", {"disturbance.0.frequency": 1.1}),
            (1, "dob", {"disturbance.0.frequency": 0.9}),
        ],
    )
    for b, s in zip(batched, single, strict=True):
        assert b.keys() == s.keys()
        for key, value in s.items():
            if key in ("wall_time_s", "reduction_factor"):
                continue
            assert b[key] == value, key
    assert batched[0]["reduction_factor"] == 1.0
    assert batched[1]["reduction_factor"] > 1.0  # its pair's none run (point 0)
    assert batched[2]["reduction_factor"] is None  # point 1 has no none run
