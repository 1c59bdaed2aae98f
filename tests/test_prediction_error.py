"""The default decoupler (RLS, regressor, prediction-error filter) and the floor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.signal

from mmnn.analysis import coupling_series
from mmnn.controllers import ConstantReference, MiniTaskSpaceLaw
from mmnn.decouplers import DECOUPLERS, decoupler_context
from mmnn.experiments import build_experiment, load_scenario, with_decoupler
from mmnn.experiments.metrics import compute_metrics
from mmnn.filters import StreamingFilter
from mmnn.interfaces import PathKnowledge, TaskErrors
from mmnn.networks import (
    AdaptiveFeedforward,
    InputSpace,
    PredictionErrorDecoupler,
    PredictionErrorSettings,
    RBFNetwork,
    RecursiveLeastSquares,
)
from mmnn.networks.prediction_error import ModulatedRegressor
from mmnn.signals import PATH_INDEX, Measurement
from mmnn.stacking import stack_pieces


def test_rls_recovers_weights_of_noiseless_data():
    """Exact linear data y = W*^T psi: RLS finds W* to 1e-8 in 200 samples.

    The prior P0 = p0 I acts as a ridge of 1/p0; with p0 = 1e8 its bias is
    ~1e-8 / N relative, far below the tolerance.
    """
    rng = np.random.default_rng(0)
    w_star = rng.normal(size=(6, 2))
    rls = RecursiveLeastSquares(6, 2, dt=1e-3, memory=5.0, initial_covariance=1e8)
    for _ in range(200):
        psi = rng.normal(size=(1, 6))  # one environment
        rls.update(psi, psi @ w_star)
    assert rls.weights.shape == (1, 6, 2)
    np.testing.assert_allclose(rls.weights[0], w_star, atol=1e-8)


def test_rls_step_is_the_textbook_update_with_the_trace_cap():
    """The compiled step against the RLS formulas in numpy, trace cap included.

    g = P psi / (lam + psi^T P psi), W += g (y - W^T psi)^T,
    P = (P - g (P psi)^T) / lam, scaled to trace_max when its trace exceeds it
    (the cap binds here: memory 0.05 s, weak excitation in 3 of 5 directions).
    """
    rng = np.random.default_rng(3)
    rls = RecursiveLeastSquares(5, 2, dt=1e-3, memory=0.05, initial_covariance=2.0)
    # one environment: W (1, n, m), P (1, n, n), forgetting and trace_max (1,)
    p, w = rls.covariance[0].copy(), rls.weights[0].copy()
    lam, trace_max = float(rls.forgetting[0]), float(rls.trace_max[0])
    capped = 0
    for _ in range(400):
        psi = np.concatenate((rng.normal(size=2), 1e-3 * rng.normal(size=3)))
        y = rng.normal(size=2)
        rls.update(psi[None], y[None])
        p_psi = p @ psi
        g = p_psi / (lam + psi @ p_psi)
        w = w + np.outer(g, y - psi @ w)
        p = (p - np.outer(g, p_psi)) / lam
        if np.trace(p) > trace_max:
            p *= trace_max / np.trace(p)
            capped += 1
        np.testing.assert_allclose(rls.weights[0], w, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(rls.covariance[0], p, rtol=1e-9, atol=1e-12)
    assert capped > 0


def test_rls_trace_is_capped_without_excitation():
    """With a regressor stuck in one direction, forgetting cannot blow P up.

    The cap scales all of P, so the excited direction learns more slowly
    too; it still converges (to 1e-4 after 50 memories here).
    """
    rls = RecursiveLeastSquares(4, 1, dt=1e-3, memory=0.1, initial_covariance=10.0)
    psi = np.array([[1.0, 0.0, 0.0, 0.0]])  # one environment
    for _ in range(5000):
        rls.update(psi, np.array([[2.0]]))
        assert np.trace(rls.covariance[0]) <= rls.trace_max[0] * (1 + 1e-9)
    assert rls.weights[0, 0, 0] == pytest.approx(2.0, rel=1e-4)


def test_rls_forgets_old_data():
    """After a jump of the true weight, the estimate follows within a few memories."""
    rls = RecursiveLeastSquares(1, 1, dt=1e-3, memory=0.05)
    psi = np.ones((1, 1))  # one environment
    for _ in range(500):
        rls.update(psi, np.array([[1.0]]))
    for _ in range(500):  # 10 memories
        rls.update(psi, np.array([[3.0]]))
    assert rls.weights[0, 0, 0] == pytest.approx(3.0, abs=1e-3)


def test_streaming_filter_matches_lfilter():
    """Sample-by-sample filtering equals scipy.signal.lfilter (two channels)."""
    b, a = scipy.signal.bilinear([1.0, 40.0, 400.0], [0.08, 2.6, 20.0], fs=1e3)
    x = np.random.default_rng(1).normal(size=(400, 2))
    f = StreamingFilter(b, a, 2)
    # one environment: step takes (1, 2) and returns its own (1, 2) buffer
    y = np.array([f.step(row[None])[0].copy() for row in x])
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
    reg(_measurement(0.0, 0.10), np.zeros((1, 2)))
    psi = reg(_measurement(0.0, 0.12), np.zeros((1, 2)))
    assert psi.shape == (1, 4)  # one environment
    phi = net.compute_activations(np.array([0.0, 0.12 / 0.3]))
    np.testing.assert_allclose(psi[0, :2], phi, rtol=1e-12)
    np.testing.assert_allclose(psi[0, 2:], phi * (0.02 / dt), rtol=1e-9)


#: Three environments of the default decoupler that differ in everything an
#: environment may hold on its own: the mini's gains, the filter F's cut-off,
#: the least squares' memory and prior, the units' width, the friction
#: features' v_0, the inputs' ranges, the velocity filter's delay, and the
#: noise seed of the readings they are fed.
STACKED_ENVS = (
    {
        "seed": 21,
        "gains": (400.0, 40.0, 20.0),
        "settings": PredictionErrorSettings(),
        "spans": {"q[macro]": 0.1, "v[macro]": 0.5},
        "ranges": {},
        "delay": 0.0,
    },
    {
        "seed": 22,
        "gains": (300.0, 35.0, 15.0),
        "settings": PredictionErrorSettings(
            width=0.8,
            filter_cutoff=2.0,
            memory=4.0,
            initial_covariance=3.0,
            friction_velocity=0.02,
        ),
        "spans": {"q[macro]": 0.05, "v[macro]": 0.3},
        "ranges": {"a[macro]": (-3.0, 3.0)},
        "delay": 0.002,
    },
    {
        "seed": 23,
        "gains": ([500.0, 450.0], [45.0, 42.0], [22.0, 21.0]),
        "settings": PredictionErrorSettings(
            width=1.3,
            filter_cutoff=0.5,
            memory=20.0,
            initial_covariance=40.0,
            friction_velocity=0.004,
        ),
        "spans": {"q[macro]": 0.2, "v[macro]": 1.0},
        "ranges": {"a[macro]": (-0.5, 1.5)},
        "delay": 0.0045,
    },
)
DT = 1e-3  # [s]
JOINT_PERIOD = 2  # joint samples every other step (the held ticks too)
LATENCY = {"macro_joints": 3, "mini_joints": 3, "end_point": 5}  # [steps]


def _single_env(model, q0, env: dict):
    """One environment's default decoupler and the mini law that feeds it."""
    context = _context(model, q0, env)
    decoupler = DECOUPLERS["prediction_error"].build(env["settings"], context)
    kp, kd, lam = env["gains"]
    x0 = model.task_position(q0)
    law = MiniTaskSpaceLaw(model.mini_knowledge(), kp, kd, lam, ConstantReference(x0))
    return decoupler, law


