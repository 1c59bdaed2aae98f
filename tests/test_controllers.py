"""Controllers (:mod:`mmnn.controllers`): eq. (6), eq. (7)/(17), the oracle.

The controllers' algebra is checked against quantities computed
independently from the full model (which the controllers never see), at
seeded random states. Agreement is to 1e-10 relative: one 2x2 solve with a
condition number below ~1e2 (states keep |sin q3| >= 0.29) and a CRBA/RNEA
evaluation, each accurate to ~1e-14.

The mini's side is one object, :class:`mmnn.Controller` (processing of the
readings, the law :class:`MiniTaskSpaceLaw`, a decoupler); it is fed here
with ideal readings (the true joints and end-point, fresh, on time), so its
measurement is the true state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mmnn
from mmnn.baselines import OracleDecoupler, SensorLimitedFloor
from mmnn.controllers import (
    ConstantReference,
    Controller,
    CosineBlendReference,
    ExternalReference,
    MacroComputedTorqueController,
    MacroPDGravityController,
    MiniTaskSpaceLaw,
    NoDecoupler,
    ReadingProcessing,
    assumption3_rate,
)
from mmnn.errors import ConfigurationError, InvalidParameter, SingularJacobian
from mmnn.interfaces import PlantSnapshot
from mmnn.model.planar import PLANAR_LENGTHS
from mmnn.signals import Measurement, Readings
from mmnn.simulation import ArmPlant
from mmnn.stacking import stack_pieces

KP, KD, LAM = 400.0, 40.0, 20.0  # mini gains [1/s^2], [1/s], [1/s]
M11_OWN = 20.0 / 3.0  # macro's own inertia m1 l1^2 / 3 [kg m^2]
DT = 1e-3  # control period [s]


def random_states(seed: int, n: int = 40):
    """Seeded states with |sin q3| >= 0.29 (mini well away from singular)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(n, 3))
    q[:, 2] = rng.choice([-1.0, 1.0], size=n) * rng.uniform(0.3, 2.8, size=n)
    v = rng.normal(0.0, 2.0, size=(n, 3))
    return q, v, rng


def task_state(model, q, v):
    """The true end-point position and velocity at (q, v), copies."""
    x, xd = model.task_state(q, v)
    return x.copy(), xd.copy()


def measure(model, q, v, t=0.0) -> Measurement:
    """A one-environment measurement of the true state (q, v)."""
    x, xd = task_state(model, q, v)
    return Measurement.from_arrays(t, q, v, x, xd, model.n_macro)


def deliver(readings: Readings, model, q, v, t=0.0, e=0) -> Readings:
    """Ideal hardware: environment ``e``'s true joints and end-point, fresh at t."""
    nm = model.n_macro
    x, xd = task_state(model, q, v)
    for channel, parts in (
        (readings.macro_joints, (q[:nm], v[:nm])),
        (readings.mini_joints, (q[nm:], v[nm:])),
        (readings.end_point, (x, xd)),
    ):
        channel.value[e] = np.concatenate(parts)
        channel.t[e] = t
        channel.fresh[e] = True
    return readings


def ideal_processing(model, dt=DT) -> ReadingProcessing:
    """The controller's processing of ideal readings: every velocity sent."""
    return ReadingProcessing(model.n_macro, model.n_mini, model.task_dim, dt)


def mini_law(model, reference, **kwargs) -> MiniTaskSpaceLaw:
    return MiniTaskSpaceLaw(model.mini_knowledge(), KP, KD, LAM, reference, **kwargs)


def mini_controller(model, reference, decoupler=None, **kwargs) -> Controller:
    """The mini's controller (eq. 17) on ideal readings."""
    return Controller(
        ideal_processing(model), mini_law(model, reference, **kwargs), decoupler
    )


def tick(controller, model, q, v, t=0.0, strict=True) -> np.ndarray:
    """One tick of ``controller`` on ideal readings of (q, v); a copy of its torque."""
    readings = deliver(controller.readings(), model, q, v, t)
    return np.array(controller.tick(t, readings, strict=strict))


# -- the macro's closed controller (eq. 6) ----------------------------------------


def test_macro_computed_torque_is_eq_6(model):
    """tau1 = m11~ (a_r + kd (v_r - v) + kp (q_r - q)), by hand, mid-move.

    m11~ = 20/3 kg m^2 (own link only); no gravity term for the planar
    macro. The reference is a cosine blend so that v_r and a_r are non-zero.
    """
    reference = CosineBlendReference([0.0], [0.4], duration=2.0, t_start=0.5)
    controller = MacroComputedTorqueController(
        model.macro_knowledge(), kp=100.0, kd=20.0, reference=reference
    )
    rng = np.random.default_rng(21)
    for t in (0.0, 0.7, 1.3, 2.4, 3.0):
        q, v = rng.normal(0.0, 0.2, size=(1, 1)), rng.normal(0.0, 1.0, size=(1, 1))
        q_r, v_r, a_r = reference.evaluate(t)
        expected = M11_OWN * (a_r + 20.0 * (v_r - v) + 100.0 * (q_r - q))
        tau = controller.compute_torque(t, q, v)
        assert tau.shape == (1, 1)
        np.testing.assert_allclose(tau, expected, rtol=1e-14, atol=1e-12)


