"""Controllers (:mod:`mmnn.controllers`): eq. (6), eq. (7)/(17), the oracle.

The controllers' algebra is checked against quantities computed
independently from the full model (which the controllers never see), at
seeded random states. Agreement is to 1e-10 relative: one 2x2 solve with a
condition number below ~1e2 (states keep |sin q3| >= 0.29) and a CRBA/RNEA
evaluation, each accurate to ~1e-14.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mmnn
from mmnn.baselines import OracleDecoupler
from mmnn.controllers import (
    ConstantReference,
    CosineBlendReference,
    MacroComputedTorqueController,
    MacroPDGravityController,
    MiniTaskSpaceController,
    NoDecoupler,
    assumption3_rate,
)
from mmnn.errors import ConfigurationError, InvalidParameter, SingularJacobian
from mmnn.model.planar import PLANAR_LENGTHS
from mmnn.sensors import Measurement
from mmnn.simulation import ArmPlant

KP, KD, LAM = 400.0, 40.0, 20.0  # mini gains [1/s^2], [1/s], [1/s]
M11_OWN = 20.0 / 3.0  # macro's own inertia m1 l1^2 / 3 [kg m^2]


def random_states(seed: int, n: int = 40):
    """Seeded states with |sin q3| >= 0.29 (mini well away from singular)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(n, 3))
    q[:, 2] = rng.choice([-1.0, 1.0], size=n) * rng.uniform(0.3, 2.8, size=n)
    v = rng.normal(0.0, 2.0, size=(n, 3))
    return q, v, rng


def measure(model, q, v, t=0.0) -> Measurement:
    """Ideal readings of the state (q, v)."""
    x, xd = model.task_state(q, v)
    return Measurement.from_arrays(t, q.copy(), v.copy(), x.copy(), xd.copy(), 1)


def mini_controller(model, reference, decoupler=None, **kwargs):
    return MiniTaskSpaceController(
        model.mini_knowledge(), KP, KD, LAM, reference, decoupler=decoupler, **kwargs
    )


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
        q, v = rng.normal(0.0, 0.2, size=1), rng.normal(0.0, 1.0, size=1)
        q_r, v_r, a_r = reference.evaluate(t)
        expected = M11_OWN * (a_r + 20.0 * (v_r - v) + 100.0 * (q_r - q))
        np.testing.assert_allclose(
            controller.compute_torque(t, q, v), expected, rtol=1e-14, atol=1e-12
        )


def test_macro_computed_torque_uses_a_fixed_inertia_when_given(model):
    """With inertia = 9 kg m^2 the torque is 9 (kp (q_r - q) - kd v)."""
    controller = MacroComputedTorqueController(
        model.macro_knowledge(), 100.0, 20.0, ConstantReference([0.1]), inertia=[[9.0]]
    )
    tau = controller.compute_torque(0.0, np.array([0.05]), np.array([-0.3]))
    np.testing.assert_allclose(tau, 9.0 * (100.0 * 0.05 + 20.0 * 0.3), rtol=1e-14)


def test_macro_pd_gravity_is_pd_plus_zero_gravity(model):
    """PD + own gravity: kp (q_r - q) + kd (v_r - v) for the planar macro."""
    controller = MacroPDGravityController(
        model.macro_knowledge(), 500.0, 50.0, ConstantReference([0.2])
    )
    tau = controller.compute_torque(1.0, np.array([0.1]), np.array([0.4]))
    np.testing.assert_allclose(tau, 500.0 * 0.1 - 50.0 * 0.4, rtol=1e-14)


# -- the mini's task-space law (eqs. 7, 9-12, 17) ----------------------------------


class _Reference:
    """A task reference with given position, velocity, acceleration."""

    def __init__(self, x_r, xd_r, xdd_r):
        self.values = (np.asarray(x_r), np.asarray(xd_r), np.asarray(xdd_r))
        self.size = self.values[0].size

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
        x = model.task_position(qi)
        x_r = x + rng.normal(0.0, 0.01, size=2)
        xd_r, xdd_r = rng.normal(0.0, 0.1, size=2), rng.normal(0.0, 1.0, size=2)
        controller = mini_controller(
            model, _Reference(x_r, xd_r, xdd_r), NoDecoupler(2)
        )
        meas = measure(model, qi, vi)
        tau = controller.compute_torque(meas).torque
        still = np.concatenate(([0.0], vi[1:]))
        m22 = model.mass_matrix(qi)[1:, 1:]
        c_tilde = model.nonlinear_effects(qi, still)[1:]
        qdd = np.linalg.solve(m22, tau - c_tilde)
        achieved = model.task_jacobian(qi)[
            :, 1:
        ] @ qdd + model.task_jacobian_dot_times_v(qi, still)
        a_des = xdd_r + KD * (xd_r - meas.xd) + KP * (x_r - meas.x)
        assert np.linalg.norm(achieved - a_des) <= 1e-10 * np.linalg.norm(a_des)


