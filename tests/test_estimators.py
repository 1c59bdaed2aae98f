"""The alternatives to the network (:mod:`mmnn.estimators`), against closed forms.

Each estimator is run on the system it is designed for: the sampled double
integrator ``x'' = u + d`` with the command held over each step (the task
dynamics the mini's computed torque leaves), with a known disturbance. It
reads the end-point through real readings (an exact sensor, ``latency``
steps late) held by the controller's processing: how late they are, the
estimators read from the measurement's time stamps. A stacked estimator of
three environments is three single ones, bit for bit.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mmnn.controllers import ReadingProcessing
from mmnn.decouplers import DECOUPLERS, build_decoupler
from mmnn.errors import ConfigurationError, InvalidParameter, ScenarioError
from mmnn.estimators import (
    AccelerationPredictor,
    DisturbanceObserver,
    DisturbanceObserverDecoupler,
    ExtendedStateObserver,
    ModelFeedforward,
    TimeDelayEstimator,
    observer_matrices,
)
from mmnn.estimators._signals import EndPointSignals
from mmnn.interfaces import TaskErrors
from mmnn.sensors import EndPointSensor, JointPath
from mmnn.signals import Measurement
from mmnn.stacking import stack_pieces

KP, KD = 400.0, 40.0  # stabilising task gains of the test loop [1/s^2], [1/s]


def task(a_des: np.ndarray) -> TaskErrors:
    """The law's task errors with the desired acceleration ``a_des`` (N, m)."""
    zero = np.zeros_like(a_des)
    return TaskErrors(0.0, zero, zero, zero, zero, zero, zero, a_des)


def source(kind: str):
    """Reads the measurement's end-point (what both sources give when exact).

    As late as the source's data path: the end-point sensor's, or the macro
    joints' for ``"joints"``.
    """
    path = "end_point" if kind == "end_point" else "macro_joints"
    return SimpleNamespace(
        source=kind,
        path=path,
        read=lambda meas: (meas.x, meas.xd),
        latency=lambda meas, dt: meas.latency_steps(path),
    )


def end_point_source():
    """The real end-point source (the sensor's readings; needs no model)."""
    return EndPointSignals("end_point", None)


def loop(decoupler, disturbance, steps, dt, latency=0):
    """Run x'' = u + d (ZOH) with u = a_des + NN, a_des = -kp x - kd v (exact).

    Every environment of the decoupler runs its own double integrator; the
    decoupler reads the position and velocity through an exact end-point
    sensor (and a macro joint path) ``latency`` steps late, held by the
    controller's processing. ``disturbance(t)`` is (m,) or (N, m).

    Returns the disturbance and its cancelled part per step, (steps, N, m).
    """
    n, m = decoupler.n_env, decoupler.task_dim
    sensor = stack_pieces(
        [
            EndPointSensor(m, latency=latency, dt=dt, exact_velocity=True)
            for _ in range(n)
        ]
    )
    joints = stack_pieces([JointPath(1, dt, latency=latency) for _ in range(n)])
    processing = stack_pieces([ReadingProcessing(1, 1, m, dt) for _ in range(n)])
    readings, meas = processing.readings(), processing.measurement()
    x, v, still = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, 1))
    d_seq, nn_seq = [], []
    for k in range(steps):
        d = np.broadcast_to(disturbance(k * dt), (n, m))
        sensor.measure(k, x, v, readings.end_point)
        joints.measure(k, still, still, readings.macro_joints)
        processing.process(k * dt, readings, meas)
        assert meas.latency_steps("end_point") == latency
        assert meas.latency_steps("macro_joints") == latency
        a_des = -KP * x - KD * v
        nn = decoupler.compute_correction(meas, task(a_des))
        total = a_des + nn + d
        x, v = x + dt * v + 0.5 * dt * dt * total, v + dt * total
        d_seq.append(d.copy())
        nn_seq.append(nn.copy())
    return np.array(d_seq), np.array(nn_seq)