def _context(model, q0, env: dict):
    """The decoupler context of one environment of :data:`STACKED_ENVS`."""
    space = InputSpace.of(model)
    x0 = model.task_position(q0)
    kp, kd, lam = env["gains"]
    joints = PathKnowledge(JOINT_PERIOD, env["delay"])
    return decoupler_context(
        space,
        model.mini_knowledge(),
        DT,
        kp,
        kd,
        lam,
        spans=env["spans"],
        ranges=env["ranges"],
        initial=space.values(q0, np.zeros_like(q0), x0, x0),
        paths={
            "macro_joints": joints,
            "mini_joints": joints,
            "end_point": PathKnowledge(),
            "imu": PathKnowledge(),
        },
    )


def test_the_model_terms_sum_to_the_mini_model_feedforward(model, q0):
    """Before it learns, the default's model candidate is the feedforward.

    The model regressor's terms A_kj a_j and b_k (weights one) add up to the
    coupling the mini-model feedforward predicts from the same readings with
    the same acceleration fit: one is A a + b, the other the residual of
    eq. (5) evaluated whole, so they agree to rounding (1e-9 of the largest).
    """
    from mmnn.estimators.feedforward import FeedforwardSettings

    env = STACKED_ENVS[1]
    settings = dataclasses.replace(env["settings"], supervisor=False, lead=False)
    context = _context(model, q0, env)
    default = DECOUPLERS["prediction_error"].build(settings, context)
    feedforward = DECOUPLERS["feedforward"].build(
        FeedforwardSettings(window=settings.window, order=settings.order), context
    )
    kp, kd, lam = env["gains"]
    law = MiniTaskSpaceLaw(
        model.mini_knowledge(), kp, kd, lam, ConstantReference(model.task_position(q0))
    )
    rng = np.random.default_rng(5)
    meas = Measurement(1, 2, 2)
    largest = 0.0
    for k in range(300):
        _fill(meas, 0, *_readings_at(model, q0, k, rng, 2.0), k % JOINT_PERIOD == 0)
        task = law.task_errors(meas)
        default.compute_correction(meas, task)
        expected = feedforward.compute_correction(meas, task)[0]
        largest = max(largest, float(np.abs(expected).max()))
        np.testing.assert_allclose(
            default._model[0], expected, rtol=0, atol=1e-9 * max(largest, 1e-3)
        )
    assert largest > 1e-2  # the macro's motion predicts a coupling