def test_macro_computed_torque_uses_a_fixed_inertia_when_given(model):
    """With inertia = 9 kg m^2 the torque is 9 (kp (q_r - q) - kd v)."""
    controller = MacroComputedTorqueController(
        model.macro_knowledge(), 100.0, 20.0, ConstantReference([0.1]), inertia=[[9.0]]
    )
    tau = controller.compute_torque(0.0, np.array([[0.05]]), np.array([[-0.3]]))
    np.testing.assert_allclose(tau, [[9.0 * (100.0 * 0.05 + 20.0 * 0.3)]], rtol=1e-14)


def test_macro_pd_gravity_is_pd_plus_zero_gravity(model):
    """PD + own gravity: kp (q_r - q) + kd (v_r - v) for the planar macro."""
    controller = MacroPDGravityController(
        model.macro_knowledge(), 500.0, 50.0, ConstantReference([0.2])
    )
    tau = controller.compute_torque(1.0, np.array([[0.1]]), np.array([[0.4]]))
    np.testing.assert_allclose(tau, [[500.0 * 0.1 - 50.0 * 0.4]], rtol=1e-14)


@pytest.mark.parametrize(
    "cls", [MacroPDGravityController, MacroComputedTorqueController]
)
def test_macro_feedback_gains_are_the_laws_derivatives(cls):
    """K, D of feedback_gains against central differences of compute_torque (UR5).

    h = 1e-6 [rad, rad/s]; the gravity term's gradient (by differences of
    the macro's own gravity) is added back, as feedback_gains leaves it out.
    """
    arm = mmnn.assemble("ur5", "mini_spatial_3dof.urdf", "tool0", task="xyz")
    own = arm.macro_knowledge()
    q = np.array([0.3, -1.2, 1.6, -1.9, -1.57, 0.4])
    kp = [4000.0, 6500.0, 2200.0, 600.0, 600.0, 100.0]
    kd = [100.0, 180.0, 60.0, 20.0, 20.0, 3.0]
    if cls is MacroComputedTorqueController:
        kp, kd = [100.0] * 6, [20.0] * 6  # [1/s^2], [1/s]
    controller = cls(own, kp, kd, ConstantReference(q))
    stiffness, damping = controller.feedback_gains(q)
    h, n = 1e-6, 6

    def torque(dq, dv):
        return controller.compute_torque(0.0, (q + dq)[None], dv[None])[0].copy()

    zero = np.zeros(n)
    dtau_dq = np.column_stack(
        [(torque(h * e, zero) - torque(-h * e, zero)) / (2 * h) for e in np.eye(n)]
    )
    dtau_dv = np.column_stack(
        [(torque(zero, h * e) - torque(zero, -h * e)) / (2 * h) for e in np.eye(n)]
    )
    dg_dq = np.column_stack(
        [(own.gravity(q + h * e) - own.gravity(q - h * e)) / (2 * h) for e in np.eye(n)]
    )
    scale = np.abs(stiffness).max()
    np.testing.assert_allclose(-dtau_dq + dg_dq, stiffness, atol=1e-5 * scale)
    np.testing.assert_allclose(-dtau_dv, damping, atol=1e-5 * np.abs(damping).max())


def test_stacked_macro_controller_steps_each_environment_as_alone(model):
    """Three macro controllers stacked: each row is that one's torque, bit for bit."""
    rng = np.random.default_rng(31)
    singles = [
        MacroComputedTorqueController(
            model.macro_knowledge(),
            kp,
            20.0,
            CosineBlendReference([0.0], [goal], duration=2.0, t_start=0.1),
        )
        for kp, goal in ((100.0, 0.4), (150.0, -0.2), (80.0, 0.1))
    ]
    q, v = rng.normal(0.0, 0.2, size=(3, 1)), rng.normal(0.0, 1.0, size=(3, 1))
    alone = [
        c.compute_torque(0.8, q[e : e + 1], v[e : e + 1]).copy()
        for e, c in enumerate(singles)
    ]
    stacked = stack_pieces(singles)
    assert stacked.n_env == 3
    np.testing.assert_array_equal(stacked.compute_torque(0.8, q, v), np.vstack(alone))


# -- the mini's task-space law (eqs. 7, 9-12, 17) ----------------------------------