def double_integrator(decoupler, disturbance, steps, dt, latency=0):
    """:func:`loop` of one environment: the disturbance and NN, (steps, m)."""
    d, nn = loop(decoupler, disturbance, steps, dt, latency)
    return d[:, 0], nn[:, 0]


def amplitude(signal: np.ndarray, frequency: float, dt: float, start: int) -> float:
    """Amplitude of the ``frequency`` component of ``signal[start:]``."""
    t = np.arange(start, signal.size) * dt
    part = signal[start:]
    c = 2.0 * np.mean(part * np.cos(2 * math.pi * frequency * t))
    s = 2.0 * np.mean(part * np.sin(2 * math.pi * frequency * t))
    return math.hypot(c, s)


# -- the disturbance observer -------------------------------------------------------


@pytest.mark.parametrize("latency", [0, 2])
@pytest.mark.parametrize("frequency", [1.0, 5.0, 20.0])
def test_dob_residual_is_one_minus_its_discrete_q(frequency, latency):
    """The residual d - d_hat of a sinusoid is (1 - Q_eff(e^{jw dt})) d.

    Q_eff = Q_b(z) 2 z^-1 / (1 + z^-1) z^-L, evaluated from the filter's
    coefficients; the estimate is linear in d and the command cancels
    exactly, so the steady state agrees to the projection's accuracy
    (1e-6 over 2 s of a 1-20 Hz sinusoid). The latency L is what the
    readings' time stamps say.
    """
    dt = 1e-3
    observer = DisturbanceObserver(1, dt, cutoff=20.0, order=2)
    d, nn = double_integrator(
        DisturbanceObserverDecoupler(observer, end_point_source()),
        lambda t: np.array([0.3 * math.sin(2 * math.pi * frequency * t)]),
        4000,
        dt,
        latency,
    )
    residual = (d + nn)[:, 0]  # NN = -d_hat
    ratio = amplitude(residual, frequency, dt, 2000) / amplitude(
        d[:, 0], frequency, dt, 2000
    )
    expected = abs(1 - observer.transfer(frequency, latency))
    assert ratio == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("frequency", [1.0, 5.0, 20.0])
def test_dob_discrete_q_converges_to_the_continuous_design(frequency):
    """At dt = 0.1 ms, |1 - Q_eff| is |1 - Q(jw)| within 2 %.

    Q(s) = w_q^2 / (s + w_q)^2 (20 Hz); the discrete observer adds the
    half-step of the held command, dt/2 of phase, which shrinks with dt.
    """
    w, wq = 2 * math.pi * frequency, 2 * math.pi * 20.0
    continuous = abs(1 - wq**2 / (1j * w + wq) ** 2)
    observer = DisturbanceObserver(1, 1e-4, cutoff=20.0, order=2)
    assert abs(1 - observer.transfer(frequency)) == pytest.approx(continuous, rel=0.02)
    assert abs(observer.transfer(0.0) - 1.0) < 1e-12  # a constant is fully seen


def test_dob_rejects_an_order_below_two_and_a_cutoff_above_nyquist():
    with pytest.raises(InvalidParameter, match="order"):
        DisturbanceObserver(2, 1e-3, 20.0, order=1)
    with pytest.raises(InvalidParameter, match="Nyquist"):
        DisturbanceObserver(2, 1e-3, 600.0)


# -- time-delay estimation ---------------------------------------------------------


def test_tde_with_exact_velocity_cancels_a_constant_disturbance_after_one_step():
    """With exact readings, NN_k = -d from step 1 on (step 0 has no past).

    The backward difference of the exact velocity is the held step's mean
    acceleration u_{k-1} + d, so the estimate is exact after one step.
    """
    dt, d0 = 1e-3, np.array([0.7, -0.4])
    tde = TimeDelayEstimator(source("joints"), 2, dt)
    d, nn = double_integrator(tde, lambda t: d0, 50, dt)
    np.testing.assert_array_equal(nn[0], 0.0)
    np.testing.assert_allclose(nn[1:], -d[1:], rtol=0, atol=1e-9)


