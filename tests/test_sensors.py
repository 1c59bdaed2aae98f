"""Sensor hardware and what the controller makes of it.

The hardware (:mod:`mmnn.sensors`) samples, quantises, adds noise and
delays; it delivers into a :class:`~mmnn.signals.Channel`. Holding the
latest value and estimating the velocities the hardware does not send is
the controller's (:class:`~mmnn.controllers.ReadingProcessing`), so a test
of "a held reading" runs a sensor part through it. The velocity
estimator's phase lag is checked against its design formula; a stacked
part of three environments is three single parts, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from mmnn.controllers import (
    JointVelocityEstimator,
    LowPassDifferentiator,
    ReadingProcessing,
)
from mmnn.errors import InvalidParameter, ScenarioError
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.build import sensor_record
from mmnn.experiments.sweep import patched
from mmnn.filters import butterworth_delay
from mmnn.sensors import (
    VELOCITY_SOURCES,
    BaseImu,
    EndPointSensor,
    JointPath,
    SampledChannel,
    SensorSuite,
    latency_steps,
    period_steps,
)
from mmnn.signals import Channel, Measurement
from mmnn.stacking import stack_pieces

DT = 1e-3  # control period of the tests [s]


def end_point_channel(m: int, n_env: int = 1) -> Channel:
    """What an end-point sensor delivers into: x and xd."""
    return Channel((("x", m), ("xd", m)), n_env)


def joint_channel(n: int, n_env: int = 1) -> Channel:
    """What a joint path delivers into: q and v."""
    return Channel((("q", n), ("v", n)), n_env)


def row(values) -> np.ndarray:
    """One environment's (1, n) row of ``values``."""
    return np.asarray(values, dtype=float).reshape(1, -1)


class Receiver:
    """The mini's controller holding what one environment's hardware delivers.

    The controller's :class:`ReadingProcessing` for ``n_macro`` macro joints
    (where a joint path under test delivers), ``n_mini`` mini joints and
    ``task_dim`` task axes; :meth:`process` makes the measurement of control
    step ``k``.
    """

    def __init__(self, n_macro=1, n_mini=1, task_dim=1, dt=DT, **estimates):
        self.dt = dt
        self.processing = ReadingProcessing(n_macro, n_mini, task_dim, dt, **estimates)
        self.readings = self.processing.readings()
        self.measurement = self.processing.measurement()

    def process(self, k: int) -> Measurement:
        """Hold what arrived by control step ``k``; the measurement of that tick."""
        self.processing.process(k * self.dt, self.readings, self.measurement)
        return self.measurement


def joint_receiver(path: JointPath, cutoff: float = 200.0):
    """A path on the macro's joints and the controller's hold (and estimate) of it.

    Returns ``read(k, q, v) -> (q, v)`` held by the controller, (n,) each,
    and the velocity estimator of a ``"differenced"`` path (else None).
    """
    estimator = None
    if path.velocity == "differenced":
        estimator = JointVelocityEstimator(path.n, path.dt, path.period, cutoff)
    rx = Receiver(
        path.n, dt=path.dt, macro_velocity=path.velocity, macro_estimator=estimator
    )

    def read(k, q, v):
        path.measure(k, row(q), row(v), rx.readings.macro_joints)
        meas = rx.process(k)
        return meas.q_macro[0].copy(), meas.v_macro[0].copy()

    return read, estimator


def end_point_samples(sensor: EndPointSensor, x: np.ndarray, steps: int):
    """What the sensor delivers at every step of a still point ``x`` (m,)."""
    out = end_point_channel(sensor.task_dim)
    zero = np.zeros((1, sensor.task_dim))
    delivered = []
    for k in range(steps):
        sensor.measure(k, row(x), zero, out)
        delivered.append(out.x[0].copy())
    return np.array(delivered)