def _readings_at(model, q0, k: int, rng: np.random.Generator, scale: float):
    """Joint and end-point readings at step k: a shaken macro, noisy sensors."""
    t = k * DT
    w = 2 * math.pi * np.array([1.3, 2.1, 0.7]) * scale
    amp = np.array([0.04, 0.01, 0.015]) * scale
    q = q0 + amp * np.sin(w * t)
    v = amp * w * np.cos(w * t)
    x, xd = model.task_state(q, v)
    noisy = (
        q + 1e-5 * rng.normal(size=3),
        v + 1e-3 * rng.normal(size=3),
        x + 2e-5 * rng.normal(size=2),
        xd + 1e-3 * rng.normal(size=2),
    )
    return t, *noisy


def _fill(meas: Measurement, row: int, t, q, v, x, xd, fresh_joints: bool) -> None:
    """Write one environment's row of a measurement (joints held when not fresh)."""
    meas.t[row] = t
    if fresh_joints:
        meas.q[row], meas.v[row] = q, v
    meas.x[row], meas.xd[row] = x, xd
    for path in ("macro_joints", "mini_joints"):
        meas.fresh[row, PATH_INDEX[path]] = fresh_joints
    meas.fresh[row, PATH_INDEX["end_point"]] = True
    for path, steps in LATENCY.items():
        meas.latency[row, PATH_INDEX[path]] = steps
        meas.sample_t[row, PATH_INDEX[path]] = t - steps * DT
        meas.arrival_t[row, PATH_INDEX[path]] = t


def _stacked_task(tasks: list[TaskErrors]) -> TaskErrors:
    """The N-row TaskErrors of several one-row ones (their rows in order)."""
    rows = {
        name: np.concatenate([getattr(task, name) for task in tasks])
        for name in (
            "x_r",
            "xd_r",
            "xdd_r",
            "error",
            "error_rate",
            "filtered_error",
            "desired_acceleration",
        )
    }
    terms = tasks[0].model_terms
    terms = type(terms)(
        *(
            np.concatenate([task.model_terms[i] for task in tasks])
            for i in range(len(terms))
        )
    )
    return TaskErrors(tasks[0].t, **rows, model_terms=terms)


