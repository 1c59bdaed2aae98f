"""The batched loop (mmnn.simulation.batch) against the single-run engine.

Every environment of a batch must compute what its own single run
computes: the same window rows, the same metrics, the same divergence time
and reason, whatever else shares the batch. The issue asks for 1e-12; the
two engines run the same kernels and the same ABA (world convention, see
mmnn.model.macro_mini.ABA_CONVENTION), so they are held to bit equality.
"""

from __future__ import annotations

import numpy as np
import pytest

from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.sweep import patched
from mmnn.simulation.batch import BatchedLoop, batch_groups, batch_obstacle
from mmnn.studies.plan import RunSpec
from mmnn.studies.run import batch_key, run_batch, run_row


def _changes(duration, **extra):
    return {"duration": duration, "metrics_window": (duration / 2, duration), **extra}


def _scenarios(name, duration, variations):
    base = load_scenario(name)
    return [patched(base, _changes(duration, **v)) for v in variations]


VARIATIONS_A = [
    {"disturbance.0.frequency": 0.8},
    {"disturbance.0.frequency": 1.3, "decoupler.type": "none"},
    {"mini_controller.kp": 300.0, "mini_controller.kd": 34.64, "decoupler.type": "rbf"},
    {"disturbance.0.amplitude": 35.0, "decoupler.rbf.adaptation_gain": 5000.0},
]


@pytest.mark.parametrize(
    ("name", "variations", "duration"),
    [
        ("paper_a", VARIATIONS_A, 0.6),
        ("paper_b", [{}, {"decoupler.type": "none"}], 0.4),
        ("ur5_spatial_sinusoid", [{}, {"decoupler.type": "none"}], 0.2),
    ],
)
def test_every_environment_follows_its_single_run(name, variations, duration):
    """Window rows and weight norm of each environment = its Simulator run."""
    scenarios = _scenarios(name, duration, variations)
    experiments = [build_experiment(s) for s in scenarios]
    assert batch_groups(experiments) == [list(range(len(experiments)))]
    outcomes = BatchedLoop(experiments).run()
    for scenario, outcome in zip(scenarios, outcomes, strict=True):
        log = build_experiment(scenario).run()
        rows = np.flatnonzero(log.window(*scenario.metrics_window))
        assert outcome.diverged is None
        assert outcome.steps == log.steps
        np.testing.assert_array_equal(outcome.rows, rows)
        for column in ("q", "v", "a", "x", "tau", "correction"):
            expected = getattr(log, column)[rows]
            np.testing.assert_array_equal(getattr(outcome, column), expected, column)
        weights = np.linalg.norm(log.weights_norm, axis=1).max()
        # the log's norm is numpy's (einsum, then norm), the batch's a kernel's
        assert outcome.weights_norm_max == pytest.approx(weights, rel=1e-14)
        # the run moved: a test on a still arm would prove nothing
        assert np.ptp(outcome.q[:, 0]) > 1e-4


def test_an_environment_does_not_depend_on_its_batch():
    """The same run alone and among others: bit-identical rows."""
    scenarios = _scenarios("paper_a", 0.3, VARIATIONS_A)
    together = BatchedLoop([build_experiment(s) for s in scenarios]).run()
    alone = BatchedLoop([build_experiment(scenarios[2])]).run()[0]
    for column in ("q", "v", "a", "x", "tau", "correction"):
        np.testing.assert_array_equal(
            getattr(together[2], column), getattr(alone, column)
        )
    assert together[2].weights_norm_max == alone.weights_norm_max


def _rows(name, decoupler_changes, duration=0.4):
    """Rows of run_batch and of run_row for the same runs."""
    base = patched(load_scenario(name), _changes(duration))
    runs = [
        RunSpec(f"p{i}-s0-{kind}", i, 0, kind, values)
        for i, (kind, values) in enumerate(decoupler_changes)
    ]
    return run_batch(base, runs), [run_row(base, run) for run in runs]


def _assert_same_row(batched, single):
    assert batched.keys() == single.keys()
    for key, value in single.items():
        if key in ("wall_time_s", "reduction_factor"):
            continue
        got = batched[key]
        if key == "weights_norm_max":
            assert got == pytest.approx(value, rel=1e-14), key
        else:
            assert got == value, key


def test_study_rows_of_a_batch_equal_single_run_rows():
    """run_batch's rows (metrics, coupling, flange) = run_row's, to 1e-12."""
    batched, single = _rows(
        "paper_a",
        [
            ("none", {"disturbance.0.frequency": 1.1}),
            ("rbf", {"disturbance.0.frequency": 1.1}),
            ("rbf", {"disturbance.0.frequency": 0.9}),
        ],
    )
    for b, s in zip(batched, single, strict=True):
        _assert_same_row(b, s)
    # reductions come from the pair's own none run (point 0 for point 0 only)
    assert batched[0]["reduction_factor"] == 1.0
    assert batched[1]["reduction_factor"] is None  # point 1 has no none run here
    assert batched[1]["coupling_rms_m_s2"] > 0.0


def test_diverging_environments_stop_as_their_single_runs_stop():
    """Error bound and singular Jacobian: same time and reason; others go on."""
    batched, single = _rows(
        "paper_a",
        [
            ("rbf", {}),
            ("none", {"error_bound": 2e-6}),  # past the bound after a few ms
            ("none", {"initial.q": [0.0, 0.6, 0.0]}),  # mini stretched: singular
            ("rbf", {"disturbance.0.frequency": 0.7}),
        ],
    )
    assert [row["diverged"] for row in single] == [False, True, True, False]
    for b, s in zip(batched, single, strict=True):
        _assert_same_row(b, s)
    assert "exceeds the bound" in batched[1]["diverged_reason"]
    assert "singular" in batched[2]["diverged_reason"]
    assert batched[1]["diverged_t_s"] > 0.0


def test_what_the_batch_does_not_model_runs_alone():
    """A base IMU, plant effects, moving references: named, run singly."""
    imu = build_experiment(load_scenario("paper_a_realistic_imu"))
    robust = build_experiment(load_scenario("paper_a_robust"))
    assert "IMU" in batch_obstacle(imu)
    assert "plant effects" in batch_obstacle(robust)
    assert batch_key(imu) is None
    with pytest.raises(ValueError, match="cannot share a batch"):
        BatchedLoop([imu])
    # the sensor models and the default decoupler are modelled
    assert batch_obstacle(build_experiment(load_scenario("paper_a_realistic"))) is None
    # a payload changes the true arm: another batch
    a = build_experiment(load_scenario("paper_a"))
    b = build_experiment(
        patched(
            load_scenario("paper_a"),
            {"plant.payload": {"mass": 0.5, "com": [0.02, 0.0, 0.0]}},
        )
    )
    assert batch_obstacle(b) is None
    assert batch_groups([a, b, a]) == [[0, 2], [1]]
    assert batch_key(a) != batch_key(b)
    batched, single = _rows(
        "paper_a_realistic", [("none", {}), ("prediction_error", {})], 0.2
    )
    for b_row, s_row in zip(batched, single, strict=True):
        _assert_same_row(b_row, s_row)