def test_tde_from_positions_cancels_a_constant_disturbance_after_two_steps():
    """From positions alone (second differences) the estimate is exact from step 2.

    The sensor is one step late (read from the time stamps): the estimate
    is exact from step 3 on, and nothing is cancelled before two readings.
    """
    dt, d0 = 1e-3, np.array([0.7, -0.4])
    tde = TimeDelayEstimator(source("end_point"), 2, dt)
    d, nn = double_integrator(tde, lambda t: d0, 50, dt, latency=1)
    np.testing.assert_allclose(nn[3:], -d[3:], rtol=0, atol=1e-6)
    assert np.abs(nn[:2]).max() == 0.0


def test_tde_gain_and_filter_scale_the_estimate():
    """Half the gain cancels half; a 10 Hz filter rises as 1 - e^{-w t}."""
    dt, d0 = 1e-3, np.array([1.0])
    half = TimeDelayEstimator(source("joints"), 1, dt, gain=0.5)
    _, nn = double_integrator(half, lambda t: d0, 20, dt)
    np.testing.assert_allclose(nn[1:, 0], -0.5, atol=1e-9)
    filtered = TimeDelayEstimator(source("joints"), 1, dt, cutoff=10.0)
    _, nn = double_integrator(filtered, lambda t: d0, 400, dt)
    alpha = 1 - math.exp(-2 * math.pi * 10 * dt)
    k = np.arange(1, 400)
    np.testing.assert_allclose(-nn[1:, 0], 1 - (1 - alpha) ** k, rtol=0, atol=1e-6)


# -- the extended state observer ------------------------------------------------------


@pytest.mark.parametrize("bandwidth", [5.0, 20.0, 80.0])
def test_eso_error_poles_are_the_designed_bandwidth(bandwidth):
    """(I - l C) Phi has the triple eigenvalue beta = exp(-w_o dt) (closed form).

    The characteristic polynomial is compared (exact in its coefficients,
    1e-12), not eigenvalues of the defective matrix.
    """
    dt = 1e-3
    phi, _, gains = observer_matrices(dt, bandwidth)
    error_map = (np.eye(3) - np.outer(gains, [1.0, 0.0, 0.0])) @ phi
    beta = math.exp(-2 * math.pi * bandwidth * dt)
    np.testing.assert_allclose(
        np.poly(error_map), np.poly([beta, beta, beta]), rtol=0, atol=1e-12
    )


def test_eso_estimation_error_decays_at_the_designed_bandwidth():
    """After a disturbance step, e_k obeys (z - beta)^3 e = 0 exactly.

    Exact readings, no latency: the estimation error of the disturbance is
    the homogeneous response of the error map, so it satisfies the
    recurrence of its characteristic polynomial; it decays as
    k^2 beta^k, i.e. at w_o = 2 pi 20 Hz.
    """
    dt, bandwidth = 1e-3, 20.0
    eso = ExtendedStateObserver(source("end_point"), 1, dt, bandwidth)
    d, nn = double_integrator(
        eso, lambda t: np.array([2.0 if t >= 0.05 else 0.0]), 300, dt
    )
    error = (d + nn)[:, 0]  # d - f_hat
    beta = math.exp(-2 * math.pi * bandwidth * dt)
    e = error[52:200]
    recurrence = e[3:] - 3 * beta * e[2:-1] + 3 * beta**2 * e[1:-2] - beta**3 * e[:-3]
    assert np.abs(recurrence).max() < 1e-9 * np.abs(e).max()
    assert abs(error[250]) < 1e-6 * 2.0  # decayed: 200 steps at beta^k k^2 ~ 1e-7


# -- the mini-model feedforward -------------------------------------------------------