class _Reference:
    """A task reference with given position, velocity, acceleration (one env)."""

    def __init__(self, x_r, xd_r, xdd_r):
        self.values = tuple(
            np.asarray(a, dtype=float)[None] for a in (x_r, xd_r, xdd_r)
        )
        self.size = self.values[0].shape[1]

    def evaluate(self, t):
        return self.values


def test_mini_law_gives_the_commanded_task_acceleration_on_its_own_model(model):
    """Eq. (7) with NoDecoupler: J2 qdd + Jdot v = a_des (eqs. 9-10).

    qdd = M22^-1 (tau - C~) is the mini's response on its own model, eq.
    (3) (macro still); M22, C~, J2 and Jdot v are taken from the *full*
    model with v_macro = 0, independently of the controller's MiniModel.
    """
    q, v, rng = random_states(22)
    for qi, vi in zip(q, v, strict=True):
        x, xd = task_state(model, qi, vi)
        x_r = x + rng.normal(0.0, 0.01, size=2)
        xd_r, xdd_r = rng.normal(0.0, 0.1, size=2), rng.normal(0.0, 1.0, size=2)
        controller = mini_controller(
            model, _Reference(x_r, xd_r, xdd_r), NoDecoupler(2)
        )
        tau = tick(controller, model, qi, vi)
        assert tau.shape == (2,)
        still = np.concatenate(([0.0], vi[1:]))
        m22 = model.mass_matrix(qi)[1:, 1:]
        c_tilde = model.nonlinear_effects(qi, still)[1:]
        qdd = np.linalg.solve(m22, tau - c_tilde)
        achieved = model.task_jacobian(qi)[
            :, 1:
        ] @ qdd + model.task_jacobian_dot_times_v(qi, still)
        a_des = xdd_r + KD * (xd_r - xd) + KP * (x_r - x)
        assert np.linalg.norm(achieved - a_des) <= 1e-10 * np.linalg.norm(a_des)


class _Spy:
    """A decoupler that records what the mini's law hands it."""

    task_dim = 2
    weights = None

    def __init__(self):
        self.seen = []

    def compute_correction(self, measurement, task):
        self.seen.append(task)
        return np.zeros((1, 2))

    def reset(self):
        pass


def test_mini_controller_reports_the_errors_of_eqs_13_14(model):
    """E = x_r - x, its rate, e_v = rate + lam e (eq. 13) and a_des, as computed.

    The decoupler receives them (TaskErrors, one row per environment); the
    controller reports e_v.
    """
    q, v, rng = random_states(23, n=5)
    for qi, vi in zip(q, v, strict=True):
        x, xd = task_state(model, qi, vi)
        x_r = x + rng.normal(0.0, 0.01, size=2)
        xd_r, xdd_r = rng.normal(0.0, 0.1, size=2), rng.normal(0.0, 1.0, size=2)
        spy = _Spy()
        controller = mini_controller(model, _Reference(x_r, xd_r, xdd_r), spy)
        tick(controller, model, qi, vi)
        (task,) = spy.seen
        np.testing.assert_array_equal(task.error, [x_r - x])
        np.testing.assert_array_equal(task.error_rate, [xd_r - xd])
        expected = (xd_r - xd) + LAM * (x_r - x)
        np.testing.assert_allclose(
            task.filtered_error, [expected], rtol=1e-15, atol=1e-15
        )
        np.testing.assert_array_equal(controller.filtered_error, task.filtered_error)
        a_des = xdd_r + KD * (xd_r - xd) + KP * (x_r - x)
        np.testing.assert_allclose(
            task.desired_acceleration, [a_des], rtol=1e-15, atol=1e-13
        )


def test_decoupler_output_enters_the_task_acceleration(model, q0):
    """A constant NN adds exactly NN to the achieved task acceleration (eq. 17)."""

    class Constant:
        task_dim = 2
        weights = None

        def compute_correction(self, measurement, task):
            return np.array([[0.5, -0.25]])

        def reset(self):
            pass

    v = np.array([0.0, 0.3, -0.2])
    reference = ConstantReference(model.task_position(q0) + np.array([0.01, 0.0]))
    plain = tick(mini_controller(model, reference), model, q0, v)
    shifted_controller = mini_controller(model, reference, Constant())
    shifted = tick(shifted_controller, model, q0, v)
    np.testing.assert_array_equal(shifted_controller.correction, [[0.5, -0.25]])
    m22 = model.mass_matrix(q0)[1:, 1:]
    j2 = model.task_jacobian(q0)[:, 1:]
    delta = j2 @ np.linalg.solve(m22, shifted - plain)
    np.testing.assert_allclose(delta, [0.5, -0.25], rtol=1e-10)