# -- the delivery rule ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("period", "latency"), [(1, 0), (1, 3), (4, 0), (4, 5), (8, 4), (3, 7)]
)
def test_sampled_channel_delivers_each_sample_latency_steps_after_it_is_taken(
    period, latency
):
    """The delivery rule of every data path, written once in SampledChannel.

    A sample is taken at every multiple of the period. The first arrives at
    once, stamped ``-latency * dt`` (the path ran before the run); then the
    sample taken at step s arrives at step s + latency, stamped s dt; at
    every other step nothing is delivered: the channel keeps its value and
    time, and is not marked fresh. After a reset the rule starts over.
    """
    path = SampledChannel(2, DT, period, latency)
    out = Channel((("taken", 1), ("minus", 1)))
    for start in range(2):  # a run, then the same after a reset
        path.reset()
        out.t[:] = 123.0
        for k in range(60):
            slot = path.sampling(k)
            assert (slot is None) == (k % period != 0)
            if slot is not None:
                slot[:] = [[k, -k]]  # the sample says when it was taken
            value, t = out.value.copy(), out.t.copy()
            out.fresh[:] = False  # the receiver read the last one
            arrived = path.deliver(k, out)
            taken = k - latency
            due = k == 0 or (taken > 0 and taken % period == 0)
            assert arrived == due, (start, k)
            assert bool(out.fresh[0]) == due
            if k == 0:
                assert out.t[0] == -latency * DT
                np.testing.assert_array_equal(out.value, [[0.0, 0.0]])
            elif due:
                assert out.t[0] == taken * DT
                np.testing.assert_array_equal(out.value, [[taken, -taken]])
            else:
                np.testing.assert_array_equal(out.value, value)
                np.testing.assert_array_equal(out.t, t)
    assert path.age == latency + 0.5 * (period - 1)


def test_sampled_channel_refuses_fractional_steps():
    """Period and latency are whole control steps (period >= 1, latency >= 0)."""
    with pytest.raises(InvalidParameter, match="latency"):
        SampledChannel(1, DT, 1, 1.5)
    with pytest.raises(InvalidParameter, match="latency"):
        SampledChannel(1, DT, 1, -1)
    with pytest.raises(InvalidParameter, match="period"):
        SampledChannel(1, DT, 0)


# -- the end-point sensor ------------------------------------------------------------


def test_end_point_noise_has_the_declared_std_and_zero_mean():
    """20000 readings of a still point: std within 3 % and mean within 4 sigma/sqrt(N).

    The sample std of N Gaussian draws has a relative standard error of
    1/sqrt(2N) = 0.5 %; 3 % is six of those.
    """
    sensor = EndPointSensor(2, noise_std=10e-6, seed=7, dt=DT)
    x = np.array([0.3, -0.2])
    readings = end_point_samples(sensor, x, 20000) - x
    np.testing.assert_allclose(readings.std(axis=0), 10e-6, rtol=0.03)
    assert np.all(np.abs(readings.mean(axis=0)) < 4 * 10e-6 / math.sqrt(20000))
    # independent axes
    assert abs(np.corrcoef(readings.T)[0, 1]) < 4 / math.sqrt(20000)


def test_end_point_noise_is_seeded_and_restarts_on_reset():
    """Same seed, same noise; another seed, other noise; reset replays it."""
    x = np.zeros(3)
    a = EndPointSensor(3, 1e-5, seed=1, dt=DT)
    b = EndPointSensor(3, 1e-5, seed=1, dt=DT)
    c = EndPointSensor(3, 1e-5, seed=2, dt=DT)
    first = end_point_samples(a, x, 50)
    np.testing.assert_array_equal(first, end_point_samples(b, x, 50))
    assert not np.allclose(first, end_point_samples(c, x, 50))
    a.reset()
    np.testing.assert_array_equal(first, end_point_samples(a, x, 50))


@pytest.mark.parametrize("latency", [0, 1, 2, 5])
def test_end_point_latency_is_exact_in_control_steps(latency):
    """A step of the true position at step 10 is held by the controller `latency` later.

    The measurement's time stamps say the same latency at every step (the
    first sample's too: it is stamped before the start).
    """
    sensor = EndPointSensor(1, latency=latency, dt=DT)
    rx = Receiver()
    out, late = [], []
    for k in range(30):
        x = row([1.0 if k >= 10 else 0.0])
        sensor.measure(k, x, np.zeros((1, 1)), rx.readings.end_point)
        meas = rx.process(k)
        out.append(float(meas.x[0, 0]))
        late.append(meas.latency_steps("end_point"))
    first = out.index(1.0)
    assert first == 10 + latency
    assert all(v == 0.0 for v in out[:first]) and all(v == 1.0 for v in out[first:])
    assert set(late) == {latency}