def test_feedforward_is_the_true_coupling_at_the_estimated_acceleration(model, q0):
    """The mini's own model gives the full model's coupling (rigid arm, right model).

    Without prediction the acceleration is the backward difference of the
    macro velocity readings (1e-13); with prediction ahead it is the
    predictor's, fitted to the same readings (1e-12), 2 ms of the
    velocity filter's delay and half a step ahead of on-time readings.
    """
    dt = 1e-3
    plain = ModelFeedforward(model.mini_knowledge(), dt, prediction="none")
    ahead = ModelFeedforward(model.mini_knowledge(), dt, delay=2 * dt)
    twin = AccelerationPredictor(1, dt, 2 * dt, 16, 3)
    rng = np.random.default_rng(3)
    history = []
    for k in range(20):
        q = q0 + rng.normal(0.0, 0.01, 3)
        v = rng.normal(0.0, 0.3, 3)
        x, xd = model.task_state(q, v)
        meas = Measurement.from_arrays(k * dt, q, v, x, xd, 1)
        history.append(v[0])
        a = [0.0] if k == 0 else [(history[-1] - history[-2]) / dt]
        expected = model.coupling_residual(q, v, a).total
        got = plain.compute_correction(meas, task(np.zeros((1, 2))))
        np.testing.assert_allclose(got[0], expected, rtol=1e-13, atol=1e-13)
        predicted = model.coupling_residual(q, v, twin.update(v[None, :1], meas)[0])
        np.testing.assert_allclose(
            ahead.compute_correction(meas, task(np.zeros((1, 2))))[0],
            predicted.total,
            rtol=1e-12,
        )
    lead = twin.lead(meas.latency_steps("macro_joints"))
    assert lead[0] == pytest.approx(2.5 * dt)  # the lag and half a step


@pytest.mark.parametrize(
    ("order", "delay"), [(2, 0.0), (2, 3e-3), (3, 3e-3), (3, 8e-3)]
)
def test_acceleration_predictor_is_exact_on_polynomials_of_its_order(order, delay):
    """A velocity that is a polynomial of the fit's order is differentiated exactly.

    v(t) = 0.3 + 2 t - 5 t^2 (+ 40 t^3), sampled every 1 ms on time: the
    predictor's estimate equals v'(t_now + lead), lead = delay + dt/2, to
    1e-9 (the fit is exact; rounding in the pseudo-inverse of a 16 x 4
    Vandermonde matrix), and a value predictor (derivative 0) gives
    v(t_now + lead).
    """
    dt, window = 1e-3, 16
    coefficients = [0.3, 2.0, -5.0, 40.0][: order + 1]
    velocity = np.polynomial.Polynomial(coefficients)
    slope = velocity.deriv()
    rate = AccelerationPredictor(1, dt, delay, window, order)
    value = AccelerationPredictor(1, dt, delay, window, order, derivative=0)
    zero = np.zeros(3)
    for k in range(40):
        t = k * dt
        meas = Measurement.from_arrays(t, zero, zero, zero[:2], zero[:2], 1)
        a = rate.update(np.array([[velocity(t)]]), meas)[0, 0]
        v = value.update(np.array([[velocity(t)]]), meas)[0, 0]
    lead = float(rate.lead(meas.latency_steps("macro_joints"))[0])
    assert lead == pytest.approx(delay + 0.5 * dt, rel=1e-12)
    assert a == pytest.approx(slope(t + lead), abs=1e-9)
    assert v == pytest.approx(velocity(t + lead), abs=1e-9)


