"""Integrators, the closed-loop simulator and its log (:mod:`mmnn.simulation`).

The centrepiece is the locked-macro test: with no coupling the mini's task
error must obey eqs. (11)-(12), e'' + K_d e' + K_p e = 0, and the simulated
error is compared with the analytic solution of that linear system, both
in its sampled (zero-order-hold) form and in continuous time.

Every piece has a leading environment axis (a single run is N = 1): the
integrators step (N, n) states with ``accel(q, v, tau, out)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mmnn.baselines import OracleDecoupler
from mmnn.controllers import (
    ConstantReference,
    Controller,
    ExternalReference,
    MacroComputedTorqueController,
    MiniTaskSpaceLaw,
    ReadingProcessing,
)
from mmnn.disturbances import SinusoidalDisturbance, StepDisturbance
from mmnn.errors import (
    ConfigurationError,
    InvalidParameter,
    NonFiniteValue,
    ShapeMismatch,
    SimulationDiverged,
    SingularJacobian,
)
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.batch import batch_groups, run_experiments, stacked_simulator
from mmnn.sensors import EndPointSensor, JointPath, SensorSuite
from mmnn.simulation import (
    ArmPlant,
    RK4Integrator,
    SemiImplicitEulerIntegrator,
    SimulationLog,
    Simulator,
)

EPS = np.finfo(float).eps
DT = 1e-3  # control and integration step [s]
KP, KD, LAM = 400.0, 40.0, 20.0  # [1/s^2], [1/s], [1/s]: (s + 20)^2
OMEGA = 20.0  # closed-loop double pole [1/s]


def kinetic_energy(model, q, v) -> float:
    """0.5 v^T M(q) v [J]."""
    return 0.5 * float(v @ model.mass_matrix(q) @ v)


def free_motion_energy_error(model, integrator, dt, q0, v0, duration=2.0) -> float:
    """Largest |E(t) / E(0) - 1| of the unactuated arm over ``duration``."""
    q, v = q0[None].copy(), v0[None].copy()  # one environment
    e0 = kinetic_energy(model, q[0], v[0])
    worst = 0.0
    zero = np.zeros((1, model.nv))
    accel = model.batch_forward_dynamics_function(1)
    for _ in range(round(duration / dt)):
        q, v, _ = integrator.step(accel, q, v, zero, dt)
        worst = max(worst, abs(kinetic_energy(model, q[0], v[0]) / e0 - 1.0))
    return worst


def rk4_step(model, q, v, tau, dt=DT):
    """One RK4 step of one environment on the model's ABA: unbatched (q, v, a)."""
    q_next, v_next, a = RK4Integrator().step(
        model.batch_forward_dynamics_function(1), q[None], v[None], tau[None], dt
    )
    return q_next[0], v_next[0], a[0]


# -- integrators -----------------------------------------------------------------------


def test_rk4_step_is_the_textbook_runge_kutta_step(model):
    """RK4Integrator.step equals the classical RK4 on y = (q, v), y' = (v, a).

    The package substitutes the position stages; the two forms differ only
    by rounding: a handful of additions of terms of size <= |y| in each,
    at most ~4 eps |y| apart; tolerance 8 eps |y|. The returned a_start is
    a(q, v) bit for bit. One environment, (1, n) arrays.
    """
    rng = np.random.default_rng(51)
    accel = model.forward_dynamics_unchecked
    batch = model.batch_forward_dynamics_function(1)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 3)
        v = rng.normal(0.0, 2.0, 3)
        tau = rng.normal(0.0, 10.0, 3)
        q_next, v_next, a_start = RK4Integrator().step(
            batch, q[None], v[None], tau[None], DT
        )
        assert q_next.shape == v_next.shape == a_start.shape == (1, 3)
        q_next, v_next, a_start = q_next[0], v_next[0], a_start[0]
        k1q, k1v = v, accel(q, v, tau)
        k2q, k2v = v + DT / 2 * k1v, accel(q + DT / 2 * k1q, v + DT / 2 * k1v, tau)
        k3q, k3v = v + DT / 2 * k2v, accel(q + DT / 2 * k2q, v + DT / 2 * k2v, tau)
        k4q, k4v = v + DT * k3v, accel(q + DT * k3q, v + DT * k3v, tau)
        q_ref = q + DT / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v_ref = v + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        np.testing.assert_allclose(
            q_next, q_ref, rtol=0, atol=8 * EPS * np.abs(q_ref).max()
        )
        np.testing.assert_allclose(
            v_next, v_ref, rtol=0, atol=8 * EPS * np.abs(v_ref).max()
        )
        np.testing.assert_array_equal(a_start, k1v)