def test_stretched_mini_is_singular(model):
    """At q_mini = (0.6, 0.0) det J2 = l2 l3 sin q3 = 0 (to rounding)."""
    _, l2, l3 = PLANAR_LENGTHS
    j2 = model.task_jacobian([0.3, 0.6, 0.0])[:, 1:]
    assert abs(np.linalg.det(j2)) <= 10 * np.finfo(float).eps * (l2 + l3) ** 2
    assert np.linalg.cond(j2) > 1e15
    # and the formula holds where it is not zero: det J2 = l2 l3 sin q3
    j2 = model.task_jacobian([0.3, 0.6, -1.2])[:, 1:]
    assert np.linalg.det(j2) == pytest.approx(l2 * l3 * math.sin(-1.2), rel=1e-12)


def test_singular_jacobian_raises_with_the_condition_number(model):
    """At the stretched mini the controller raises SingularJacobian.

    The error carries the condition number (> the 1e6 limit) and the
    configuration, and the message names both.
    """
    q = np.array([0.3, 0.6, 0.0])
    controller = mini_controller(model, ConstantReference(model.task_position(q)))
    with pytest.raises(SingularJacobian) as info:
        tick(controller, model, q, np.zeros(3))
    err = info.value
    assert err.condition_number > 1e6
    assert err.limit == 1e6
    np.testing.assert_array_equal(err.q, q)
    assert "condition number" in str(err)
    assert "exceeds 1e+06" in str(err)


def test_singular_law_reports_the_environment_and_its_error(model):
    """The law itself does not raise: singular() names the environment.

    Its singular_error is the SingularJacobian a strict tick raises; the
    controller's non-strict tick (what the simulator runs) returns and
    reports the environment with the same error.
    """
    q = np.array([0.3, 0.6, 0.0])
    law = mini_law(model, ConstantReference(model.task_position(q)))
    meas = measure(model, q, np.zeros(3))
    law.task_errors(meas)
    assert law.torque(np.zeros((1, 2)), meas).shape == (1, 2)
    np.testing.assert_array_equal(law.singular(), [True])
    assert law.n_singular == 1 and law.condition[0] > 1e6
    err = law.singular_error(0, meas)
    assert isinstance(err, SingularJacobian) and err.condition_number > 1e6
    np.testing.assert_array_equal(err.q, q)

    controller = mini_controller(model, ConstantReference(model.task_position(q)))
    assert tick(controller, model, q, np.zeros(3), strict=False).shape == (2,)
    np.testing.assert_array_equal(controller.singular(), [True])
    assert controller.n_singular == 1
    assert controller.singular_error(0).condition_number == err.condition_number
    with pytest.raises(SingularJacobian) as info:
        tick(controller, model, q, np.zeros(3))
    assert info.value.condition_number == err.condition_number


@pytest.mark.parametrize("q3", [0.0, 1e-8])
def test_singular_jacobian_gives_nan_torques(model, q3):
    """Past the condition limit the law's torques are NaN, never a finite command.

    The documented contract of MiniTaskSpaceLaw.torque / singular(): "a
    singular Jacobian gives NaN torques". Checked with a 1 cm task error,
    so that a finite command would be the ill-conditioned solve's (huge or
    meaningless) torque, on the law and on the controller's non-strict tick.
    """
    q = np.array([0.3, 0.6, q3])
    reference = ConstantReference(model.task_position(q) + np.array([0.01, 0.0]))
    law = mini_law(model, reference)
    meas = measure(model, q, np.zeros(3))
    law.task_errors(meas)
    tau = law.torque(np.zeros((1, 2)), meas)
    np.testing.assert_array_equal(law.singular(), [True])
    assert np.all(np.isnan(tau)), tau
    controller = mini_controller(model, reference)
    torque = tick(controller, model, q, np.zeros(3), strict=False)
    assert np.all(np.isnan(torque)), torque


@pytest.mark.parametrize(
    ("q3", "singular"), [(1e-8, True), (1e-7, True), (1e-3, False), (-1.2, False)]
)
def test_singular_jacobian_is_raised_exactly_past_the_condition_limit(
    model, q3, singular
):
    """SingularJacobian is raised iff cond(J2) > condition_limit (1e6).

    cond(J2) ~ |J2|_F^2 / |det J2| ~ 0.3 / (0.06 |q3|): about 5e8 at 1e-8,
    5e7 at 1e-7, 5e3 at 1e-3. The controller's condition number equals
    numpy's 2-norm condition number to 1e-8 relative (the closed-form 2x2
    singular values lose ~eps cond).
    """
    q = np.array([0.0, 0.6, q3])
    j2 = model.task_jacobian(q)[:, 1:]
    expected = np.linalg.cond(j2, 2)
    assert bool(expected > 1e6) is singular
    controller = mini_controller(model, ConstantReference(model.task_position(q)))
    if singular:
        with pytest.raises(SingularJacobian) as info:
            tick(controller, model, q, np.zeros(3))
        assert info.value.condition_number == pytest.approx(expected, rel=1e-6)
    else:
        tau = tick(controller, model, q, np.zeros(3))
        assert np.all(np.isfinite(tau))
        assert controller.condition[0] == pytest.approx(expected, rel=1e-8)
    np.testing.assert_array_equal(controller.singular(), [singular])