@pytest.mark.parametrize(("period", "latency"), [(8, 4), (4, 5), (2, 0)])
def test_acceleration_predictor_fits_the_samples_of_a_held_path(period, latency):
    """Readings held between samples: the fit is over the samples, at their age.

    A cubic velocity through a joint path that samples every ``period``
    steps and delivers ``latency`` steps later, held by the controller: at
    every step of a hold the estimate is v' half a step ahead of now, to
    1e-8 (a fit over every control step would see a staircase and
    extrapolate its steps). The latency is read from the time stamps.
    """
    dt, window, order = 1e-3, 6, 3
    velocity = np.polynomial.Polynomial([0.3, 2.0, -5.0, 40.0])
    slope = velocity.deriv()
    path = JointPath(1, dt, period=period, latency=latency)
    processing = ReadingProcessing(1, 1, 1, dt)
    readings, meas = processing.readings(), processing.measurement()
    mean_age = (latency + 0.5 * (period - 1)) * dt
    rate = AccelerationPredictor(1, dt, 0.0, window, order, 1, period, "macro_joints")
    assert rate.lead(latency)[0] == pytest.approx(mean_age + 0.5 * dt, rel=1e-12)
    errors = []
    for k in range(window * period + latency + 3 * period):
        v = np.array([[velocity(k * dt)]])
        path.measure(k, np.zeros((1, 1)), v, readings.macro_joints)
        processing.process(k * dt, readings, meas)
        assert meas.latency_steps("macro_joints") == latency
        estimate = rate.update(meas.v_macro, meas)[0, 0]
        if k >= (window + 1) * period + latency:  # the window holds real samples
            errors.append(estimate - slope((k + 0.5) * dt))
    assert len(errors) >= 2 * period
    np.testing.assert_allclose(errors, 0.0, atol=1e-8)


def test_acceleration_predictor_noise_gain_falls_with_its_window():
    """A longer window averages the readings' noise: ||g|| shrinks with N."""
    gains = [
        AccelerationPredictor(1, 1e-3, 3e-3, n, 3).noise_gain() for n in (8, 16, 32)
    ]
    assert gains[0] > gains[1] > gains[2]


# -- stacking: N environments in one piece -------------------------------------------


def dob(cutoff):
    return DisturbanceObserverDecoupler(
        DisturbanceObserver(2, 1e-3, cutoff, order=3), end_point_source()
    )


def tde(cutoff):
    return TimeDelayEstimator(end_point_source(), 2, 1e-3, 0.5 + cutoff / 200, cutoff)


def eso(bandwidth):
    return ExtendedStateObserver(end_point_source(), 2, 1e-3, bandwidth)


@pytest.mark.parametrize("make", [dob, tde, eso], ids=["dob", "tde", "eso"])
def test_three_stacked_estimators_are_three_single_ones_bit_for_bit(make):
    """A stacked N = 3 estimator in its loop is three single ones, bit for bit.

    Each environment with its own cut-off (or bandwidth, gain) and its own
    disturbance, the readings 2 steps late.
    """
    dt, settings = 1e-3, [10.0, 25.0, 60.0]
    stacked = stack_pieces([make(s) for s in settings])
    assert type(stacked) is type(make(settings[0])) and stacked.n_env == 3
    frequencies = np.array([[1.0, 3.0], [5.0, 2.0], [8.0, 13.0]])

    def disturbance(t):
        return np.sin(2 * math.pi * frequencies * t) + (t >= 0.1)

    d, nn = loop(stacked, disturbance, 400, dt, latency=2)
    assert np.abs(nn).max() > 0.1  # they do cancel something
    for e, s in enumerate(settings):
        d1, nn1 = loop(make(s), lambda t, e=e: disturbance(t)[e], 400, dt, latency=2)
        np.testing.assert_array_equal(d[:, e], d1[:, 0])
        np.testing.assert_array_equal(nn[:, e], nn1[:, 0])


def test_three_stacked_feedforwards_are_three_single_ones_bit_for_bit(model, q0):
    """Stacked N = 3 feedforwards (and their predictors) equal three singles.

    Each with its own velocity-filter delay, on the readings of a macro
    path sampled every 4 steps and 2 steps late (held in between).
    """
    dt, delays = 1e-3, [0.0, 1e-3, 2.5e-3]

    def make(delay):
        return ModelFeedforward(model.mini_knowledge(), dt, delay, window=8, period=4)

    stacked = stack_pieces([make(s) for s in delays])
    singles = [make(s) for s in delays]
    assert isinstance(stacked, ModelFeedforward) and stacked.n_env == 3
    meas = Measurement(1, 2, 2, n_env=3)
    meas.latency[:] = 2
    rng = np.random.default_rng(8)
    for k in range(80):
        meas.t[:] = k * dt
        meas.fresh[:] = k % 4 == 0
        if k % 4 == 0:
            meas.q[:] = q0 + rng.normal(0.0, 0.01, (3, 3))
            meas.v[:] = rng.normal(0.0, 0.3, (3, 3))
        got = stacked.compute_correction(meas, task(np.zeros((3, 2)))).copy()
        assert np.all(np.isfinite(got))
        for e, single in enumerate(singles):
            one = single.compute_correction(meas.rows(e, e + 1), task(np.zeros((1, 2))))
            np.testing.assert_array_equal(got[e], one[0])