def test_end_point_sample_and_hold():
    """At 250 Hz in a 1 kHz loop the held reading changes only every 4th step."""
    sensor = EndPointSensor(1, latency=5, sample_period=4, dt=DT)
    rx = Receiver()
    out = []
    for k in range(40):
        sensor.measure(k, row([float(k)]), np.zeros((1, 1)), rx.readings.end_point)
        out.append(rx.process(k).x[0, 0])
    out = np.array(out)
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


# -- the controller's end-point velocity estimate ------------------------------------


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
    velocity = np.empty((1, 1))
    out = []
    for tk in t:
        est.update(np.array([[math.sin(w * tk)]]), velocity)
        out.append(velocity[0, 0])
    tt, y = t[n_settle:], np.array(out)[n_settle:]
    basis = np.stack([np.cos(w * tt), np.sin(w * tt)], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis, y / w, rcond=None)
    measured_lag = math.atan2(b, a)  # y = G w cos(wt - lag)
    tolerance = 0.02 if frequency >= 20 else 0.01
    assert measured_lag == pytest.approx(est.phase_lag(frequency), abs=tolerance)
    gain = math.hypot(a, b)
    wc = 2 * math.pi * cutoff
    damping = float(est.damping[0])
    design_gain = wc**2 / math.hypot(wc**2 - w**2, 2 * damping * wc * w)
    assert gain == pytest.approx(design_gain, rel=0.02)


def test_velocity_estimator_follows_a_ramp():
    """A ramp's slope is recovered once the filter settles (unit gain at DC).

    Sampled at the step instants, the held (staircase) input leaves a bias of
    about (w_c dt)^2 / 12 = 0.3 % at 30 Hz and 1 kHz; the tolerance is twice
    that.
    """
    est = LowPassDifferentiator(2, 30.0, 1e-3)
    v = np.empty((1, 2))
    for k in range(2000):
        est.update(np.array([[0.01 * k * 1e-3, -0.02 * k * 1e-3]]), v)
    wc_dt = 2 * math.pi * 30.0 * 1e-3
    np.testing.assert_allclose(v[0], [0.01, -0.02], rtol=2 * wc_dt**2 / 12)


# -- joint paths ---------------------------------------------------------------------


def test_joint_positions_are_quantised_to_the_counts_per_revolution():
    """Readings lie on the 2 pi / counts grid, within half a count of the truth."""
    counts = 2**12
    path = JointPath(100, 1e-3, counts_per_rev=counts)
    q = np.random.default_rng(3).uniform(-1, 1, 100)
    out = joint_channel(100)
    path.measure(0, row(q), np.ones((1, 100)), out)
    assert out.fresh[0]
    read, vel = out.q[0], out.v[0]
    quantum = 2 * math.pi / counts
    assert np.all(np.abs(read - q) <= 0.5 * quantum + 1e-15)
    np.testing.assert_allclose(read / quantum, np.round(read / quantum), atol=1e-9)
    np.testing.assert_array_equal(vel, np.ones(100))