def test_semi_implicit_euler_step_is_v_then_q():
    """v+ = v + dt a(q, v), q+ = q + dt v+ (on a linear oscillator a = -4 q)."""
    q, v = np.array([[0.3, -0.1]]), np.array([[1.0, 2.0]])

    def accel(q, v, tau, out):
        out[:] = -4.0 * q + tau

    q_next, v_next, a = SemiImplicitEulerIntegrator().step(
        accel, q, v, np.zeros((1, 2)), 0.01
    )
    np.testing.assert_array_equal(a, -4.0 * q)
    np.testing.assert_allclose(v_next, v + 0.01 * (-4.0 * q), rtol=1e-15)
    np.testing.assert_allclose(q_next, q + 0.01 * v_next, rtol=1e-15)


def test_rk4_conserves_kinetic_energy_to_fourth_order(model, q0):
    """Unactuated, gravity-free (planar) arm: 0.5 v^T M v is conserved.

    Over 2 s from v0 = (1, -2, 3) rad/s (joint rates reach w ~ 10 rad/s) the
    RK4 energy error is O(dt^4). Sharp check: halving dt from 2e-3 to 1e-3
    divides it by 2^4 = 16 (accepted 12-20: the asymptotic regime). Crude
    check: at dt = 1e-3 it is below the a-priori size of RK4's global error,
    T w^5 dt^4 / 5! = 2 * 1e5 * 1e-12 / 120 ~ 1.7e-9.
    """
    v0 = np.array([1.0, -2.0, 3.0])
    coarse = free_motion_energy_error(model, RK4Integrator(), 2e-3, q0, v0)
    fine = free_motion_energy_error(model, RK4Integrator(), 1e-3, q0, v0)
    assert fine < 1.7e-9
    assert 12.0 < coarse / fine < 20.0


def test_semi_implicit_euler_energy_error_is_first_order(model, q0):
    """Semi-implicit Euler keeps the energy to O(dt): halving dt halves the error.

    Sharp check: the error ratio between dt = 1e-3 and 5e-4 is 2 (accepted
    1.8-2.2). Crude check: at dt = 1e-3 it is below the a-priori size of a
    first-order global error, T w^2 dt = 2 * 100 * 1e-3 = 0.2 (w ~ 10 rad/s).
    The error stays bounded over the test, but in these velocity
    coordinates, with a configuration-dependent M, the scheme is not
    symplectic, so no bound independent of T is claimed.
    """
    v0 = np.array([1.0, -2.0, 3.0])
    coarse = free_motion_energy_error(
        model, SemiImplicitEulerIntegrator(), 1e-3, q0, v0
    )
    fine = free_motion_energy_error(model, SemiImplicitEulerIntegrator(), 5e-4, q0, v0)
    assert coarse < 0.2
    assert 1.8 < coarse / fine < 2.2


# -- the simulator's loop --------------------------------------------------------------


def ideal_sensor(model, dt=DT) -> SensorSuite:
    """The ideal hardware: the true joints and end-point, every step, on time."""
    nm = model.n_macro
    return SensorSuite(
        nm,
        dt,
        EndPointSensor(model.task_dim, dt=dt, exact_velocity=True),
        JointPath(nm, dt),
        JointPath(model.n_mini, dt),
    )


def mini_controller(model, reference) -> Controller:
    """Eq. (7) on the mini's own model, reading the ideal hardware."""
    processing = ReadingProcessing(model.n_macro, model.n_mini, model.task_dim, DT)
    law = MiniTaskSpaceLaw(model.mini_knowledge(), KP, KD, LAM, reference)
    return Controller(processing, law)


def build_simulator(model, q0, x_r=None, mini=None, **kwargs) -> Simulator:
    """The paper's loop: eq. (6) on the macro, eq. (7) on the mini, 1 kHz, ideal."""
    plant = ArmPlant(kwargs.pop("plant", model))
    reference = ConstantReference(model.task_position(q0) if x_r is None else x_r)
    if mini is None:
        mini = mini_controller(model, reference)
    macro = MacroComputedTorqueController(model.macro_knowledge(), 100.0, 20.0)
    sensor = ideal_sensor(model)
    assert sensor.exact
    return Simulator(plant, macro, mini, DT, sensor=sensor, **kwargs)