@pytest.mark.parametrize(
    ("regressor", "kind"),
    [("model", AdaptiveFeedforward), ("rbf", PredictionErrorDecoupler)],
)
def test_stacked_decoupler_equals_each_single_one_bit_for_bit(
    model, q0, regressor, kind
):
    """N = 3 default decouplers stacked compute each one's NN exactly as it alone.

    Both regressors: the model's terms under the supervisor (the default),
    and the RBF units times the modulators.

    The environments differ in gains, F's cut-off, the least squares'
    memory and prior, the units' width, the friction features, the ranges
    and the velocity delay; each is fed its own noisy readings (its own
    seed), late (joints 3 steps, end-point 5) and held every other step.
    Over 0.6 s (the RLS learning, the prior and the friction features all
    active) every step's correction of the stack equals the single
    decoupler's, and so do the learned weights at the end.
    """
    envs = [
        {**env, "settings": dataclasses.replace(env["settings"], regressor=regressor)}
        for env in STACKED_ENVS
    ]
    n = len(envs)
    singles = [_single_env(model, q0, env) for env in envs]
    stacked = stack_pieces([_single_env(model, q0, env)[0] for env in envs])
    assert isinstance(stacked, kind)  # not run one by one
    assert stacked.n_env == n and stacked.weights.shape[0] == n
    stacked.reset()
    for decoupler, _ in singles:
        decoupler.reset()
    rngs = [np.random.default_rng(env["seed"]) for env in envs]
    together = Measurement(1, 2, 2, n_env=n)
    alone = [Measurement(1, 2, 2) for _ in range(n)]
    largest = np.zeros(n)
    for k in range(600):
        fresh = k % JOINT_PERIOD == 0
        tasks, expected = [], []
        for e, ((decoupler, law), rng) in enumerate(zip(singles, rngs, strict=True)):
            reading = _readings_at(model, q0, k, rng, 1.0 + 0.3 * e)
            _fill(together, e, *reading, fresh)
            _fill(alone[e], 0, *reading, fresh)
            task = law.task_errors(alone[e])
            expected.append(decoupler.compute_correction(alone[e], task)[0].copy())
            tasks.append(task)
        out = stacked.compute_correction(together, _stacked_task(tasks))
        assert out.shape == (n, 2)
        for e in range(n):
            np.testing.assert_array_equal(out[e], expected[e], err_msg=f"env {e}, {k}")
        largest = np.maximum(largest, np.abs(out).max(axis=1))
    for e, (decoupler, _) in enumerate(singles):
        np.testing.assert_array_equal(stacked.weights[e], decoupler.weights[0])
        np.testing.assert_array_equal(stacked.activations[e], decoupler.activations[0])
        start = _single_env(model, q0, envs[e])[0].weights[0]
        assert np.any(decoupler.weights[0] != start)  # it learned
    assert np.all(largest > 0.0)
    assert not np.array_equal(stacked.weights[0], stacked.weights[1])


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
    x0 = plant.task_state()[0][0].copy()  # environment 0's end-point, (m,)
    target = ExternalReference(x0)
    simulator.controller.reference = target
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


@pytest.mark.parametrize(("regressor", "factor"), [("model", 1.2), ("rbf", 1.5)])
def test_command_features_learn_the_minis_own_inertia_error(regressor, factor):
    """On the robust A (mini inertias x1.2 / x0.8, a payload, friction), 8 s.

    The mini's law turns a_des into torques with the wrong inertia; with
    a_des among the regressors the least squares learns what that does
    (module docstring, 4.) and the RMS error over 4-8 s is at least
    ``factor`` times smaller than without (measured: the model regressor
    22.2 vs 30.2 um, 1.36; the RBF one 21.6 vs 48.9 um, 2.26).
    """
    from mmnn.experiments.runner import run_scenario
    from mmnn.experiments.sweep import patched

    scenario = load_scenario("paper_a_robust").with_duration(8.0)
    rms = {
        flag: run_scenario(
            patched(
                scenario,
                {
                    "decoupler.prediction_error.command_features": flag,
                    "decoupler.prediction_error.regressor": regressor,
                },
            ),
            baseline=False,
        ).metrics.rms_error_m
        for flag in (False, True)
    }
    assert rms[True] * factor < rms[False]
