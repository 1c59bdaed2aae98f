"""The batched loop's hardware-faithful parts against their single-run forms.

Sensors and mmnn's default decoupler, environment by environment: every
reading and every correction a batch computes must be the one the run's own
objects compute, bit for bit (quantised encoders turn a rounding difference
into a count, so nothing less is a meaningful equality).
"""

from __future__ import annotations

import numpy as np
import pytest

from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.sweep import patched
from mmnn.sensors.batch import BatchedSensors, sensor_signature
from mmnn.simulation.batch import BatchedLoop, batch_groups
from mmnn.studies.plan import RunSpec
from mmnn.studies.run import run_batch, run_row

SENSOR_VARIATIONS = [
    {"seed": 3},
    {"seed": 4, "sensor.end_point.noise_m": 30e-6},
    {"seed": 5, "sensor.macro_joints.counts_per_rev": 4096},
    {"seed": 6, "sensor.mini_joints.velocity_cutoff_hz": 80.0},
]


def _experiments(name, variations, duration=0.5):
    base = load_scenario(name)
    changes = {"duration": duration, "metrics_window": (duration / 2, duration)}
    return [build_experiment(patched(base, {**changes, **v})) for v in variations]


def _true_states(experiment, steps, rng):
    """A wandering true state sequence: (q, v, x, xd) per step."""
    nv = experiment.plant.nv
    m = experiment.plant.task_dim
    q = experiment.q0 + np.cumsum(rng.normal(0.0, 1e-3, (steps, nv)), axis=0)
    v = rng.normal(0.0, 0.1, (steps, nv))
    x = np.cumsum(rng.normal(0.0, 1e-5, (steps, m)), axis=0)
    xd = rng.normal(0.0, 1e-3, (steps, m))
    return q, v, x, xd


@pytest.mark.parametrize(
    ("name", "variations"),
    [
        ("paper_a_realistic", SENSOR_VARIATIONS),
        ("paper_a_stress", SENSOR_VARIATIONS),
        ("ur5_rtde", SENSOR_VARIATIONS),
        # exact joints: quantising one of them would change the batch's timing
        ("paper_a_ideal_joints", SENSOR_VARIATIONS[:2] + SENSOR_VARIATIONS[3:]),
    ],
)
def test_batched_sensors_read_what_each_suite_reads(name, variations):
    """Every reading of every environment = its own suite's, bit for bit."""
    experiments = _experiments(name, variations)
    suites = [e.simulator.sensor for e in experiments]
    assert len({sensor_signature(s) for s in suites}) == 1
    nm = experiments[0].plant.n_macro
    batch = BatchedSensors(suites, nm)
    rng = np.random.default_rng(0)
    steps = 400
    states = [_true_states(experiments[0], steps, rng) for _ in suites]
    singles = [e.simulator.sensor for e in _experiments(name, variations)]
    for s in singles:
        s.reset()
    dt = experiments[0].simulator.dt
    moved = 0.0
    for k in range(steps):
        true = [np.stack([s[i][k] for s in states]) for i in range(4)]
        q, v, x, xd = batch.measure(k, *true)
        for e, suite in enumerate(singles):
            meas = suite.measure(k * dt, *(t[e] for t in true))
            np.testing.assert_array_equal(q[e], meas.q)
            np.testing.assert_array_equal(v[e], meas.v)
            np.testing.assert_array_equal(x[e], meas.x)
            np.testing.assert_array_equal(xd[e], meas.xd)
        moved = max(moved, float(np.abs(x - true[2]).max()))
    assert moved > 1e-6  # the end-point readings are not the true state


REALISTIC_VARIATIONS = [
    {"disturbance.0.frequency": 0.8},
    {"disturbance.0.frequency": 1.3, "decoupler.type": "none"},
    {"seed": 7, "decoupler.prediction_error.memory": 2.0},
    {"decoupler.type": "rbf", "sensor.end_point.noise_m": 20e-6},
    {"mini_controller.kp": 300.0, "mini_controller.kd": 34.64},
]


@pytest.mark.parametrize(
    ("name", "variations", "duration"),
    [
        ("paper_a_realistic", REALISTIC_VARIATIONS, 0.6),
        ("paper_a_stress", [{}, {"decoupler.type": "none"}, {"seed": 9}], 0.5),
        ("paper_b_realistic", [{}, {"seed": 11}], 0.4),
        # the default decoupler on the paper's ideal sensors, beside the paper's
        ("paper_a", [{"decoupler.type": "prediction_error"}, {}], 0.4),
        # a 6-DOF macro with gravity; its joints at 500 Hz (held, 2 ms late)
        ("ur5_rtde", [{}, {"decoupler.type": "none"}, {"seed": 5}], 0.3),
    ],
)
def test_realistic_environments_follow_their_single_runs(name, variations, duration):
    """Sensors, the default decoupler and the paper's: rows = the Simulator's."""
    experiments = _experiments(name, variations, duration)
    assert batch_groups(experiments) == [list(range(len(experiments)))]
    outcomes = BatchedLoop(experiments).run()
    for v, outcome in zip(variations, outcomes, strict=True):
        log = _experiments(name, [v], duration)[0].run()
        rows = np.flatnonzero(log.window(duration / 2, duration))
        assert outcome.diverged is None
        np.testing.assert_array_equal(outcome.rows, rows)
        for column in ("q", "v", "a", "x", "tau", "correction"):
            expected = getattr(log, column)[rows]
            np.testing.assert_array_equal(getattr(outcome, column), expected, column)
        weights = np.linalg.norm(log.weights_norm, axis=1).max()
        assert outcome.weights_norm_max == pytest.approx(weights, rel=1e-14)
        assert np.ptp(outcome.q[:, 0]) > 1e-5  # the macro moved


def test_realistic_environments_that_stop_leave_the_others_unchanged():
    """Divergences mid-run: same time and reason; the rest keep their numbers.

    The runs that stop sit between runs that go on, so that every part's
    state (delivery queues, filters, delay lines, least squares, prior
    groups) is cut down correctly when they leave.
    """
    base = patched(
        load_scenario("paper_a_realistic"),
        {"duration": 0.4, "metrics_window": (0.2, 0.4)},
    )
    kinds = [
        ("prediction_error", {}),
        ("prediction_error", {"error_bound": 3e-6}),  # past the bound in a few ms
        ("none", {"disturbance.0.frequency": 0.7}),
        ("prediction_error", {"initial.q": [0.0, 0.6, 0.0]}),  # singular at once
        ("rbf", {"error_bound": 1e-5}),
        ("prediction_error", {"disturbance.0.frequency": 1.4}),
    ]
    runs = [
        RunSpec(f"p{i}-s0-{kind}", i, 0, kind, values)
        for i, (kind, values) in enumerate(kinds)
    ]
    batched = run_batch(base, runs)
    single = [run_row(base, run) for run in runs]
    assert [row["diverged"] for row in single] == [
        False,
        True,
        False,
        True,
        True,
        False,
    ]
    assert single[1]["diverged_t_s"] != single[4]["diverged_t_s"]
    for b, s in zip(batched, single, strict=True):
        assert b.keys() == s.keys()
        for key, value in s.items():
            if key in ("wall_time_s", "reduction_factor"):
                continue
            if key == "weights_norm_max":
                assert b[key] == pytest.approx(value, rel=1e-14), key
            else:
                assert b[key] == value, key
    assert "exceeds the bound" in batched[1]["diverged_reason"]
    assert "singular" in batched[3]["diverged_reason"]