def test_assumption3_rate_of_the_paper_gains():
    """The paper's gains 400, 40, 20: lam^2 - kd lam + kp = 0 and Q = kd - lam = 20."""
    assert assumption3_rate(400.0, 40.0, 20.0) == 20.0


def test_assumption3_rate_rejects_lambda_off_the_root():
    """A lambda off the root, 10 (100 - 400 + 400 != 0), raises InvalidParameter."""
    with pytest.raises(InvalidParameter) as info:
        assumption3_rate(400.0, 40.0, 10.0)
    assert info.value.name == "lam"
    assert "lam^2 - kd lam + kp = 0" in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kp": 0.0}, "mini kp"),
        ({"kp": -400.0}, "mini kp"),
        ({"kd": 0.0}, "mini kd"),
        ({"kd": [40.0, -1.0]}, "mini kd"),
        ({"lam": 0.0}, "mini lam"),
        ({"condition_limit": 0.0}, "condition_limit"),
        ({"damping": -0.1}, "damping"),
    ],
)
def test_invalid_mini_gains_raise_invalid_parameter(model, q0, kwargs, name):
    """Gains <= 0 (or negative damping) raise InvalidParameter naming the gain."""
    gains = {"kp": KP, "kd": KD, "lam": LAM}
    extra = {k: v for k, v in kwargs.items() if k not in gains}
    gains.update({k: v for k, v in kwargs.items() if k in gains})
    with pytest.raises(InvalidParameter) as info:
        MiniTaskSpaceLaw(
            model.mini_knowledge(),
            reference=ConstantReference(model.task_position(q0)),
            **gains,
            **extra,
        )
    assert info.value.name == name


@pytest.mark.parametrize(
    "cls", [MacroComputedTorqueController, MacroPDGravityController]
)
@pytest.mark.parametrize(("kp", "kd"), [(0.0, 20.0), (100.0, -20.0)])
def test_invalid_macro_gains_raise_invalid_parameter(model, cls, kp, kd):
    """Macro gains <= 0 raise InvalidParameter."""
    with pytest.raises(InvalidParameter, match="must be finite and > 0"):
        cls(model.macro_knowledge(), kp, kd)


# -- the Controller: readings in, torques out --------------------------------------


def test_controller_tick_on_one_environment_is_the_law_on_its_measurement(model):
    """Controller.tick on one environment: (n_mini,) torques, the law's bit for bit.

    The law alone, evaluated on a measurement of the same true state, gives
    the same torques; the controller's measurement is the ideal readings,
    each path fresh with latency 0, and the readings are marked read.
    """
    q, v, rng = random_states(25, n=8)
    for k, (qi, vi) in enumerate(zip(q, v, strict=True)):
        t = k * DT
        x, xd = task_state(model, qi, vi)
        reference = _Reference(
            x + rng.normal(0.0, 0.01, 2), rng.normal(0.0, 0.1, 2), rng.normal(0.0, 1, 2)
        )
        controller = mini_controller(model, reference)
        readings = deliver(controller.readings(), model, qi, vi, t)
        tau = controller.tick(t, readings)
        assert tau.shape == (2,)
        assert np.shares_memory(tau, controller.torque)  # its own buffer
        law = mini_law(model, reference)
        meas = measure(model, qi, vi, t)
        law.task_errors(meas)
        np.testing.assert_array_equal(tau, law.torque(np.zeros((1, 2)), meas)[0])
        assert controller.condition[0] == law.condition[0]
        got = controller.measurement
        for name, value in (("q", qi), ("v", vi), ("x", x), ("xd", xd)):
            np.testing.assert_array_equal(getattr(got, name), [value], err_msg=name)
        assert got.t[0] == t
        np.testing.assert_array_equal(got.fresh[0, :3], True)
        np.testing.assert_array_equal(got.latency[0, :3], 0)
        np.testing.assert_array_equal(controller.correction, 0.0)
        for channel in readings.channels():
            assert not channel.fresh.any()


def test_stacked_controllers_tick_each_environment_as_alone(model):
    """Three controllers stacked: one tick gives (3, n_mini), each row bit for bit."""
    q, v, rng = random_states(26, n=3)
    targets = [
        task_state(model, qi, vi)[0] + rng.normal(0.0, 0.01, 2)
        for qi, vi in zip(q, v, strict=True)
    ]
    alone = [
        tick(mini_controller(model, ConstantReference(x_r)), model, qi, vi)
        for x_r, qi, vi in zip(targets, q, v, strict=True)
    ]
    stacked = stack_pieces(
        [mini_controller(model, ConstantReference(x_r)) for x_r in targets]
    )
    assert isinstance(stacked, Controller) and stacked.n_env == 3
    readings = stacked.readings()
    for e in range(3):
        deliver(readings, model, q[e], v[e], 0.0, e)
    tau = stacked.tick(0.0, readings)
    assert tau.shape == (3, 2)
    np.testing.assert_array_equal(tau, np.vstack(alone))