def test_log_rows_are_consistent_with_the_plant(model, q0):
    """Each logged a[k] is ABA at row k, and row k+1 is the RK4 step of row k.

    A 0.2 s run under the 1 Hz, 20 N m disturbance; the log is replayed
    with the model and the integrator outside the simulator (bit-identical
    arithmetic, compared to 1e-14 relative).
    """
    dist = SinusoidalDisturbance(3, [0], 20.0, 1.0)
    log = build_simulator(model, q0, disturbance=dist).run(q0, np.zeros(3), 0.2)
    assert log.steps == 200
    np.testing.assert_allclose(log.t, np.arange(200) * DT, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(log.tau_dist, dist.sample(log.t))
    for k in range(log.steps):
        tau = log.tau[k] + log.tau_dist[k]
        a = model.forward_dynamics(log.q[k], log.v[k], tau)
        np.testing.assert_allclose(log.a[k], a, rtol=1e-14, atol=1e-14)
        q_next, v_next, _ = rk4_step(model, log.q[k], log.v[k], tau)
        expected_q = log.q[k + 1] if k + 1 < log.steps else log.q_final
        expected_v = log.v[k + 1] if k + 1 < log.steps else log.v_final
        np.testing.assert_allclose(q_next, expected_q, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(v_next, expected_v, rtol=1e-14, atol=1e-15)
        x, xd = model.task_state(log.q[k], log.v[k])
        np.testing.assert_array_equal(log.x[k], x)
        np.testing.assert_array_equal(log.xd[k], xd)
    # ideal sensor: what the controllers read is the true state (the log of
    # an exact suite does not store it twice: checked on the controller's
    # measurement, step by step)
    np.testing.assert_array_equal(log.q_meas, log.q)
    np.testing.assert_array_equal(log.x_meas, log.x)
    simulator = build_simulator(model, q0, disturbance=dist)
    simulator.start(q0, np.zeros(3))
    for k in range(20):
        simulator.step()
        meas = simulator.controller.measurement
        for name in ("q", "v", "x", "xd"):
            np.testing.assert_array_equal(
                getattr(meas, name), log.arrays[name][k : k + 1], err_msg=name
            )


def test_log_save_and_load_round_trip(model, q0, tmp_path):
    """SimulationLog.save then load returns the same arrays and header."""
    log = build_simulator(model, q0).run(q0, np.zeros(3), 0.05, meta={"seed": 4})
    path = log.save(tmp_path / "run.npz", extra={"coupling": np.ones((log.steps, 2))})
    back = SimulationLog.load(path)
    assert (back.dt, back.joint_names, back.n_macro, back.task_axes, back.steps) == (
        log.dt,
        log.joint_names,
        log.n_macro,
        log.task_axes,
        log.steps,
    )
    assert back.arrays.keys() == log.arrays.keys()
    for name, array in log.arrays.items():
        np.testing.assert_array_equal(back.arrays[name], array, err_msg=name)
    np.testing.assert_array_equal(back.q_final, log.q_final)
    np.testing.assert_array_equal(back.extra["coupling"], np.ones((log.steps, 2)))
    assert back.meta == log.meta


# -- the locked macro: eqs. (11)-(12) ------------------------------------------------


class LockedMacroPlant:
    """The full arm with its macro joint braked: a1 = 0 exactly (test-only).

    A locked joint adds the constraint a1 = 0; its reaction torque absorbs
    whatever the macro controller and the mini's motion apply, and the mini
    rows of eq. (1) become M22 a2 + C2(q, v) = tau2 with v1 = 0 throughout,
    i.e. exactly the mini's own model, eq. (3). Everything else is the full
    model's. (A stiff macro controller would not be exact: its torque is held
    over each step while the reaction needed to hold the macro changes.)
    """

    def __init__(self, model):
        self._model = model

    def __getattr__(self, name):
        return getattr(self._model, name)

    def forward_dynamics_unchecked(self, q, v, tau):
        """Accelerations with a1 = 0 and the mini rows of eq. (1) [rad/s^2]."""
        nm = self._model.n_macro
        mass = self._model.mass_matrix(q)
        nle = self._model.nonlinear_effects(q, v)
        a = np.zeros(self._model.nv)
        a[nm:] = np.linalg.solve(mass[nm:, nm:], tau[nm:] - nle[nm:])
        return a

    def batch_forward_dynamics_function(self, size):
        """What the plant integrates: the braked accelerations of every row."""

        def accel(q, v, tau, out):
            for e in range(q.shape[0]):
                out[e] = self.forward_dynamics_unchecked(q[e], v[e], tau[e])

        return accel


#: Initial task error e0 = x_r - x(0) [m]; the arm starts at rest (e0' = 0).
E0 = np.array([0.01, -0.005])
LOCKED_DURATION = 0.5  # [s]: 10 closed-loop time constants


@pytest.fixture(scope="module")
def locked_run(model):
    """A 0.5 s run of eq. (7) on the locked-macro plant, from e0, at rest."""
    q0 = np.array([0.0, 0.6, -1.2])
    x_r = model.task_position(q0) + E0
    simulator = build_simulator(model, q0, x_r=x_r, plant=LockedMacroPlant(model))
    return simulator.run(q0, np.zeros(3), LOCKED_DURATION)


def sampled_solution(steps: int) -> np.ndarray:
    """Exact solution of eqs. (11)-(12) under zero-order hold, (steps, 2).

    The controller samples (e, e') at t_k and the commanded task
    acceleration e'' = -K_p e_k - K_d e'_k is held for one step: the double
    integrator's exact update over dt.
    """
    out = np.empty((steps, 2))
    for axis in range(2):
        e, e_dot = E0[axis], 0.0
        for k in range(steps):
            out[k, axis] = e
            e_ddot = -KP * e - KD * e_dot
            e, e_dot = e + DT * e_dot + 0.5 * DT**2 * e_ddot, e_dot + DT * e_ddot
    return out


def test_locked_macro_stays_still(locked_run):
    """The lock holds: the macro angle and rate are exactly zero throughout."""
    np.testing.assert_array_equal(locked_run.q[:, 0], 0.0)
    np.testing.assert_array_equal(locked_run.v[:, 0], 0.0)


def test_locked_macro_error_is_the_sampled_solution_of_eqs_11_12(locked_run):
    """With the macro locked, e(t_k) is the ZOH solution of e'' + 40 e' + 400 e = 0.

    What remains is the change of the task acceleration *within* a step at
    fixed torque, from the configuration dependence of J, M22 and C~ (all
    O(1) per rad): relative to the held acceleration it is about dt |q'|,
    so the mismatch is bounded by dt max|q'| |e0| ~ 1e-3 * 0.5 * |e0|.
    Both tolerance and mismatch scale with |e0|^2 (the nonlinearity).
    """
    expected = sampled_solution(locked_run.steps)
    bound = DT * np.abs(locked_run.v).max() * np.abs(E0).max()
    assert bound < 1e-5  # [m]: the motion stays small, the estimate applies
    np.testing.assert_allclose(locked_run.error, expected, rtol=0, atol=bound)


def test_locked_macro_error_follows_continuous_eqs_11_12_up_to_half_a_step(locked_run):
    """e(t) = (e0 + (e0' + 20 e0) t) exp(-20 t) up to the ZOH's half-step lag.

    Holding the sampled command over dt delays it by dt/2 on average, which
    to first order perturbs the solution by
    delta(t) = -(dt/2) w^3 e0 exp(-w t) (t^2 - w t^3 / 6)  (w = 20 1/s),
    the response of (s + w)^2 to the forcing (dt/2)(K_d e'' + K_p e').
    Checked: |e - e_cont| <= 1.1 max|delta| (~0.4 % of |e0|, the O(dt)
    error of ZOH), and after removing delta the rest is second order,
    below (w dt)^2 |e0| = 4e-4 |e0|.
    """
    t = locked_run.t
    shape = (1.0 + OMEGA * t) * np.exp(-OMEGA * t)  # e0' = 0: the arm starts at rest
    continuous = np.outer(shape, E0)
    lag = -(DT / 2) * OMEGA**3 * np.exp(-OMEGA * t) * (t**2 - OMEGA * t**3 / 6)
    delta = np.outer(lag, E0)
    e0 = np.abs(E0).max()
    deviation = np.abs(locked_run.error - continuous).max()
    assert deviation <= 1.1 * np.abs(delta).max()
    assert deviation < 5e-3 * e0
    np.testing.assert_allclose(
        locked_run.error - continuous, delta, rtol=0, atol=(OMEGA * DT) ** 2 * e0
    )
    # the error has decayed as (1 + w T) exp(-w T) ~ 5e-4 predicts
    assert np.abs(locked_run.error[-1]).max() < 1e-3 * e0


# -- divergence ------------------------------------------------------------


def test_error_bound_divergence_keeps_time_state_and_partial_log(model, q0):
    """A 1e6 N m step on the macro stops the run with SimulationDiverged.

    The error names the time; t = steps * dt of the partial log; every
    logged row is finite and within the 0.5 m bound (checked every step),
    the reported state is the integrator's continuation of the last row,
    and its end-point error exceeds the bound.
    """
    simulator = build_simulator(
        model, q0, disturbance=StepDisturbance(3, [0], 1e6, t_start=0.1)
    )
    with pytest.raises(SimulationDiverged) as info:
        simulator.run(q0, np.zeros(3), 1.0)
    err, log = info.value, info.value.log
    assert f"t = {err.t:.4f} s" in str(err)
    assert "exceeds the bound 0.5 m" in str(err)
    assert 0 < log.steps < 1000
    assert err.t == pytest.approx(log.steps * DT, abs=1e-12)
    assert log.meta["diverged"]["t"] == err.t
    for name in ("q", "v", "a", "x", "tau"):
        assert np.all(np.isfinite(log.arrays[name])), name
    assert np.all(log.error_norm <= 0.5)
    tau = log.tau[-1] + log.tau_dist[-1]
    q_next, v_next, _ = rk4_step(model, log.q[-1], log.v[-1], tau)
    np.testing.assert_allclose(err.q, q_next, rtol=1e-14)
    np.testing.assert_allclose(err.v, v_next, rtol=1e-14)
    assert np.linalg.norm(log.x_ref[-1] - model.task_position(err.q)) > 0.5


def test_runaway_state_divergence_reports_the_last_finite_state(model, q0):
    """A state that turns non-finite within one step is caught at that step.

    A 1e170 N m step makes v overflow in one step. The error names the time
    of the step it happened in, reports the last finite state (one step
    earlier, the last logged row's), never NaN; the partial log is finite.
    """
    simulator = build_simulator(
        model, q0, disturbance=StepDisturbance(3, [0], 1e170, t_start=0.1)
    )
    with pytest.raises(SimulationDiverged) as info:
        simulator.run(q0, np.zeros(3), 1.0)
    err, log = info.value, info.value.log
    assert f"at t = {err.t:.4f} s" in str(err)
    assert "last finite state" in str(err) and "nan" not in str(err)
    assert err.t == pytest.approx(0.101, abs=1e-12)
    assert err.t == pytest.approx(log.steps * DT, abs=1e-12)
    assert err.state_t == pytest.approx(log.t[-1], abs=1e-12)
    np.testing.assert_array_equal(err.q, log.q[-1])
    np.testing.assert_array_equal(err.v, log.v[-1])
    assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.v))