# -- every registered type -----------------------------------------------------------


BUILDABLE = sorted(kind for kind, entry in DECOUPLERS.items() if not entry.privileged)
PRIVILEGED = sorted(kind for kind, entry in DECOUPLERS.items() if entry.privileged)


def build_kind(kind, model, q0):
    return build_decoupler(
        kind,
        model,
        dt=1e-3,
        kp=400.0,
        kd=40.0,
        lam=20.0,
        q0=q0,
        ranges={"q[macro]": (-0.05, 0.05), "v[macro]": (-0.3, 0.3)},
    )


@pytest.mark.parametrize("kind", BUILDABLE)
def test_every_registered_decoupler_builds_from_its_defaults(kind, model, q0):
    """build_decoupler(kind, model, ...): a one-environment decoupler of size m."""
    decoupler = build_kind(kind, model, q0)
    assert decoupler.task_dim == 2
    weights = decoupler.weights
    assert weights is None or (weights.shape[0] == 1 and weights.shape[-1] == 2)
    decoupler.reset()


@pytest.mark.parametrize("kind", PRIVILEGED)
def test_privileged_references_are_not_built_as_decouplers(kind, model, q0):
    """The oracle and the floor need the true plant: build_decoupler refuses them."""
    with pytest.raises(ScenarioError, match="privileged"):
        build_kind(kind, model, q0)


def test_a_predictor_switched_to_its_smoother_fit_stays_exact_and_is_quieter():
    """The supervisor's safe setting: one environment switched to the longer fit.

    Two environments of a cubic velocity, one switched to the 24-sample fit
    after 30 samples: both estimates stay exact on the cubic (1e-9, the fit
    is exact), the switched one's weights span 24 samples and its white-noise
    gain is lower (a longer window averages more), and a reset brings the
    usual fit back.
    """
    dt, delay = 1e-3, 3e-3
    velocity = np.polynomial.Polynomial([0.3, 2.0, -5.0, 40.0])
    slope = velocity.deriv()
    single = AccelerationPredictor(1, dt, delay, 16, 3, smooth_window=24)
    quiet = single.noise_gain()
    predictor = stack_pieces(
        [single, AccelerationPredictor(1, dt, delay, 16, 3, smooth_window=24)]
    )
    zero = np.zeros(3)
    for k in range(60):
        t = k * dt
        if k == 30:
            predictor.smooth(np.array([1]))
        meas = Measurement.from_arrays(t, zero, zero, zero[:2], zero[:2], 1)
        a = predictor.update(np.full((2, 1), velocity(t)), meas)[:, 0]
    lead = float(predictor.lead(meas.latency_steps("macro_joints"))[0])
    np.testing.assert_allclose(a, slope(t + lead), atol=1e-9)
    table = predictor.weights(meas.latency_steps("macro_joints"))
    assert np.count_nonzero(table[0, 0]) == 16
    assert np.count_nonzero(table[1, 0]) == 24
    gains = np.sqrt(np.sum(table[:, 0] ** 2, axis=1))
    assert gains[1] < gains[0] == pytest.approx(quiet)
    predictor.reset()
    assert np.count_nonzero(predictor.weights(0)[1, 0]) == 16


def test_a_predictor_without_a_smoother_fit_refuses_the_switch():
    with pytest.raises(ConfigurationError, match="no smoother fit"):
        AccelerationPredictor(1, 1e-3, 0.0, 16, 3).smooth(np.array([0]))