def test_a_new_reference_is_what_the_next_tick_tracks(model, q0):
    """Controller.reference = ...: the next tick is the law's torque for it.

    The torque returned (the controller's own buffer) is bit for bit the
    torque of a controller built with that reference, and differs from the
    old reference's (the target moved 1 cm).
    """
    x0 = model.task_position(q0)
    v = np.array([0.0, 0.3, -0.2])
    controller = mini_controller(model, ConstantReference(x0))
    before = tick(controller, model, q0, v)
    target = ExternalReference(x0)
    controller.reference = target
    assert controller.reference is target
    target.set(x0 + np.array([0.01, 0.0]))
    readings = deliver(controller.readings(), model, q0, v, DT)
    tau = controller.tick(DT, readings)
    expected = tick(
        mini_controller(model, ConstantReference(x0 + np.array([0.01, 0.0]))),
        model,
        q0,
        v,
        DT,
    )
    np.testing.assert_array_equal(controller.torque[0], expected)
    np.testing.assert_array_equal(tau, expected)
    assert np.abs(tau - before).max() > 1e-3


def test_controller_reset_returns_it_to_its_initial_state(model):
    """After reset() a controller repeats, bit for bit, what it did when new.

    The controller of the realistic experiment A (differenced mini joint
    velocities, the end-point's low-pass differentiator, the adaptive
    default decoupler: state in each) is ticked through 700 steps of a
    moving arm (its least squares learns from 0.5 s); a second pass
    without reset differs (the state is there), a pass after reset() and
    one of a new controller repeat the first exactly.
    """
    scenario = "paper_a_realistic"
    controller = Controller.from_scenario(scenario)
    q0 = np.array([0.0, 0.6, -1.2])
    steps = np.arange(700) * DT
    amplitude, omega = np.array([0.02, 0.01, -0.01]), 2 * np.pi * np.array([1, 2, 3])
    path = [
        (
            q0 + amplitude * np.sin(omega * t),
            amplitude * omega * np.cos(omega * t),
        )
        for t in steps
    ]

    def run(c):
        out = []
        for t, (q, v) in zip(steps, path, strict=True):
            readings = deliver(c.readings(), model, q, v, t)
            c.tick(t, readings)
            weights = None if c.weights is None else c.weights.copy()
            out.append((c.torque.copy(), c.correction.copy(), weights))
        return out

    def same(a, b):
        for (tau_a, nn_a, w_a), (tau_b, nn_b, w_b) in zip(a, b, strict=True):
            np.testing.assert_array_equal(tau_a, tau_b)
            np.testing.assert_array_equal(nn_a, nn_b)
            if w_a is not None or w_b is not None:
                np.testing.assert_array_equal(w_a, w_b)

    first = run(controller)
    assert first[-1][2] is not None and np.any(first[-1][2] != first[0][2])  # it learns
    again = run(controller)  # no reset: its estimates and weights carry on
    assert any(
        not np.array_equal(a[0], b[0]) for a, b in zip(first, again, strict=True)
    )
    controller.reset()
    same(first, run(controller))
    same(first, run(Controller.from_scenario(scenario)))


# -- the oracle decoupler ------------------------------------------------------------


def _observed(reference, model):
    """The oracle on the mini's controller, handed the true plant (one env)."""
    oracle = OracleDecoupler(mini_controller(model, reference), DT)
    plant = ArmPlant(model)
    x, xd = plant.task_state()
    snapshot = PlantSnapshot(
        0.0, plant.q, plant.v, x, xd, np.zeros((1, model.nv)), slice(0, 1)
    )
    oracle.observe_plant(plant.truth, snapshot)
    return oracle


def test_oracle_returns_the_coupling_with_backward_difference_acceleration(model):
    """The oracle's NN is coupling_residual at a_macro = (v1[k] - v1[k-1]) / dt.

    At its first call (no previous velocity) the acceleration estimate is 0,
    and again after reset(). Its torque is eq. (17) with that NN.
    """
    q, v, _ = random_states(24, n=6)
    reference = ConstantReference(model.task_position(q[0]))
    oracle = _observed(reference, model)
    law = mini_law(model, reference)
    previous = None
    for k, (qi, vi) in enumerate(zip(q, v, strict=True)):
        t = k * DT
        tau = oracle.tick(t, deliver(oracle.readings(), model, qi, vi, t))
        nn = oracle.correction
        a_macro = [0.0] if previous is None else (vi[:1] - previous) / DT
        np.testing.assert_allclose(
            nn[0],
            model.coupling_residual(qi, vi, a_macro).total,
            rtol=1e-14,
            atol=1e-14,
        )
        meas = measure(model, qi, vi, t)
        law.task_errors(meas)
        np.testing.assert_array_equal(tau, law.torque(nn, meas))
        previous = vi[:1].copy()
    oracle.reset()
    oracle.tick(0.0, deliver(oracle.readings(), model, q[0], v[0]))
    np.testing.assert_allclose(
        oracle.correction[0],
        model.coupling_residual(q[0], v[0], [0.0]).total,
        rtol=1e-14,
        atol=1e-14,
    )