def test_controller_failure_becomes_divergence_with_its_cause(model):
    """A singular mini Jacobian at t = 0 stops the run; the cause is kept."""
    q_stretched = np.array([0.0, 0.6, 0.0])
    simulator = build_simulator(model, q_stretched)
    with pytest.raises(SimulationDiverged) as info:
        simulator.run(q_stretched, np.zeros(3), 0.1)
    err = info.value
    assert err.t == 0.0 and err.log.steps == 0
    assert "condition number" in str(err)
    np.testing.assert_array_equal(err.q, q_stretched)
    assert isinstance(err.__cause__, SingularJacobian)


def test_divergence_names_the_condition_number_it_passed_through(model):
    """A run started near the stretched singularity names it when it fails.

    From q = (0, 0.6, 1e-3) rad (condition number ~4.8e3) under experiment
    A's disturbance the mini loses the end-point; the message gives the
    worst condition number the log holds and its time, not only the size
    of the velocities.
    """
    q_near = np.array([0.0, 0.6, 1e-3])
    simulator = build_simulator(
        model, q_near, disturbance=SinusoidalDisturbance(3, [0], 20.0, 1.0)
    )
    with pytest.raises(SimulationDiverged) as info:
        simulator.run(q_near, np.zeros(3), 2.0)
    err, log = info.value, info.value.log
    worst = int(np.argmax(log.condition))
    assert log.condition[worst] > 1e3
    assert (
        f"condition number {log.condition[worst]:.3g} at t = {log.t[worst]:.4f} s"
        in str(err)
    )