class _Spy:
    """A decoupler that records what the mini's law hands it."""

    task_dim = 2
    weights = None

    def __init__(self):
        self.seen = []

    def compute_correction(self, measurement, task):
        self.seen.append(task)
        return np.zeros(2)

    def reset(self):
        pass


def test_mini_controller_reports_the_errors_of_eqs_13_14(model):
    """E = x_r - x, its rate, e_v = rate + lam e (eq. 13) and a_des, as computed.

    The decoupler receives them (TaskErrors); the command returns e_v.
    """
    q, v, rng = random_states(23, n=5)
    for qi, vi in zip(q, v, strict=True):
        x_r = model.task_position(qi) + rng.normal(0.0, 0.01, size=2)
        xd_r, xdd_r = rng.normal(0.0, 0.1, size=2), rng.normal(0.0, 1.0, size=2)
        spy = _Spy()
        controller = mini_controller(model, _Reference(x_r, xd_r, xdd_r), spy)
        meas = measure(model, qi, vi)
        command = controller.compute_torque(meas)
        (task,) = spy.seen
        np.testing.assert_array_equal(task.error, x_r - meas.x)
        np.testing.assert_array_equal(task.error_rate, xd_r - meas.xd)
        expected = (xd_r - meas.xd) + LAM * (x_r - meas.x)
        np.testing.assert_allclose(
            task.filtered_error, expected, rtol=1e-15, atol=1e-15
        )
        np.testing.assert_array_equal(command.filtered_error, task.filtered_error)
        a_des = xdd_r + KD * (xd_r - meas.xd) + KP * (x_r - meas.x)
        np.testing.assert_allclose(
            task.desired_acceleration, a_des, rtol=1e-15, atol=1e-13
        )