@pytest.mark.parametrize("cls", [OracleDecoupler, SensorLimitedFloor])
def test_reference_without_the_plant_is_a_configuration_error(model, q0, cls):
    """A privileged reference that was not given the plant says so."""
    reference = cls(
        mini_controller(model, ConstantReference(model.task_position(q0))), DT
    )
    readings = deliver(reference.readings(), model, q0, np.zeros(3))
    with pytest.raises(ConfigurationError, match="observe_plant"):
        reference.tick(0.0, readings)


# -- references -----------------------------------------------------------------------


def test_cosine_blend_derivatives_match_central_differences():
    """Velocity and acceleration of the blend are d/dt of its position.

    Central differences with h = 1e-6 s: truncation h^2/6 |p'''| ~ 1e-12 *
    (pi/T)^3 |dp| and rounding eps |p| / h ~ 2e-10 (position), eps |v| / h
    (velocity); tolerances 1e-8 and 1e-7. Each array is one row (N = 1).
    """
    reference = CosineBlendReference([0.0, 1.0], [0.5, -1.0], duration=1.5, t_start=0.2)
    h = 1e-6
    for t in np.linspace(0.25, 1.65, 15):
        p, v, a = reference.evaluate(t)
        assert p.shape == v.shape == a.shape == (1, 2)
        (p_plus, v_plus, _), (p_minus, v_minus, _) = (
            reference.evaluate(t + h),
            reference.evaluate(t - h),
        )
        np.testing.assert_allclose(v, (p_plus - p_minus) / (2 * h), rtol=0, atol=1e-8)
        np.testing.assert_allclose(a, (v_plus - v_minus) / (2 * h), rtol=0, atol=1e-7)
    np.testing.assert_array_equal(reference.evaluate(0.0)[0], [[0.0, 1.0]])
    np.testing.assert_allclose(reference.evaluate(2.0)[0], [[0.5, -1.0]], rtol=1e-15)


def test_cosine_blend_rejects_a_non_finite_start_time():
    """t_start = NaN is invalid and raises InvalidParameter at construction."""
    with pytest.raises(InvalidParameter, match="t_start"):
        CosineBlendReference([0.0], [1.0], duration=1.0, t_start=float("nan"))


# -- a redundant mini: the 3-DOF spatial mini on a planar (x, y) task ----------


def _planar_macro_with_spatial_mini(tmp_path_factory, task: str):
    return mmnn.assemble(
        "macro_planar_1dof.urdf",
        "mini_spatial_3dof.urdf",
        "macro_link",
        mmnn.Placement(xyz=(1.0, 0.0, 0.0)),
        task=task,
        out_path=tmp_path_factory.mktemp(task) / "arm.urdf",
    )


@pytest.fixture(scope="module")
def redundant_arm(tmp_path_factory):
    """The planar macro carrying the 3-DOF spatial mini, task (x, y): n_mini > m."""
    return _planar_macro_with_spatial_mini(tmp_path_factory, "xy")


def _mini_accel(arm, controller, q, v):
    """Torque from the controller, then the mini's accelerations by its own model."""
    x, xd = task_state(arm, q, v)
    tau = tick(controller, arm, q, v)
    nm = arm.n_macro
    terms = arm.mini_knowledge().evaluate(q[:nm], q[nm:], v[nm:])
    accel = np.linalg.solve(terms.mass_matrix, tau - terms.nonlinear_effects)
    return accel, terms, x, xd, float(controller.condition[0])


def test_redundant_mini_tracks_the_task_and_uses_the_null_space(redundant_arm):
    """J qdd + Jdot v = a_des exactly; the posture term changes qdd only in ker J."""
    arm = redundant_arm
    q = np.array([0.2, 0.3, 0.6, -1.2])
    v = np.array([0.0, 0.1, -0.2, 0.3])  # macro still: the mini's model is then exact
    x_r = arm.task_position(q) + np.array([0.002, -0.001])
    results = []
    for posture_kp in (0.0, 50.0):
        controller = mini_controller(
            arm,
            ConstantReference(x_r),
            posture=np.zeros(3),
            posture_kp=posture_kp,
            posture_kd=5.0,
        )
        accel, terms, x, xd, _ = _mini_accel(arm, controller, q, v)
        a_des = 40.0 * (0.0 - xd) + 400.0 * (x_r - x)
        np.testing.assert_allclose(
            terms.jacobian @ accel + terms.jacobian_dot_times_v,
            a_des,
            rtol=0,
            atol=1e-10,
        )
        results.append((accel, terms.jacobian.copy()))
    (a0, jac), (a1, _) = results
    assert np.linalg.norm(a1 - a0) > 1e-3  # the posture term acts...
    np.testing.assert_allclose(jac @ (a1 - a0), 0.0, atol=1e-10)  # ...in the null space