def test_duration_shorter_than_a_step_is_rejected(model, q0):
    """A run must hold at least one step."""
    with pytest.raises(InvalidParameter, match="shorter than one step"):
        build_simulator(model, q0).run(q0, np.zeros(3), 0.4 * DT)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan")])
def test_non_positive_step_is_rejected(model, q0, dt):
    """The control and integration step must be a positive number of seconds."""
    simulator = build_simulator(model, q0)
    with pytest.raises(InvalidParameter, match="dt"):
        Simulator(
            simulator.plant,
            simulator.macro_controller,
            simulator.controller,
            dt,
            sensor=simulator.sensor,
        )


def test_log_window_selects_half_open_intervals(model, q0):
    """window(a, b) keeps a <= t < b."""
    log = build_simulator(model, q0).run(q0, np.zeros(3), 0.01)
    mask = log.window(0.002, 0.005)
    np.testing.assert_allclose(log.t[mask], [0.002, 0.003, 0.004], rtol=1e-12)
    assert math.isclose(log.duration, 0.01)


# -- step by step ---------------------------------------------------------------


def test_stepping_by_hand_is_the_same_run(model, q0):
    """Start + step() in the caller's loop (and advance_to) give run()'s log.

    run() is built on step(): the logs agree bit for bit, whether the caller
    steps every control period itself, advances to a time, or mixes both.
    """
    dist = SinusoidalDisturbance(model, ["macro_joint"], 20.0, 1.0)
    reference = build_simulator(model, q0, disturbance=dist).run(q0, np.zeros(3), 0.3)
    by_hand = build_simulator(model, q0, disturbance=dist)
    by_hand.start(q0, np.zeros(3))
    while by_hand.t < 0.1 - 1e-12:
        by_hand.step()
    by_hand.advance_to(0.3)
    log = by_hand.log()
    assert log.steps == reference.steps == 300
    for name in ("q", "v", "a", "x", "tau", "tau_dist", "x_ref"):
        np.testing.assert_array_equal(log.arrays[name], reference.arrays[name])
    np.testing.assert_array_equal(log.q_final, reference.q_final)


