"""The default decoupler (RLS, regressor, prediction-error filter) and the floor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.signal

from mmnn.analysis import coupling_series
from mmnn.experiments import build_experiment, load_scenario, with_decoupler
from mmnn.experiments.metrics import compute_metrics
from mmnn.filters import StreamingFilter
from mmnn.networks import (
    InputSpace,
    PredictionErrorSettings,
    RBFNetwork,
    RecursiveLeastSquares,
)
from mmnn.networks.prediction_error import ModulatedRegressor
from mmnn.sensors import Measurement


def test_rls_recovers_weights_of_noiseless_data():
    """Exact linear data y = W*^T psi: RLS finds W* to 1e-8 in 200 samples.

    The prior P0 = p0 I acts as a ridge of 1/p0; with p0 = 1e8 its bias is
    ~1e-8 / N relative, far below the tolerance.
    """
    rng = np.random.default_rng(0)
    w_star = rng.normal(size=(6, 2))
    rls = RecursiveLeastSquares(6, 2, dt=1e-3, memory=5.0, initial_covariance=1e8)
    for _ in range(200):
        psi = rng.normal(size=6)
        rls.update(psi, psi @ w_star)
    np.testing.assert_allclose(rls.weights, w_star, atol=1e-8)


def test_rls_step_is_the_textbook_update_with_the_trace_cap():
    """The compiled step against the RLS formulas in numpy, trace cap included.

    g = P psi / (lam + psi^T P psi), W += g (y - W^T psi)^T,
    P = (P - g (P psi)^T) / lam, scaled to trace_max when its trace exceeds it
    (the cap binds here: memory 0.05 s, weak excitation in 3 of 5 directions).
    """
    rng = np.random.default_rng(3)
    rls = RecursiveLeastSquares(5, 2, dt=1e-3, memory=0.05, initial_covariance=2.0)
    p, w, lam = rls.covariance.copy(), rls.weights.copy(), rls.forgetting
    capped = 0
    for _ in range(400):
        psi = np.concatenate((rng.normal(size=2), 1e-3 * rng.normal(size=3)))
        y = rng.normal(size=2)
        rls.update(psi, y)
        p_psi = p @ psi
        g = p_psi / (lam + psi @ p_psi)
        w = w + np.outer(g, y - psi @ w)
        p = (p - np.outer(g, p_psi)) / lam
        if np.trace(p) > rls.trace_max:
            p *= rls.trace_max / np.trace(p)
            capped += 1
        np.testing.assert_allclose(rls.weights, w, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(rls.covariance, p, rtol=1e-9, atol=1e-12)
    assert capped > 0


def test_rls_trace_is_capped_without_excitation():
    """With a regressor stuck in one direction, forgetting cannot blow P up.

    The cap scales all of P, so the excited direction learns more slowly
    too; it still converges (to 1e-4 after 50 memories here).
    """
    rls = RecursiveLeastSquares(4, 1, dt=1e-3, memory=0.1, initial_covariance=10.0)
    psi = np.array([1.0, 0.0, 0.0, 0.0])
    for _ in range(5000):
        rls.update(psi, np.array([2.0]))
        assert np.trace(rls.covariance) <= rls.trace_max * (1 + 1e-9)
    assert rls.weights[0, 0] == pytest.approx(2.0, rel=1e-4)


def test_rls_forgets_old_data():
    """After a jump of the true weight, the estimate follows within a few memories."""
    rls = RecursiveLeastSquares(1, 1, dt=1e-3, memory=0.05)
    psi = np.ones(1)
    for _ in range(500):
        rls.update(psi, np.array([1.0]))
    for _ in range(500):  # 10 memories
        rls.update(psi, np.array([3.0]))
    assert rls.weights[0, 0] == pytest.approx(3.0, abs=1e-3)


def test_streaming_filter_matches_lfilter():
    """Sample-by-sample filtering equals scipy.signal.lfilter (two channels)."""
    b, a = scipy.signal.bilinear([1.0, 40.0, 400.0], [0.08, 2.6, 20.0], fs=1e3)
    x = np.random.default_rng(1).normal(size=(400, 2))
    f = StreamingFilter(b, a, 2)
    y = np.array([f.step(row) for row in x])
    np.testing.assert_allclose(y, scipy.signal.lfilter(b, a, x, axis=0), atol=1e-12)


def _measurement(q_macro: float, v_macro: float) -> Measurement:
    q = np.array([q_macro, 0.6, -1.2])
    v = np.array([v_macro, 0.0, 0.0])
    return Measurement.from_arrays(0.0, q, v, np.zeros(2), np.zeros(2), 1)


def test_modulated_regressor_is_phi_then_phi_times_acceleration():
    """The regressor is [phi, phi * a], a the backward difference of v_macro."""
    space = InputSpace(["macro_joint"], ["mini_joint_1", "mini_joint_2"], 2)
    dt = 1e-3
    gate = space.select(
        ["q[macro_joint]", "v[macro_joint]"],
        {"q[macro_joint]": (-0.05, 0.05), "v[macro_joint]": (-0.3, 0.3)},
        dt,
    )
    accel = space.select(["a[macro_joint]"], {"a[macro_joint]": (-1, 1)}, dt)
    net = RBFNetwork(np.array([[0.0, 0.0], [1.0, 0.0]]), 1.0, 2)
    reg = ModulatedRegressor(net, gate, accel)
    assert reg.size == 4
    reg(_measurement(0.0, 0.10), np.zeros(2))
    psi = reg(_measurement(0.0, 0.12), np.zeros(2))
    phi = net.compute_activations(np.array([0.0, 0.12 / 0.3]))
    np.testing.assert_allclose(psi[:2], phi, rtol=1e-12)
    np.testing.assert_allclose(psi[2:], phi * (0.02 / dt), rtol=1e-9)


def test_prediction_error_filter_reconstructs_the_coupling():
    """The filtered e_v, F (s^2 + kd s + kp)/(s + lam) e_v, equals F[r - NN].

    Experiment A, ideal sensors, no decoupler (NN = 0), so the target is the
    true coupling r from the log, filtered by F. The identity is exact in
    continuous time; at 1 kHz the bilinear filters err by O((w dt)^2) on the
    ~1 Hz content (1e-5) and the held torque by O(w dt) on the step-to-step
    variation of r; 0.2 % of the RMS bounds both (measured 0.04 %).
    """
    scenario = dataclasses.replace(
        with_decoupler(load_scenario("paper_a"), "none"),
        duration=3.0,
        metrics_window=(1.0, 3.0),
    )
    experiment = build_experiment(scenario)
    log = experiment.run()
    r = coupling_series(experiment.model, log)
    tau = 1.0 / (2 * math.pi * PredictionErrorSettings().filter_cutoff)
    fs = 1.0 / log.dt
    b, a = scipy.signal.bilinear(
        [1.0, 40.0, 400.0], np.polymul([tau, 1.0], [1.0, 20.0]), fs=fs
    )
    eps = scipy.signal.lfilter(b, a, log.filtered_error, axis=0)
    bf, af = scipy.signal.bilinear([1.0], [tau, 1.0], fs=fs)
    target = scipy.signal.lfilter(bf, af, r - log.correction, axis=0)
    mask = log.window(1.0, 3.0)
    diff = eps[mask] - target[mask]
    scale = np.sqrt(np.mean(target[mask] ** 2, axis=0))
    assert np.all(np.sqrt(np.mean(diff**2, axis=0)) <= 0.002 * scale)


@pytest.mark.slow
def test_default_decoupler_reaches_the_floor_on_realistic_a():
    """Realistic A, 8 s: prediction error within 15 % of the floor's RMS, and >= 100x.

    The floor cancels the coupling exactly (non-causally); being within 15 %
    of it shows the learned feedforward leaves little of the coupling.
    """
    scenario = dataclasses.replace(
        load_scenario("paper_a_realistic"), duration=8.0, metrics_window=(6.0, 8.0)
    )
    rms = {}
    for case in ("none", "prediction_error", "floor"):
        log = build_experiment(with_decoupler(scenario, case)).run()
        rms[case] = compute_metrics(log, scenario.metrics_window).rms_error_m
    assert rms["none"] / rms["prediction_error"] >= 100.0
    assert rms["prediction_error"] <= 1.15 * rms["floor"]


def test_floor_makes_the_true_end_point_follow_the_measured_command():
    """Over each step the true end-point's mean acceleration equals a_des.

    The floor holds, over the step, the torque that gives the true end-point
    the acceleration a_des the measured feedback asks for, solved at the
    step's predicted midpoint; the step average then errs by the midpoint
    rule, (dt^2 / 24) |d^2 r/dt^2| ~ (1e-6 / 24) 0.5 m/s^2 (2 pi 5 Hz)^2 =
    2e-5 m/s^2 for experiment B's coupling.
    """
    scenario = dataclasses.replace(
        with_decoupler(load_scenario("paper_b_realistic"), "floor"),
        duration=0.3,
        metrics_window=(0.0, 0.3),
    )
    log = build_experiment(scenario).run()
    k = np.arange(10, log.steps - 1)
    mean_accel = (log.xd[k + 1] - log.xd[k]) / log.dt
    a_des = 40.0 * (-log.xd_meas[k]) + 400.0 * (log.x_ref[k] - log.x_meas[k])
    np.testing.assert_allclose(mean_accel, a_des, rtol=0, atol=2e-5)


def test_a_set_point_jump_is_not_learned_as_coupling():
    """The mini's target moved 5 mm at once (an ExternalReference) mid-run.

    The reconstruction takes the reference's part from its own derivatives,
    so the jump is not differentiated into a spurious coupling: the default
    decoupler's correction after the jump stays within 1.5 times its size
    before, and the error is back under 0.1 mm (2 % of the move) 0.5 s
    later. (Filtering the jump through the error's second derivative had
    made the correction chatter and the run diverge within 0.1 s.)
    """
    from mmnn.controllers import ExternalReference

    experiment = build_experiment(load_scenario("paper_a_realistic").with_duration(3.0))
    simulator, plant = experiment.simulator, experiment.plant
    x0 = plant.task_state()[0].copy()
    target = ExternalReference(x0)
    simulator.mini_controller.reference = target
    simulator.start(experiment.q0, experiment.v0)
    simulator.advance_to(1.5)
    target.set(x0 + np.array([0.005, 0.0]))
    simulator.advance_to(3.0)
    log = simulator.log()
    before = np.abs(log.correction[log.window(1.0, 1.5)]).max()
    after = np.abs(log.correction[log.window(1.5, 3.0)]).max()
    assert after < 1.5 * before
    settled = np.linalg.norm(log.x_ref - log.x, axis=1)[log.window(2.0, 3.0)]
    assert settled.max() < 1e-4


def test_command_features_learn_the_minis_own_inertia_error():
    """On the robust A (mini inertias x1.2 / x0.8, a payload, friction), 8 s.

    The mini's law turns a_des into torques with the wrong inertia; with
    a_des among the regressors the least squares learns what that does
    (module docstring, 4.) and the RMS error over 4-8 s is at least 1.5
    times smaller than without (measured: 2.4 vs 5.1 um).
    """
    from mmnn.experiments.runner import run_scenario
    from mmnn.experiments.sweep import patched

    scenario = load_scenario("paper_a_robust").with_duration(8.0)
    rms = {
        flag: run_scenario(
            patched(scenario, {"decoupler.prediction_error.command_features": flag}),
            baseline=False,
        ).metrics.rms_error_m
        for flag in (False, True)
    }
    assert rms[True] * 1.5 < rms[False]