@pytest.mark.parametrize(("period", "latency"), [(1, 0), (1, 2), (8, 4), (2, 1)])
def test_joint_readings_are_sampled_held_and_late(period, latency):
    """A position step at step 10 shows at the first sample after it, latency later."""
    read, _ = joint_receiver(JointPath(1, 1e-3, period=period, latency=latency))
    out = [read(k, [1.0 if k >= 10 else 0.0], [0.0])[0][0] for k in range(40)]
    first_sample = -(-10 // period) * period
    assert out.index(1.0) == first_sample + latency
    assert set(out[: first_sample + latency]) == {0.0}


@pytest.mark.parametrize("velocity", ["reported", "differenced"])
def test_joint_velocity_estimates_recover_a_ramp(velocity):
    """Differenced, low-passed quantised positions give a ramp's slope.

    2^20 counts/rev: a quantum of 6e-6 rad, differenced over 1 ms by the
    sender (reported) or over 8 ms at 125 Hz by the mini's controller
    (differenced), and averaged by the 200 Hz filter; the mean over 2 s is
    the slope to 1e-3.
    """
    dt, slope = 1e-3, 0.2
    period = 1 if velocity == "reported" else 8
    path = JointPath(
        1, dt, period=period, latency=2, counts_per_rev=2**20, velocity=velocity
    )
    read, _ = joint_receiver(path, cutoff=200.0)
    readings = [read(k, [slope * k * dt], [slope])[1][0] for k in range(3000)]
    assert np.mean(readings[1000:]) == pytest.approx(slope, rel=1e-3)


@pytest.mark.parametrize("velocity", ["reported", "differenced"])
def test_joint_velocity_lags_by_its_design_delay(velocity):
    """On a slow sine the held velocity lags the true one by its design delay.

    The 2nd-order Butterworth's low-frequency group delay sqrt(2)/w_a (w_a
    its pre-warped analog cut-off) plus half a differencing interval: a
    control step when the sender reports it, the path's period when the
    mini's controller differences the delivered positions (its
    JointVelocityEstimator's ``delay``), plus then the path's age (the
    positions are late and held). Measured as the phase of a 2 Hz sine's
    estimate over 4 s divided by w, to 0.05 ms (the formula neglects terms
    of order (w / w_c)^2 and the hold's harmonics).
    """
    dt, f = 1e-3, 2.0
    period = 1 if velocity == "reported" else 4
    path = JointPath(1, dt, period=period, velocity=velocity)
    read, estimator = joint_receiver(path, cutoff=200.0)
    t = np.arange(6000) * dt
    w = 2 * np.pi * f
    q, v = np.sin(w * t), w * np.cos(w * t)
    est = np.array([read(k, q[k : k + 1], v[k : k + 1])[1][0] for k in range(t.size)])
    part = slice(2000, 6000)
    phase = np.angle(np.sum(est[part] * np.exp(-1j * w * t[part])))  # cos -> 0 lag
    if velocity == "reported":
        expected = butterworth_delay(float(path.velocity_cutoff[0]), dt) + 0.5 * dt
    else:
        expected = estimator.delay + path.age
        assert estimator.delay == pytest.approx(
            butterworth_delay(200.0, dt) + 0.5 * period * dt, rel=1e-12
        )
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


# -- the base IMU --------------------------------------------------------------------


def still(rotation: np.ndarray):
    """The base motion of a still base turned by ``rotation`` (one environment)."""
    return lambda frame: (np.zeros((1, 3)), np.zeros((1, 3)), rotation[None])


def imu_channel() -> Channel:
    return Channel((("accel", 3), ("gyro", 3)))


def test_imu_at_rest_reads_gravity_upwards_with_its_bias():
    """Still base, no noise: the accelerometer reads -R^T g plus its bias.

    With the base turned by 90 deg about x, gravity (-z in the world) appears
    on the sensor's y axis. The gyroscope reads its bias.
    """
    rotation = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    imu = BaseImu(
        1e-3,
        "mini_base",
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
    out = imu_channel()
    for k in range(50):
        imu.measure(k, out, still(rotation))
    bias = imu._bias[0]
    np.testing.assert_allclose(
        out.accel[0], np.array([0.0, 9.81, 0.0]) + bias[:3], atol=1e-9
    )
    np.testing.assert_allclose(out.gyro[0], bias[3:], atol=1e-12)


def test_imu_noise_follows_its_density_through_the_anti_alias_filter():
    """Per-sample std = N sqrt(ENBW), ENBW of the 2nd-order Butterworth ~ 1.11 f_c.

    150 ug/sqrt(Hz) at 250 Hz: about 0.0245 m/s^2; over 20000 samples
    within 5 % (the samples are correlated by the filter: fewer independent
    ones than 20000).
    """
    density = 150e-6 * 9.80665
    imu = BaseImu(
        1e-3,
        "mini_base",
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
    out, motion = imu_channel(), still(np.eye(3))
    accel = []
    for k in range(20000):
        imu.measure(k, out, motion)
        accel.append(out.accel[0].copy())
    accel = np.array(accel)[1000:]
    fs, fc = 1000.0, 250.0
    sos = scipy.signal.butter(2, fc, fs=fs, output="sos")
    w, h = scipy.signal.sosfreqz(sos, worN=20000, fs=fs)
    enbw = np.trapezoid(np.abs(h) ** 2, w)  # [Hz], one-sided
    expected = density * math.sqrt(enbw)
    np.testing.assert_allclose(accel.std(axis=0), expected, rtol=0.05)
    assert enbw == pytest.approx(1.11 * fc, rel=0.1)


def test_imu_bias_walks_at_its_rate():
    """Bias increments over 1 s have the std walk * sqrt(1 s) (200 runs, 10 %)."""
    ends = []
    motion = still(np.eye(3))
    for seed in range(200):
        imu = BaseImu(
            1e-3,
            "mini_base",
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
        out = imu_channel()
        for k in range(1000):
            imu.measure(k, out, motion)
        ends.append(imu._bias[0, :3].copy())
    assert np.std(ends) == pytest.approx(1e-3, rel=0.1)


# -- the suite -----------------------------------------------------------------------


def test_an_ideal_suite_delivers_the_true_state_every_step_on_time():
    """A suite of exact parts: the controller holds exactly the true state.

    (There is no IdealSensor: an ideal suite is one of exact parts.) Its
    one-kernel delivery equals what its parts deliver one by one; through
    the controller's processing the measurement is the true state, every
    path fresh and on time: what Measurement.from_arrays makes of it. An
    end-point sensor that sends no velocity makes a suite that is not exact.
    """

    def parts():
        return (
            EndPointSensor(2, dt=DT, exact_velocity=True),
            JointPath(1, DT),
            JointPath(2, DT),
        )

    suite = SensorSuite(1, DT, *parts())
    assert suite.exact
    assert not SensorSuite(1, DT, EndPointSensor(2, dt=DT), *parts()[1:]).exact
    end_point, macro, mini = parts()
    by_parts = suite.readings()
    rx = Receiver(1, 2, 2)
    rng = np.random.default_rng(5)
    for k in range(5):
        q, v = rng.normal(size=(1, 3)), rng.normal(size=(1, 3))
        x, xd = rng.normal(size=(1, 2)), rng.normal(size=(1, 2))
        suite.measure(k, q, v, x, xd, rx.readings)
        macro.measure(k, q[:, :1], v[:, :1], by_parts.macro_joints)
        mini.measure(k, q[:, 1:], v[:, 1:], by_parts.mini_joints)
        end_point.measure(k, x, xd, by_parts.end_point)
        for path in ("macro_joints", "mini_joints", "end_point"):
            a, b = getattr(rx.readings, path), getattr(by_parts, path)
            np.testing.assert_array_equal(a.value, b.value)
            np.testing.assert_array_equal(a.t, b.t)
            np.testing.assert_array_equal(a.fresh, [True])
            np.testing.assert_array_equal(b.fresh, [True])
        by_parts.consumed()
        meas = rx.process(k)
        truth = Measurement.from_arrays(k * DT, q[0], v[0], x[0], xd[0], 1)
        for field in ("t", "q", "v", "q_macro", "v_macro", "q_mini", "v_mini"):
            np.testing.assert_array_equal(getattr(meas, field), getattr(truth, field))
        for field in ("x", "xd"):
            np.testing.assert_array_equal(getattr(meas, field), getattr(truth, field))
        for field in ("fresh", "sample_t", "arrival_t", "latency"):  # no IMU column
            np.testing.assert_array_equal(
                getattr(meas, field)[:, :3], getattr(truth, field)[:, :3]
            )


def test_realistic_scenario_builds_the_declared_sensors():
    """paper_a_realistic: every path as declared, and its record in the results.

    The hardware is the simulator's sensor suite; the velocity estimates
    (the end-point's low-pass differentiator, the differenced mini joints')
    are the controller's processing.
    """
    scenario = load_scenario("paper_a_realistic")
    experiment = build_experiment(scenario)
    sensor = experiment.simulator.sensor
    processing = experiment.controller.processing
    assert isinstance(sensor, SensorSuite) and not sensor.exact
    ep = sensor.end_point
    assert (float(ep.noise_std[0, 0]), ep.latency, ep.sample_period) == (10e-6, 2, 1)
    assert isinstance(processing.end_point_velocity, LowPassDifferentiator)
    assert float(processing.end_point_velocity.cutoff[0]) == 30.0
    assert ep.seed == [scenario.seed + scenario.sensor.end_point.seed_offset]
    macro, mini = sensor.macro_joints, sensor.mini_joints
    assert (macro.period, macro.latency, int(macro.counts_per_rev[0])) == (1, 1, 2**20)
    assert (macro.velocity, float(macro.velocity_cutoff[0])) == ("reported", 200.0)
    assert (mini.latency, int(mini.counts_per_rev[0]), mini.velocity) == (
        0,
        2**20,
        "differenced",
    )
    assert processing.macro_estimator is None
    assert isinstance(processing.mini_estimator, JointVelocityEstimator)
    assert float(processing.mini_estimator.cutoff[0]) == 200.0
    record = sensor.describe()
    assert record["macro_joints"] == {
        "rate_hz": 1000.0,
        "latency_s": 0.001,
        "counts_per_rev": 2**20,
        "velocity_source": "reported",
        "velocity_cutoff_hz": 200.0,
    }
    assert record["end_point"]["noise_m"] == 10e-6 and record["imu"] is None
    results = sensor_record(experiment)  # the hardware and the controller's estimates
    assert results["end_point"]["velocity"] == "low_pass_differentiator"
    assert results["end_point"]["velocity_cutoff_hz"] == 30.0
    assert results["mini_joints"]["velocity_cutoff_hz"] == 200.0
    stress = build_experiment(load_scenario("paper_b_stress")).simulator.sensor
    assert stress.end_point.sample_period == 4 and stress.end_point.latency == 5
    assert (stress.macro_joints.period, stress.macro_joints.latency) == (8, 4)


def test_paper_scenarios_state_ideal_sensors():
    """paper_a and paper_b are ideal by what they say, not by a default.

    An all-exact suite, and a controller that estimates nothing.
    """
    for name in ("paper_a", "paper_b"):
        experiment = build_experiment(load_scenario(name))
        sensor = experiment.simulator.sensor
        assert isinstance(sensor, SensorSuite) and sensor.exact
        processing = experiment.controller.processing
        assert processing.end_point_velocity is None
        assert processing.macro_estimator is None and processing.mini_estimator is None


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


# -- stacking: N environments in one piece -------------------------------------------


def assert_same_delivery(stacked: Channel, singles: list[Channel]) -> None:
    """Row e of the stacked channel is what the e-th single part delivered."""
    for e, single in enumerate(singles):
        np.testing.assert_array_equal(stacked.value[e], single.value[0])
        np.testing.assert_array_equal(stacked.t[e], single.t[0])
        np.testing.assert_array_equal(stacked.fresh[e], single.fresh[0])
    stacked.fresh[:] = False
    for single in singles:
        single.fresh[:] = False


@pytest.mark.parametrize("velocity", VELOCITY_SOURCES)
def test_three_stacked_joint_paths_are_three_single_ones_bit_for_bit(velocity):
    """A stacked N = 3 JointPath delivers what three single ones do, bit for bit.

    Each environment with its own encoder resolution and (reported) filter
    cut-off, sampled at 250 Hz and 3 ms late, on its own motion.
    """
    settings = [(2**12, 150.0), (2**16, 200.0), (2**20, 80.0)]

    def path(counts, cutoff):
        return JointPath(2, DT, 4, 3, counts, velocity, cutoff)

    stacked = stack_pieces([path(*s) for s in settings])
    singles = [path(*s) for s in settings]
    assert isinstance(stacked, JointPath) and stacked.n_env == 3
    out, outs = joint_channel(2, 3), [joint_channel(2) for _ in settings]
    w = np.array([[3.0, 5.0], [7.0, 2.0], [11.0, 13.0]])
    for k in range(200):
        q, v = np.sin(w * k * DT), w * np.cos(w * k * DT)
        stacked.measure(k, q, v, out)
        for e, single in enumerate(singles):
            single.measure(k, q[e : e + 1], v[e : e + 1], outs[e])
        assert_same_delivery(out, outs)


def test_three_stacked_end_point_sensors_are_three_single_ones_bit_for_bit():
    """A stacked N = 3 EndPointSensor delivers what three single ones do, bit for bit.

    Each with its own noise (one without any) and seed, 4 steps between
    samples and 5 steps late, across a noise block's refill.
    """
    settings = [(10e-6, 1), (0.0, 2), (3e-6, 3)]

    def sensor(std, seed):
        return EndPointSensor(2, std, latency=5, sample_period=4, seed=seed, dt=DT)

    stacked = stack_pieces([sensor(*s) for s in settings])
    singles = [sensor(*s) for s in settings]
    assert isinstance(stacked, EndPointSensor) and stacked.n_env == 3
    out, outs = end_point_channel(2, 3), [end_point_channel(2) for _ in settings]
    rng = np.random.default_rng(4)
    for k in range(5000):
        x, xd = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
        stacked.measure(k, x, xd, out)
        for e, single in enumerate(singles):
            single.measure(k, x[e : e + 1], xd[e : e + 1], outs[e])
        assert_same_delivery(out, outs)


def test_three_stacked_suites_and_processings_are_three_single_ones_bit_for_bit():
    """Hardware and the controller's estimates, stacked N = 3, equal three singles.

    A suite of non-ideal parts (differenced macro joints at 250 Hz, late;
    a noisy end-point) and the controller's processing of it (its
    JointVelocityEstimator and LowPassDifferentiator, each environment with
    its own cut-offs): the measurement of every environment, bit for bit.
    """
    cutoffs = [(50.0, 20.0), (100.0, 30.0), (150.0, 45.0)]

    def suite(e):
        return SensorSuite(
            1,
            DT,
            EndPointSensor(2, 5e-6, latency=2, seed=e, dt=DT),
            JointPath(1, DT, 4, 2, 2**16, "differenced"),
            JointPath(2, DT, 1, 0, 2**18, "reported", 100.0 + 50 * e),
        )

    def processing(joint_cutoff, end_point_cutoff):
        return ReadingProcessing(
            1,
            2,
            2,
            DT,
            "differenced",
            "reported",
            macro_estimator=JointVelocityEstimator(1, DT, 4, joint_cutoff),
            end_point_velocity=LowPassDifferentiator(2, end_point_cutoff, DT),
        )

    stacked = stack_pieces([suite(e) for e in range(3)])
    stacked_rx = stack_pieces([processing(*c) for c in cutoffs])
    assert isinstance(stacked, SensorSuite) and stacked.n_env == 3
    assert isinstance(stacked_rx, ReadingProcessing) and stacked_rx.n_env == 3
    singles = [suite(e) for e in range(3)]
    single_rx = [processing(*c) for c in cutoffs]
    readings, meas = stacked.readings(), stacked_rx.measurement()
    single_readings = [s.readings() for s in singles]
    single_meas = [p.measurement() for p in single_rx]
    w = np.array([[2.0, 3.0, 5.0], [4.0, 1.0, 6.0], [7.0, 8.0, 3.0]])
    for k in range(300):
        t = k * DT
        q, v = np.sin(w * t), w * np.cos(w * t)
        x, xd = q[:, 1:] + q[:, :1], v[:, 1:] + v[:, :1]
        stacked.measure(k, q, v, x, xd, readings)
        stacked_rx.process(t, readings, meas)
        for e in range(3):
            part = slice(e, e + 1)
            singles[e].measure(
                k, q[part], v[part], x[part], xd[part], single_readings[e]
            )
            single_rx[e].process(t, single_readings[e], single_meas[e])
            for field in ("t", "q", "v", "x", "xd", "fresh", "sample_t", "latency"):
                np.testing.assert_array_equal(
                    getattr(meas, field)[e], getattr(single_meas[e], field)[0]
                )


# -- the metrics ---------------------------------------------------------------------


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


def test_a_lost_joint_sample_does_not_double_the_differenced_velocity():
    """A sample lost on the way: the difference spans two intervals, not one.

    A 1 rad/s ramp delivered every 2 ms (500 Hz) with one sample lost after
    0.2 s: the estimate stays at 1 rad/s within the filter's settling
    (dividing by the nominal interval gave 2 rad/s for a period, and the
    200 Hz low-pass passed most of it).
    """
    dt, period, speed = 1e-3, 2, 1.0
    estimator = JointVelocityEstimator(1, dt, period, 200.0)
    out = np.zeros((1, 1))
    q, t_sample, estimates = np.zeros((1, 1)), np.zeros(1), []
    for k in range(400):
        fresh = k % period == 0 and k != 200
        if fresh:
            t_sample[0] = k * dt
            q[0, 0] = speed * t_sample[0]
        estimator.update(q, np.array([fresh]), t_sample, out)
        estimates.append(out[0, 0])
    after = np.array(estimates[150:])  # the filter settled on the ramp by then
    assert np.abs(after - speed).max() < 0.05 * speed