def test_a_disturbance_given_to_step_replaces_the_scenarios(model, q0):
    """step(disturbance=tau) acts with tau instead of the simulator's own.

    The scenario's own torques, given by hand, reproduce the run; other
    torques change it.
    """
    dist = SinusoidalDisturbance(model, ["macro_joint"], 20.0, 1.0)
    reference = build_simulator(model, q0, disturbance=dist).run(q0, np.zeros(3), 0.2)
    quiet = build_simulator(model, q0)  # no disturbance of its own
    quiet.start(q0, np.zeros(3))
    for k in range(200):
        quiet.step(disturbance=dist.torque(k * DT))
    log = quiet.log()
    np.testing.assert_array_equal(log.q, reference.q)
    np.testing.assert_array_equal(log.tau_dist, reference.tau_dist)
    pushed = build_simulator(model, q0)
    pushed.start(q0, np.zeros(3))
    for _ in range(200):
        pushed.step(disturbance=[5.0, 0.0, 0.0])
    assert np.abs(pushed.log().q[-1, 0] - reference.q[-1, 0]) > 1e-4


def test_an_external_reference_moves_the_target_mid_run(model, q0):
    """ExternalReference.set moves the mini's target; the log records it."""
    simulator = build_simulator(model, q0)
    x0 = model.task_position(q0)
    target = ExternalReference(x0)
    simulator.controller.reference = target
    simulator.start(q0, np.zeros(3))
    simulator.advance_to(0.1)
    target.set(x0 + np.array([0.002, -0.001]))
    simulator.advance_to(1.0)
    log = simulator.log()
    np.testing.assert_array_equal(log.x_ref[log.t < 0.1 - 1e-12], np.tile(x0, (100, 1)))
    moved = x0 + np.array([0.002, -0.001])
    np.testing.assert_array_equal(log.x_ref[-1], moved)
    # eq. (7) without a decoupler: (s + 20)^2 has settled by 0.9 s to ~1e-7
    # of the move; what is left is the uncompensated reaction of the macro
    # the move shook (well under 1 % of the 2.2 mm)
    assert np.linalg.norm(log.x[-1] - moved) < 0.01 * np.linalg.norm(moved - x0)


