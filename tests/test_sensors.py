"""Sensor models: noise, latency, hold, velocity estimate, encoders, suite.

The velocity estimator's phase lag is checked against its design formula.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mmnn.errors import InvalidParameter, ScenarioError
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.build import build_sensor
from mmnn.sensors import (
    EndPointSensor,
    IdealSensor,
    JointEncoders,
    LowPassDifferentiator,
    SensorSuite,
)


def test_end_point_noise_has_the_declared_std_and_zero_mean():
    """20000 readings of a still point: std within 3 % and mean within 4 sigma/sqrt(N).

    The sample std of N Gaussian draws has a relative standard error of
    1/sqrt(2N) = 0.5 %; 3 % is six of those.
    """
    sensor = EndPointSensor(2, noise_std=10e-6, seed=7)
    x = np.array([0.3, -0.2])
    readings = np.array([sensor.read(k, x) for k in range(20000)]) - x
    np.testing.assert_allclose(readings.std(axis=0), 10e-6, rtol=0.03)
    assert np.all(np.abs(readings.mean(axis=0)) < 4 * 10e-6 / math.sqrt(20000))
    # independent axes
    assert abs(np.corrcoef(readings.T)[0, 1]) < 4 / math.sqrt(20000)


def test_end_point_noise_is_seeded_and_restarts_on_reset():
    """Same seed, same noise; another seed, other noise; reset replays it."""
    x = np.zeros(3)
    a = EndPointSensor(3, 1e-5, seed=1)
    b = EndPointSensor(3, 1e-5, seed=1)
    c = EndPointSensor(3, 1e-5, seed=2)
    first = [a.read(k, x).copy() for k in range(50)]
    np.testing.assert_array_equal(first, [b.read(k, x) for k in range(50)])
    assert not np.allclose(first, [c.read(k, x) for k in range(50)])
    a.reset()
    np.testing.assert_array_equal(first, [a.read(k, x) for k in range(50)])


@pytest.mark.parametrize("latency", [0, 1, 2, 5])
def test_end_point_latency_is_exact_in_control_steps(latency):
    """A step of the true position at step 10 is reported `latency` steps later."""
    sensor = EndPointSensor(1, latency=latency)
    out = [
        float(sensor.read(k, np.array([1.0 if k >= 10 else 0.0]))[0]) for k in range(30)
    ]
    first = out.index(1.0)
    assert first == 10 + latency
    assert all(v == 0.0 for v in out[:first]) and all(v == 1.0 for v in out[first:])


def test_end_point_sample_and_hold():
    """At 250 Hz in a 1 kHz loop the reading changes only every 4th step and holds."""
    sensor = EndPointSensor(1, latency=5, sample_period=4)
    out = np.array([sensor.read(k, np.array([float(k)]))[0] for k in range(40)])
    # value k is sampled at k = 0, 4, 8, ... and delivered 5 steps later
    for k in range(9, 40):
        newest = max(s for s in range(0, 40, 4) if s + 5 <= k)
        assert out[k] == newest
    changes = np.nonzero(np.diff(out))[0] + 1
    assert np.all((changes - 5) % 4 == 0)


def test_end_point_rejects_fractional_latency():
    """Latency and sample period are whole control steps."""
    with pytest.raises(InvalidParameter, match="latency"):
        EndPointSensor(2, latency=1.5)
    with pytest.raises(InvalidParameter, match="sample_period"):
        EndPointSensor(2, sample_period=0)


@pytest.mark.parametrize("frequency", [1.0, 5.0, 20.0])
def test_velocity_estimator_phase_lag_matches_its_design(frequency):
    """Measured lag behind the true derivative of a sinusoid vs the design formula.

    The estimator runs at 1 kHz on sin(wt); after 0.5 s of settling, a
    least-squares fit of a cos + b sin over whole periods gives the lag and
    gain. The design (continuous filter plus the zero-order hold's half
    step) is exact up to the bilinear-free, exact discretisation's second
    order effects, O((w dt)^2) ~ 0.016 rad at 20 Hz; the tolerance is 0.01
    rad (0.6 deg) below 20 Hz and 0.02 rad at 20 Hz.
    """
    dt, cutoff = 1e-3, 30.0
    est = LowPassDifferentiator(1, cutoff, dt)
    w = 2 * math.pi * frequency
    periods = max(5, int(frequency * 2))
    n_settle = 500
    n = n_settle + round(periods / frequency / dt)
    t = np.arange(n) * dt
    out = np.array([est.update(np.array([math.sin(w * tk)]))[0] for tk in t])
    tt, y = t[n_settle:], out[n_settle:]
    basis = np.stack([np.cos(w * tt), np.sin(w * tt)], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis, y / w, rcond=None)
    measured_lag = math.atan2(b, a)  # y = G w cos(wt - lag)
    tolerance = 0.02 if frequency >= 20 else 0.01
    assert measured_lag == pytest.approx(est.phase_lag(frequency), abs=tolerance)
    gain = math.hypot(a, b)
    wc = 2 * math.pi * cutoff
    design_gain = wc**2 / math.hypot(wc**2 - w**2, 2 * est.damping * wc * w)
    assert gain == pytest.approx(design_gain, rel=0.02)


def test_velocity_estimator_follows_a_ramp():
    """A ramp's slope is recovered once the filter settles (unit gain at DC).

    Sampled at the step instants, the held (staircase) input leaves a bias of
    about (w_c dt)^2 / 12 = 0.3 % at 30 Hz and 1 kHz; the tolerance is twice
    that.
    """
    est = LowPassDifferentiator(2, 30.0, 1e-3)
    for k in range(2000):
        v = est.update(np.array([0.01 * k * 1e-3, -0.02 * k * 1e-3]))
    wc_dt = 2 * math.pi * 30.0 * 1e-3
    np.testing.assert_allclose(v, [0.01, -0.02], rtol=2 * wc_dt**2 / 12)


def test_encoders_quantise_within_half_a_count():
    """Quantised readings are within resolution/2 and on the grid."""
    enc = JointEncoders(resolution=1e-4)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, 100)
    read, vel = enc.read(q, np.ones(100))
    assert np.all(np.abs(read - q) <= 0.5e-4 + 1e-15)
    np.testing.assert_allclose(read / 1e-4, np.round(read / 1e-4), atol=1e-6)
    np.testing.assert_array_equal(vel, np.ones(100))


def test_encoder_velocity_from_differences_converges_on_a_ramp():
    """Differenced, low-passed quantised positions give the ramp's slope on average."""
    dt = 1e-3
    enc = JointEncoders(resolution=1e-5, velocity_cutoff=50.0, dt=dt)
    readings = [
        enc.read(np.array([0.2 * k * dt]), np.array([0.2]))[1][0] for k in range(3000)
    ]
    # quantisation noise of 1e-5/dt = 0.01 rad/s, averaged by the 50 Hz filter
    assert np.mean(readings[1000:]) == pytest.approx(0.2, rel=1e-3)


