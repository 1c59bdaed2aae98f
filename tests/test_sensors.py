"""Sensor models: noise, latency, hold, velocity estimate, encoders, suite.

The velocity estimator's phase lag is checked against its design formula.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mmnn.errors import InvalidParameter, ScenarioError
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.sweep import patched
from mmnn.sensors import (
    BaseImu,
    EndPointSensor,
    IdealSensor,
    JointReadings,
    LowPassDifferentiator,
    SensorSuite,
    latency_steps,
    period_steps,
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
    with pytest.raises(InvalidParameter, match="period"):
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


def test_joint_positions_are_quantised_to_the_counts_per_revolution():
    """Readings lie on the 2 pi / counts grid, within half a count of the truth."""
    counts = 2**12
    path = JointReadings(100, 1e-3, counts_per_rev=counts)
    q = np.random.default_rng(3).uniform(-1, 1, 100)
    read, vel = path.read(0, q, np.ones(100))
    quantum = 2 * math.pi / counts
    assert np.all(np.abs(read - q) <= 0.5 * quantum + 1e-15)
    np.testing.assert_allclose(read / quantum, np.round(read / quantum), atol=1e-9)
    np.testing.assert_array_equal(vel, np.ones(100))


@pytest.mark.parametrize(("period", "latency"), [(1, 0), (1, 2), (8, 4), (2, 1)])
def test_joint_readings_are_sampled_held_and_late(period, latency):
    """A position step at step 10 shows at the first sample after it, latency later."""
    path = JointReadings(1, 1e-3, period=period, latency=latency)
    out = [
        path.read(k, np.array([1.0 if k >= 10 else 0.0]), np.zeros(1))[0][0]
        for k in range(40)
    ]
    first_sample = -(-10 // period) * period
    assert out.index(1.0) == first_sample + latency
    assert set(out[: first_sample + latency]) == {0.0}


@pytest.mark.parametrize("velocity", ["reported", "differenced"])
def test_joint_velocity_estimates_recover_a_ramp(velocity):
    """Differenced, low-passed quantised positions give a ramp's slope.

    2^20 counts/rev: a quantum of 6e-6 rad, differenced over 1 ms (or 8 ms
    at 125 Hz) and averaged by the 200 Hz filter; the mean over 2 s is the
    slope to 1e-3.
    """
    dt, slope = 1e-3, 0.2
    period = 1 if velocity == "reported" else 8
    path = JointReadings(
        1, dt, period=period, latency=2, counts_per_rev=2**20, velocity=velocity
    )
    readings = [
        path.read(k, np.array([slope * k * dt]), np.array([slope]))[1][0]
        for k in range(3000)
    ]
    assert np.mean(readings[1000:]) == pytest.approx(slope, rel=1e-3)


@pytest.mark.parametrize("velocity", ["reported", "differenced"])
def test_joint_velocity_lags_by_its_design_delay(velocity):
    """On a slow sine the estimate lags the true velocity by ``velocity_delay``.

    The 2nd-order Butterworth's low-frequency group delay sqrt(2)/w_a (w_a
    its pre-warped analog cut-off) plus
    half a differencing interval (a control step when reported, the path's
    period when differenced), plus the path's age when differenced (the
    positions are late and held). Measured as the phase of a 2 Hz sine's
    estimate over 4 s divided by w, to 0.05 ms (the formula neglects terms
    of order (w / w_c)^2 and the hold's harmonics).
    """
    dt, f = 1e-3, 2.0
    period = 1 if velocity == "reported" else 4
    path = JointReadings(1, dt, period=period, velocity=velocity)
    t = np.arange(6000) * dt
    w = 2 * np.pi * f
    q, v = np.sin(w * t), w * np.cos(w * t)
    est = np.array(
        [path.read(k, q[k : k + 1], v[k : k + 1])[1][0] for k in range(t.size)]
    )
    part = slice(2000, 6000)
    phase = np.angle(np.sum(est[part] * np.exp(-1j * w * t[part])))  # cos -> 0 lag
    expected = path.velocity_delay + (path.age if velocity == "differenced" else 0.0)
    assert -phase / w == pytest.approx(expected, abs=0.05e-3)


def test_rates_and_latencies_must_fit_the_control_step():
    """300 Hz at 1 kHz, a 1.5 ms latency: refused, naming the setting."""
    assert period_steps(125.0, 1e-3, "rate") == 8
    assert latency_steps(0.004, 1e-3, "latency") == 4
    with pytest.raises(InvalidParameter, match="rate_hz"):
        period_steps(300.0, 1e-3, "rate_hz")
    with pytest.raises(InvalidParameter, match="rate_hz"):
        period_steps(2000.0, 1e-3, "rate_hz")
    with pytest.raises(InvalidParameter, match="latency_s"):
        latency_steps(0.0015, 1e-3, "latency_s")


def test_imu_at_rest_reads_gravity_upwards_with_its_bias():
    """Still base, no noise: the accelerometer reads -R^T g plus its bias.

    With the base turned by 90 deg about x, gravity (-z in the world) appears
    on the sensor's y axis. The gyroscope reads its bias.
    """
    rotation = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    imu = BaseImu(
        1e-3,
        lambda: (np.zeros(3), np.zeros(3), rotation),
        np.array([0, 0, -9.81]),
        0.0,
        0.0,
        accel_bias_std=0.01,
        accel_bias_walk=0.0,
        gyro_bias_std=0.001,
        gyro_bias_walk=0.0,
        bandwidth=250.0,
        latency=1,
        seed=3,
    )
    reading = [imu.read(k) for k in range(50)][-1]
    bias = imu._bias
    np.testing.assert_allclose(
        reading.accel, np.array([0.0, 9.81, 0.0]) + bias[:3], atol=1e-9
    )
    np.testing.assert_allclose(reading.gyro, bias[3:], atol=1e-12)


def test_imu_noise_follows_its_density_through_the_anti_alias_filter():
    """Per-sample std = N sqrt(ENBW), ENBW of the 2nd-order Butterworth ~ 1.11 f_c.

    150 ug/sqrt(Hz) at 250 Hz: about 0.0245 m/s^2; over 20000 samples
    within 5 % (the samples are correlated by the filter: fewer independent
    ones than 20000).
    """
    density = 150e-6 * 9.80665
    imu = BaseImu(
        1e-3,
        lambda: (np.zeros(3), np.zeros(3), np.eye(3)),
        np.zeros(3),
        density,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        bandwidth=250.0,
        latency=1,
        seed=11,
    )
    accel = np.array([imu.read(k).accel for k in range(20000)])[1000:]
    fs, fc = 1000.0, 250.0
    import scipy.signal

    sos = scipy.signal.butter(2, fc, fs=fs, output="sos")
    w, h = scipy.signal.sosfreqz(sos, worN=20000, fs=fs)
    enbw = np.trapezoid(np.abs(h) ** 2, w)  # [Hz], one-sided
    expected = density * math.sqrt(enbw)
    np.testing.assert_allclose(accel.std(axis=0), expected, rtol=0.05)
    assert enbw == pytest.approx(1.11 * fc, rel=0.1)


def test_imu_bias_walks_at_its_rate():
    """Bias increments over 1 s have the std walk * sqrt(1 s) (200 runs, 10 %)."""
    ends = []
    for seed in range(200):
        imu = BaseImu(
            1e-3,
            lambda: (np.zeros(3), np.zeros(3), np.eye(3)),
            np.zeros(3),
            0.0,
            0.0,
            0.0,
            1e-3,
            0.0,
            0.0,
            bandwidth=250.0,
            latency=1,
            seed=seed,
        )
        for k in range(1000):
            imu.read(k)
        ends.append(imu._bias[:3])
    assert np.std(ends) == pytest.approx(1e-3, rel=0.1)


def test_ideal_suite_equals_the_ideal_sensor():
    """A suite of exact parts reports exactly what the ideal sensor reports."""
    suite = SensorSuite(
        1, 1e-3, EndPointSensor(2), JointReadings(1, 1e-3), JointReadings(2, 1e-3)
    )
    assert suite.exact
    q, v = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0])
    x, xd = np.array([1.0, 0.5]), np.array([0.1, 0.2])
    a = suite.measure(0.0, q, v, x, xd)
    b = IdealSensor(1).measure(0.0, q, v, x, xd)
    for field in ("q", "v", "q_macro", "v_macro", "q_mini", "v_mini", "x", "xd"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_realistic_scenario_builds_the_declared_sensors():
    """paper_a_realistic: every path as declared, and its record in the results."""
    scenario = load_scenario("paper_a_realistic")
    sensor = build_experiment(scenario).simulator.sensor
    assert isinstance(sensor, SensorSuite) and not sensor.exact
    ep = sensor.end_point
    assert (ep.noise_std, ep.latency, ep.sample_period) == (10e-6, 2, 1)
    assert isinstance(sensor.velocity_estimator, LowPassDifferentiator)
    assert ep.seed == scenario.seed + scenario.sensor.end_point.seed_offset
    macro, mini = sensor.macro_joints, sensor.mini_joints
    assert (macro.period, macro.latency, macro.counts_per_rev) == (1, 1, 2**20)
    assert (macro.velocity, macro.velocity_cutoff) == ("reported", 200.0)
    assert (mini.latency, mini.counts_per_rev, mini.velocity) == (
        0,
        2**20,
        "differenced",
    )
    record = sensor.describe()
    assert record["macro_joints"] == {
        "rate_hz": 1000.0,
        "latency_s": 0.001,
        "counts_per_rev": 2**20,
        "velocity_source": "reported",
        "velocity_cutoff_hz": 200.0,
    }
    assert record["end_point"]["noise_m"] == 10e-6 and record["imu"] is None
    stress = build_experiment(load_scenario("paper_b_stress")).simulator.sensor
    assert stress.end_point.sample_period == 4 and stress.end_point.latency == 5
    assert (stress.macro_joints.period, stress.macro_joints.latency) == (8, 4)


def test_paper_scenarios_state_ideal_sensors():
    """paper_a and paper_b are ideal by what they say, not by a default."""
    for name in ("paper_a", "paper_b"):
        assert isinstance(
            build_experiment(load_scenario(name)).simulator.sensor, IdealSensor
        )


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"sensor.end_point.rate_hz": 300.0}, "rate_hz"),
        ({"sensor.macro_joints.rate_hz": 3000.0}, "rate_hz"),
        ({"sensor.macro_joints.latency_s": 0.0015}, "latency_s"),
        ({"sensor.end_point.latency_s": 30.0}, "outlasts the run"),
        ({"sensor.mini_joints.velocity_cutoff_hz": 600.0}, "Nyquist"),
        ({"sensor.end_point.velocity": "exact"}, "exact"),
    ],
)
def test_unrepresentable_sensor_settings_are_refused_before_the_run(change, key):
    """Rates, latencies and cut-offs the loop cannot run: an MmnnError naming them."""
    scenario = patched(load_scenario("paper_a_realistic"), change)
    with pytest.raises((InvalidParameter, ScenarioError), match=key):
        build_experiment(scenario)


def test_a_former_flat_sensor_key_names_its_new_place(tmp_path):
    """latency_steps moved to [sensor.end_point] latency_s: the error says so."""
    path = tmp_path / "old.toml"
    path.write_text(
        'name = "old"\n[initial]\nq = [0.0, 0.6, -1.2]\n[sensor]\nlatency_steps = 2\n'
    )
    with pytest.raises(ScenarioError, match=r"latency_s \(in seconds\)"):
        load_scenario(path)


def test_true_error_is_reported_not_the_measured_one(model):
    """The metrics measure the true end-point, not what the noisy sensor saw.

    On the realistic A (10 um end-point noise, 2 ms late) the RMS error of
    metrics.json equals the one recomputed from the true joint positions by
    forward kinematics (outside the log's own error column), and differs
    by more than 20 % from the error the mini measured.
    """
    from mmnn.experiments.runner import run_scenario

    scenario = load_scenario("paper_a_realistic").with_duration(0.5)
    result = run_scenario(scenario.replace(metrics_window=(0.25, 0.5)), baseline=False)
    log, metrics = result.log, result.metrics
    mask = log.window(0.25, 0.5)
    true_x = np.array([model.task_position(q) for q in log.q[mask]])

    def rms(error):
        return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))

    true_rms = rms(log.x_ref[mask] - true_x)
    measured_rms = rms(log.x_ref[mask] - log.x_meas[mask])
    assert metrics.rms_error_m == pytest.approx(true_rms, rel=1e-12)
    assert abs(measured_rms - true_rms) > 0.2 * true_rms