def test_decoupler_output_enters_the_task_acceleration(model, q0):
    """A constant NN adds exactly NN to the achieved task acceleration (eq. 17)."""

    class Constant:
        task_dim = 2
        weights = None

        def compute_correction(self, measurement, task):
            return np.array([0.5, -0.25])

        def reset(self):
            pass

    v = np.array([0.0, 0.3, -0.2])
    reference = ConstantReference(model.task_position(q0) + np.array([0.01, 0.0]))
    meas = measure(model, q0, v)
    plain = mini_controller(model, reference).compute_torque(meas).torque
    shifted = mini_controller(model, reference, Constant()).compute_torque(meas).torque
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
        controller.compute_torque(measure(model, q, np.zeros(3)))
    err = info.value
    assert err.condition_number > 1e6
    assert err.limit == 1e6
    np.testing.assert_array_equal(err.q, q)
    assert "condition number" in str(err)
    assert "exceeds 1e+06" in str(err)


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
    meas = measure(model, q, np.zeros(3))
    if singular:
        with pytest.raises(SingularJacobian) as info:
            controller.compute_torque(meas)
        assert info.value.condition_number == pytest.approx(expected, rel=1e-6)
    else:
        command = controller.compute_torque(meas)
        assert command.condition_number == pytest.approx(expected, rel=1e-8)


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
        MiniTaskSpaceController(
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


# -- the oracle decoupler ------------------------------------------------------------


def test_oracle_returns_the_coupling_with_backward_difference_acceleration(model):
    """The oracle's NN is coupling_residual at a_macro = (v1[k] - v1[k-1]) / dt.

    At its first call (no previous velocity) the acceleration estimate is 0.
    """
    dt = 1e-3
    oracle = OracleDecoupler(2, dt)
    oracle.observe_plant(ArmPlant(model), None)
    q, v, _ = random_states(24, n=6)
    previous = None
    for qi, vi in zip(q, v, strict=True):
        meas = measure(model, qi, vi)
        nn = oracle.compute_correction(meas, None)
        a_macro = [0.0] if previous is None else (vi[:1] - previous) / dt
        np.testing.assert_allclose(
            nn, model.coupling_residual(qi, vi, a_macro).total, rtol=1e-14, atol=1e-14
        )
        previous = vi[:1].copy()
    oracle.reset()
    meas = measure(model, q[0], v[0])
    np.testing.assert_allclose(
        oracle.compute_correction(meas, None),
        model.coupling_residual(q[0], v[0], [0.0]).total,
        rtol=1e-14,
        atol=1e-14,
    )


def test_oracle_without_the_plant_is_a_configuration_error(model, q0):
    """A privileged reference that was not given the plant says so."""
    oracle = OracleDecoupler(2, 1e-3)
    with pytest.raises(ConfigurationError, match="observers"):
        oracle.compute_correction(measure(model, q0, np.zeros(3)), None)


# -- references -----------------------------------------------------------------------


def test_cosine_blend_derivatives_match_central_differences():
    """Velocity and acceleration of the blend are d/dt of its position.

    Central differences with h = 1e-6 s: truncation h^2/6 |p'''| ~ 1e-12 *
    (pi/T)^3 |dp| and rounding eps |p| / h ~ 2e-10 (position), eps |v| / h
    (velocity); tolerances 1e-8 and 1e-7.
    """
    reference = CosineBlendReference([0.0, 1.0], [0.5, -1.0], duration=1.5, t_start=0.2)
    h = 1e-6
    for t in np.linspace(0.25, 1.65, 15):
        _, v, a = reference.evaluate(t)
        (p_plus, v_plus, _), (p_minus, v_minus, _) = (
            reference.evaluate(t + h),
            reference.evaluate(t - h),
        )
        np.testing.assert_allclose(v, (p_plus - p_minus) / (2 * h), rtol=0, atol=1e-8)
        np.testing.assert_allclose(a, (v_plus - v_minus) / (2 * h), rtol=0, atol=1e-7)
    np.testing.assert_array_equal(reference.evaluate(0.0)[0], [0.0, 1.0])
    np.testing.assert_allclose(reference.evaluate(2.0)[0], [0.5, -1.0], rtol=1e-15)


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
    x, xd = arm.task_state(q, v)
    meas = Measurement.from_arrays(0.0, q, v, x, xd, arm.n_macro)
    command = controller.compute_torque(meas)
    tau = command.torque
    terms = arm.mini_knowledge().evaluate(meas.q_macro, meas.q_mini, meas.v_mini)
    accel = np.linalg.solve(terms.mass_matrix, tau - terms.nonlinear_effects)
    return accel, terms, x, xd, command.condition_number


def test_redundant_mini_tracks_the_task_and_uses_the_null_space(redundant_arm):
    """J qdd + Jdot v = a_des exactly; the posture term changes qdd only in ker J."""
    arm = redundant_arm
    q = np.array([0.2, 0.3, 0.6, -1.2])
    v = np.array([0.0, 0.1, -0.2, 0.3])  # macro still: the mini's model is then exact
    x_r = arm.task_position(q) + np.array([0.002, -0.001])
    results = []
    for posture_kp in (0.0, 50.0):
        controller = MiniTaskSpaceController(
            arm.mini_knowledge(),
            400.0,
            40.0,
            20.0,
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
        results.append((accel, terms.jacobian))
    (a0, jac), (a1, _) = results
    assert np.linalg.norm(a1 - a0) > 1e-3  # the posture term acts...
    np.testing.assert_allclose(jac @ (a1 - a0), 0.0, atol=1e-10)  # ...in the null space


def test_damping_near_a_singularity_keeps_the_controller_finite(redundant_arm):
    """Folded-straight mini: undamped -> SingularJacobian; damped -> finite torque."""
    arm = redundant_arm
    q = np.array([0.0, 0.0, 0.0, 0.0])  # pitch_2 = 0 and the arm in the plane
    v = np.zeros(4)
    x_r = arm.task_position(q)
    x, xd = arm.task_state(q, v)
    meas = Measurement.from_arrays(0.0, q, v, x, xd, arm.n_macro)
    knowledge = arm.mini_knowledge()
    undamped = MiniTaskSpaceController(
        knowledge, 400.0, 40.0, 20.0, ConstantReference(x_r)
    )
    cond = np.linalg.cond(knowledge.task_jacobian(q[:1], q[1:]))
    if cond > undamped.condition_limit:
        with pytest.raises(SingularJacobian):
            undamped.compute_torque(meas)
    damped = MiniTaskSpaceController(
        knowledge,
        400.0,
        40.0,
        20.0,
        ConstantReference(x_r),
        damping=0.05,
        damping_threshold=0.05,
    )
    command = damped.compute_torque(meas)
    assert np.all(np.isfinite(command.torque))
    assert command.condition_number == pytest.approx(cond, rel=1e-6)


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
    """A decoupler returning a fixed NN (declaring the task's own size)."""

    weights = None

    def __init__(self, nn, task_dim=None):
        self.nn = np.asarray(nn, float)
        self.task_dim = self.nn.size if task_dim is None else task_dim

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
        controller.compute_torque(measure(model, q0, np.zeros(3)))


def test_reference_returning_the_wrong_shape_is_rejected_when_taken(model, q0):
    """A custom reference is checked once: its arrays must have its size."""
    from mmnn.errors import ShapeMismatch

    bad = _Reference(np.zeros(2), np.zeros(3), np.zeros(2))
    with pytest.raises(ShapeMismatch, match="mini reference velocity"):
        mini_controller(model, bad)