def test_ideal_suite_equals_the_ideal_sensor():
    """A suite of exact parts reports exactly what the ideal sensor reports."""
    suite = SensorSuite(1, 1e-3, EndPointSensor(2))
    assert suite.exact
    q, v = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0])
    x, xd = np.array([1.0, 0.5]), np.array([0.1, 0.2])
    a = suite.measure(0.0, q, v, x, xd)
    b = IdealSensor(1).measure(0.0, q, v, x, xd)
    for field in ("q", "v", "q_macro", "v_macro", "q_mini", "v_mini", "x", "xd"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_realistic_scenario_builds_the_declared_sensor():
    """paper_a_realistic: 10 um, 2 steps of latency, every step, differentiator."""
    scenario = load_scenario("paper_a_realistic")
    experiment = build_experiment(scenario)
    sensor = experiment.simulator.sensor
    assert isinstance(sensor, SensorSuite) and not sensor.exact
    assert sensor.end_point.noise_std == 10e-6
    assert sensor.end_point.latency == 2
    assert sensor.end_point.sample_period == 1
    assert isinstance(sensor.velocity_estimator, LowPassDifferentiator)
    assert sensor.end_point.seed == scenario.seed + scenario.sensor.seed_offset
    stress = build_experiment(load_scenario("paper_b_stress")).simulator.sensor
    assert stress.end_point.sample_period == 4 and stress.end_point.latency == 5


def test_sample_rate_must_divide_the_control_rate():
    """300 Hz at a 1 kHz loop is refused with a message naming the rates."""
    scenario = load_scenario("paper_a_realistic")
    bad = dataclasses.replace(
        scenario, sensor=dataclasses.replace(scenario.sensor, sample_rate=300.0)
    )
    with pytest.raises(ScenarioError, match="300"):
        build_sensor(bad, build_experiment(scenario).model)


def test_exact_velocity_needs_an_ideal_end_point_sensor():
    """Noise with velocity = 'exact' would hand the controller the truth: refused."""
    scenario = load_scenario("paper_a_realistic")
    bad = dataclasses.replace(
        scenario, sensor=dataclasses.replace(scenario.sensor, velocity="exact")
    )
    with pytest.raises(ScenarioError, match="exact"):
        build_sensor(bad, build_experiment(scenario).model)


def test_true_error_is_reported_not_the_measured_one():
    """Under noise the metrics use the true end-point: log.x differs from log.x_meas."""
    scenario = dataclasses.replace(
        load_scenario("paper_a_realistic"), duration=0.5, metrics_window=(0.0, 0.5)
    )
    log = build_experiment(scenario).run()
    assert np.std(log.x_meas - log.x) == pytest.approx(10e-6, rel=0.2)
    np.testing.assert_allclose(log.error, log.x_ref - log.x)