def test_damping_near_a_singularity_keeps_the_controller_finite(redundant_arm):
    """Folded-straight mini: undamped -> SingularJacobian; damped -> finite torque."""
    arm = redundant_arm
    q = np.array([0.0, 0.0, 0.0, 0.0])  # pitch_2 = 0 and the arm in the plane
    v = np.zeros(4)
    x_r = arm.task_position(q)
    knowledge = arm.mini_knowledge()
    undamped = mini_controller(arm, ConstantReference(x_r))
    cond = np.linalg.cond(knowledge.task_jacobian(q[:1], q[1:]))
    if cond > undamped.law.condition_limit[0]:
        with pytest.raises(SingularJacobian):
            tick(undamped, arm, q, v)
    damped = mini_controller(
        arm, ConstantReference(x_r), damping=0.05, damping_threshold=0.05
    )
    tau = tick(damped, arm, q, v)
    assert np.all(np.isfinite(tau))
    assert damped.condition[0] == pytest.approx(cond, rel=1e-6)
    np.testing.assert_array_equal(damped.singular(), [False])


@pytest.fixture(scope="module")
def spatial_arm(tmp_path_factory):
    """The planar macro carrying the 3-DOF spatial mini, task (x, y, z): square 3x3."""
    return _planar_macro_with_spatial_mini(tmp_path_factory, "xyz")


def test_square_3x3_mini_law_gives_the_commanded_task_acceleration(spatial_arm):
    """Eq. (17) through the compiled 3x3 path: J qdd + Jdot v = a_des + NN.

    The elimination solve and the Jacobi condition number are checked
    against numpy: qdd from the mini's own model, the condition number
    against numpy.linalg.cond (1e-10 relative: conditions here stay below
    ~1e3, and both computations are backward stable).
    """
    arm = spatial_arm
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        q = np.concatenate(([rng.uniform(-3, 3)], rng.uniform(-2.5, 2.5, 3)))
        v = rng.normal(0.0, 1.0, 4)
        x = arm.task_position(q)
        x_r = x + rng.normal(0.0, 0.01, 3)
        xd_r, xdd_r = rng.normal(0.0, 0.1, 3), rng.normal(0.0, 1.0, 3)
        nn = rng.normal(0.0, 0.5, 3)
        controller = mini_controller(arm, _Reference(x_r, xd_r, xdd_r), _Constant(nn))
        assert controller.law.square
        terms = arm.mini_knowledge().evaluate(q[:1], q[1:], v[1:])
        cond = np.linalg.cond(terms.jacobian)
        if cond > 1e3:
            continue
        checked += 1
        accel, terms, x, xd, condition = _mini_accel(arm, controller, q, v)
        achieved = terms.jacobian @ accel + terms.jacobian_dot_times_v
        a_des = xdd_r + KD * (xd_r - xd) + KP * (x_r - x) + nn
        assert np.linalg.norm(achieved - a_des) <= 1e-10 * np.linalg.norm(a_des)
        assert condition == pytest.approx(cond, rel=1e-10)
    assert checked >= 20


class _Constant:
    """A decoupler returning a fixed NN (declaring the task's own size), one env."""

    weights = None

    def __init__(self, nn, task_dim=None):
        self.nn = np.asarray(nn, float)[None]
        self.task_dim = self.nn.shape[1] if task_dim is None else task_dim

    def compute_correction(self, measurement, task):
        return self.nn.copy()

    def reset(self):
        pass


def test_decoupler_output_of_the_wrong_size_raises_shape_mismatch(model, q0):
    """A custom decoupler's NN must have one entry per task axis."""
    from mmnn.errors import ShapeMismatch

    x = model.task_position(q0)
    controller = mini_controller(
        model, _Reference(x, np.zeros(2), np.zeros(2)), _Constant(np.zeros(3), 2)
    )
    with pytest.raises(ShapeMismatch, match="decoupler correction"):
        tick(controller, model, q0, np.zeros(3))


def test_reference_returning_the_wrong_shape_is_rejected_when_taken(model, q0):
    """A custom reference is checked once: its arrays must have its size."""
    from mmnn.errors import ShapeMismatch

    bad = _Reference(np.zeros(2), np.zeros(3), np.zeros(2))
    with pytest.raises(ShapeMismatch, match="mini reference velocity"):
        mini_law(model, bad)