def test_step_by_step_misuse_is_an_mmnn_error(model, q0):
    """Stepping before start, a torque of the wrong size, a bad reference."""
    simulator = build_simulator(model, q0)
    with pytest.raises(ConfigurationError, match="before stepping"):
        simulator.step()
    simulator.start(q0, np.zeros(3))
    with pytest.raises(InvalidParameter, match="mini reference"):
        simulator.controller.reference = ExternalReference([0.0, 0.0, 0.0])
    with pytest.raises(NonFiniteValue):
        ExternalReference([0.0, 0.0]).set([np.nan, 0.0])
    with pytest.raises(ShapeMismatch, match="disturbance"):
        simulator.step(disturbance=[1.0, 2.0])


# -- the mini's side: a privileged reference, and N environments ----------------


def test_a_privileged_reference_is_the_mini_side_and_is_handed_the_plant(model, q0):
    """The oracle wraps the mini's controller and runs as the mini's side.

    The simulator hands it the true plant before every tick: its logged NN
    at step k is the true coupling at the logged state (ideal sensors: the
    measured one) with a_macro the backward difference of the logged macro
    velocity, 0 at the first step (to 1e-14, as the oracle's own test).
    """
    reference = ConstantReference(model.task_position(q0))
    oracle = OracleDecoupler(mini_controller(model, reference), DT)
    dist = SinusoidalDisturbance(3, [0], 20.0, 1.0)
    simulator = build_simulator(model, q0, mini=oracle, disturbance=dist)
    assert simulator.controller is oracle
    log = simulator.run(q0, np.zeros(3), 0.2)
    assert log.steps == 200
    a_macro = np.zeros((log.steps, 1))
    a_macro[1:] = (log.v[1:, :1] - log.v[:-1, :1]) / DT
    for k in range(log.steps):
        np.testing.assert_allclose(
            log.correction[k],
            model.coupling_residual(log.q[k], log.v[k], a_macro[k]).total,
            rtol=1e-14,
            atol=1e-14,
            err_msg=f"step {k}",
        )
    assert np.abs(log.correction).max() > 1e-3  # the coupling is there to cancel


def test_one_environment_run_equals_its_row_of_a_stacked_batch():
    """A run alone (N = 1) and the same run stacked with two others (N = 3) agree.

    Realistic experiment A (noisy, late, quantised sensors; the controller's
    velocity estimates; the adaptive prediction-error decoupler) with three
    noise seeds, 0.3 s each: every logged array of each run is bit for bit
    the same alone and as one environment of the stacked simulator.
    """
    base = load_scenario("paper_a_realistic").with_duration(0.3)
    scenarios = [base.replace(seed=seed) for seed in (1, 2, 3)]
    alone = [build_experiment(s).run() for s in scenarios]
    experiments = [build_experiment(s) for s in scenarios]
    assert batch_groups(experiments) == [[0, 1, 2]]
    simulator, _ = stacked_simulator(experiments)
    assert simulator.n_env == 3 and len(simulator.parts) == 1  # one stacked side
    stacked = run_experiments(experiments)
    for seed, one, row in zip((1, 2, 3), alone, stacked, strict=True):
        assert isinstance(row, SimulationLog), row
        assert row.steps == one.steps == 300
        assert row.arrays.keys() == one.arrays.keys()
        for name, array in one.arrays.items():
            np.testing.assert_array_equal(
                row.arrays[name], array, err_msg=f"seed {seed}: {name}"
            )
        np.testing.assert_array_equal(row.q_final, one.q_final)
        np.testing.assert_array_equal(row.v_final, one.v_final)
        if one.weights is not None or row.weights is not None:
            np.testing.assert_array_equal(row.weights, one.weights)
    # the runs differ (their noise), so a mix-up of rows would show
    assert not np.array_equal(alone[0].x_meas, alone[1].x_meas)
    assert not np.array_equal(alone[1].tau, alone[2].tau)
