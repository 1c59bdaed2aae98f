"""The full model (:mod:`mmnn.model.macro_mini`): physics, coupling, bad input.

Tolerances. Every quantity here is a short chain of O(10) floating-point
operations on numbers of order one (masses 1-20 kg, lengths 0.2-1 m), so two
independent computations agree to ~1e-13 relative; 1e-10 is used where a
linear solve with M (condition number up to ~1e4 for this arm) enters, which
leaves two orders of magnitude above that rounding and is still far below any
modelling mistake (a wrong mass, sign or frame is an O(1e-3..1) error).
Finite differences use h = 1e-6 with tolerances from the usual error bound
h^2/6 |f'''| (truncation) + eps |f| / h (rounding); see each test.
"""

from __future__ import annotations

import numpy as np
import pytest

from mmnn import MacroMiniModel
from mmnn.controllers import MiniTaskSpaceLaw
from mmnn.errors import (
    FrameNotFound,
    InvalidParameter,
    JointNotFound,
    MmnnError,
    ModelLoadError,
    NonFiniteValue,
    ShapeMismatch,
)
from mmnn.signals import Measurement

EPS = np.finfo(float).eps
#: Central-difference step [rad, or s along v].
FD_STEP = 1e-6
#: Reach of the canonical arm l1 + l2 + l3 [m]: the size of positions.
REACH = 1.5
#: Seeded random states per test.
N_STATES = 50
MACRO = ["macro_joint"]
MINI = ["mini_joint_1", "mini_joint_2"]


def random_states(seed: int, n: int = N_STATES):
    """Seeded states away from the mini's singularity.

    q1, q2 ~ U[-pi, pi] [rad]; q3 ~ +-U[0.3, 2.8] [rad] so that
    |sin q3| >= 0.29 and the mini Jacobian (det = l2 l3 sin q3) is well
    conditioned; v ~ N(0, 2^2) [rad/s].
    """
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(n, 3))
    q[:, 2] = rng.choice([-1.0, 1.0], size=n) * rng.uniform(0.3, 2.8, size=n)
    v = rng.normal(0.0, 2.0, size=(n, 3))
    return q, v, rng


def load(path, **kwargs) -> MacroMiniModel:
    """Load a URDF with the canonical joint split unless overridden."""
    options = {"macro_joints": MACRO, "mini_joints": MINI}
    options.update(kwargs)
    return MacroMiniModel.from_urdf(path, **options)


# -- mass matrix, kinematics, dynamics -----------------------------------------


def test_mass_matrix_is_symmetric_positive_definite(model):
    """M(q) is exactly symmetric and positive definite (Cholesky succeeds)."""
    q, _, _ = random_states(1)
    for qi in q:
        mass = model.mass_matrix(qi)
        np.testing.assert_array_equal(mass, mass.T)
        np.linalg.cholesky(mass)  # raises LinAlgError if not PD
        assert np.linalg.eigvalsh(mass).min() > 0.0, qi


def test_task_jacobian_matches_central_difference_of_task_position(model):
    """J(q) equals a central difference of the end-point position (h = 1e-6).

    Error bound: truncation h^2/6 |x'''| <= h^2/6 * reach ~ 3e-13 m/rad plus
    rounding ~ eps * reach / h ~ 3e-10 m/rad; tolerance 1e-8 m/rad.
    """
    q, _, _ = random_states(2)
    for qi in q:
        fd = np.empty((2, 3))
        for i in range(3):
            step = np.zeros(3)
            step[i] = FD_STEP
            fd[:, i] = (
                model.task_position(qi + step) - model.task_position(qi - step)
            ) / (2 * FD_STEP)
        np.testing.assert_allclose(model.task_jacobian(qi), fd, rtol=0, atol=1e-8)


def test_jacobian_dot_times_v_matches_central_difference_of_jacobian(model):
    """Jdot v equals (J(q + h v) - J(q - h v)) / 2h @ v, h = 1e-6 s.

    Along q(t) = q + t v, dJ/dt = (J(q + h v) - J(q - h v)) / 2h + O(h^2).
    Rounding: eps * reach / h * |v| ~ 3e-10 * |v| with |v| < 10 rad/s, i.e.
    < 3e-9 m/s^2 per entry; tolerance 1e-7 m/s^2.
    """
    q, v, _ = random_states(3)
    for qi, vi in zip(q, v, strict=True):
        jdot = (
            model.task_jacobian(qi + FD_STEP * vi)
            - model.task_jacobian(qi - FD_STEP * vi)
        ) / (2 * FD_STEP)
        np.testing.assert_allclose(
            model.task_jacobian_dot_times_v(qi, vi), jdot @ vi, rtol=0, atol=1e-7
        )


def test_task_state_velocity_is_jacobian_times_v(model):
    """task_state's velocity equals J(q) v, and its position task_position(q).

    Two Pinocchio paths (frame velocity of the forward pass vs the frame
    Jacobian) agree to rounding: 1e-12 * reach * |v|.
    """
    q, v, _ = random_states(4)
    for qi, vi in zip(q, v, strict=True):
        x, xd = model.task_state(qi, vi)
        tol = 1e-12 * REACH * max(np.linalg.norm(vi), 1.0)
        np.testing.assert_allclose(xd, model.task_jacobian(qi) @ vi, rtol=0, atol=tol)
        np.testing.assert_allclose(x, model.task_position(qi), rtol=0, atol=1e-15)


def test_task_position_is_the_end_effector_frame_translation(model):
    """The task position is the x, y of the end_effector frame's placement."""
    q, _, _ = random_states(5, n=10)
    for qi in q:
        _, translation = model.frame_placement(qi, "end_effector")
        np.testing.assert_array_equal(model.task_position(qi), translation[:2])


def test_forward_dynamics_satisfies_equation_of_motion(model):
    """ABA's a satisfies M a + nle = tau, and equals solve(M, tau - nle).

    Two independent checks of eq. (1): the residual of the equation of
    motion, relative to the size of its terms (1e-12), and CRBA + a dense
    solve against ABA (1e-10 relative: the solve loses up to cond(M) ~ 1e4
    times eps).
    """
    q, v, rng = random_states(6)
    tau = rng.normal(0.0, 10.0, size=q.shape)
    for qi, vi, ti in zip(q, v, tau, strict=True):
        mass = model.mass_matrix(qi)
        nle = model.nonlinear_effects(qi, vi)
        a = model.forward_dynamics(qi, vi, ti)
        size = np.linalg.norm(ti) + np.linalg.norm(nle) + np.linalg.norm(mass @ a)
        assert np.linalg.norm(mass @ a + nle - ti) <= 1e-12 * size
        solved = np.linalg.solve(mass, ti - nle)
        assert np.linalg.norm(a - solved) <= 1e-10 * np.linalg.norm(solved)


# -- the coupling residual (eqs. 5, 17, 20) -------------------------------------


class _FixedReference:
    """A task reference with given position, velocity and acceleration (one run)."""

    def __init__(self, x_r, xd_r, xdd_r):
        self.size = 2
        self.values = tuple(
            np.asarray(a, dtype=float)[None] for a in (x_r, xd_r, xdd_r)
        )

    def evaluate(self, t):
        return self.values


KP, KD, LAM = 400.0, 40.0, 20.0  # [1/s^2], [1/s], [1/s]: the paper's gains


def closed_loop_instant(model, q, v, tau_macro, x_r, xd_r, xdd_r, nn):
    """Apply eq. (17) at one instant; return the plant's true xdd and a_des."""
    x, xd = model.task_state(q, v)
    law = MiniTaskSpaceLaw(
        model.mini_knowledge(), KP, KD, LAM, _FixedReference(x_r, xd_r, xdd_r)
    )
    meas = Measurement.from_arrays(0.0, q, v, x, xd, 1)
    law.task_errors(meas)
    mini_tau = law.torque(np.asarray(nn, dtype=float)[None], meas)[0]
    tau = np.concatenate(([tau_macro], mini_tau))
    a = model.forward_dynamics(q, v, tau)  # ABA: the plant, eq. (1)
    xdd = model.task_jacobian(q) @ a + model.task_jacobian_dot_times_v(q, v)
    a_des = xdd_r + KD * (xd_r - xd) + KP * (x_r - x)
    return xdd, a_des, a


def test_coupling_residual_is_what_eq_17_leaves_uncancelled(model):
    """With eq. (17) applied, the true xdd equals a_des + NN - residual.total.

    The defining property of :meth:`coupling_residual`. For seeded states,
    macro torques, references and NN values: the end-point acceleration of
    the plant, J a + Jdot v with a from ABA, equals a_des + NN - r where r
    is evaluated at the macro acceleration that ABA produced. Relative
    tolerance 1e-9 of the largest term (the chain CRBA/RNEA/ABA and two
    2x2 solves with condition numbers <= ~1e2 loses ~1e-13).
    """
    q, v, rng = random_states(7)
    for qi, vi in zip(q, v, strict=True):
        tau_macro = rng.normal(0.0, 50.0)  # [N m]
        x = model.task_position(qi)
        x_r = x + rng.normal(0.0, 0.01, size=2)  # [m]
        xd_r, xdd_r = rng.normal(0.0, 0.1, size=2), rng.normal(0.0, 1.0, size=2)
        nn = rng.normal(0.0, 1.0, size=2)  # [m/s^2]
        xdd, a_des, a = closed_loop_instant(
            model, qi, vi, tau_macro, x_r, xd_r, xdd_r, nn
        )
        residual = model.coupling_residual(qi, vi, a[:1])
        scale = max(
            np.abs(xdd).max(), np.abs(a_des).max(), np.abs(residual.total).max()
        )
        np.testing.assert_allclose(
            xdd, a_des + nn - residual.total, rtol=0, atol=1e-9 * scale
        )
        np.testing.assert_array_equal(
            residual.total, residual.dynamic + residual.kinematic
        )


def test_coupling_residual_dynamic_term_is_eq_20_right_hand_side(model):
    """residual.dynamic = J2 M22^-1 (M21 a1 + Delta C), built by hand.

    M21 and C2 from the full model, M22, J2 and C~ from the mini's knowledge
    (eq. 20's right-hand side mapped to task space); 1e-10 relative.
    """
    q, v, rng = random_states(8)
    mini = model.mini_knowledge()
    for qi, vi in zip(q, v, strict=True):
        a1 = rng.normal(0.0, 5.0, size=1)  # [rad/s^2]
        terms = mini.evaluate(qi[:1], qi[1:], vi[1:])
        m21 = model.mass_matrix(qi)[1:, :1]
        delta_c = model.nonlinear_effects(qi, vi)[1:] - terms.nonlinear_effects
        expected = terms.jacobian @ np.linalg.solve(
            terms.mass_matrix, m21 @ a1 + delta_c
        )
        dynamic = model.coupling_residual(qi, vi, a1).dynamic
        assert np.linalg.norm(dynamic - expected) <= 1e-10 * max(
            np.linalg.norm(expected), 1e-3
        )


def test_coupling_residual_vanishes_when_the_macro_is_still(model):
    """With macro velocity and acceleration zero the residual is 0 (1e-12).

    Counter-checks that the test can fail: a macro acceleration alone, or a
    macro velocity alone, gives a residual far from zero.
    """
    q, v, _ = random_states(9)
    for qi, vi in zip(q, v, strict=True):
        still = vi.copy()
        still[0] = 0.0
        residual = model.coupling_residual(qi, still, [0.0])
        np.testing.assert_allclose(residual.total, 0.0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(residual.dynamic, 0.0, rtol=0, atol=1e-12)
        assert np.linalg.norm(model.coupling_residual(qi, still, [1.0]).total) > 1e-3
    moving = np.array([1.0, 0.0, 0.0])  # macro at 1 rad/s, mini still
    assert np.linalg.norm(model.coupling_residual(q[0], moving, [0.0]).total) > 1e-3


def test_coupling_rows_are_the_one_state_residual_and_flange_bit_for_bit(model):
    """The window analysis' rows equal the one-state methods exactly.

    :meth:`coupling_and_flange_rows` (many states, the arithmetic in
    compiled calls) against :meth:`coupling_residual` and
    :meth:`flange_position` at each state: equal, not just close, since
    both take the same Pinocchio terms through the same kernels.
    """
    q, v, rng = random_states(11)
    a = rng.normal(0.0, 5.0, size=(len(q), 1))
    coupling, flange = model.coupling_and_flange_rows(q, v, a)
    assert coupling.shape == (len(q), model.task_dim) and flange.shape == (len(q), 3)
    for k in range(len(q)):
        np.testing.assert_array_equal(
            coupling[k], model.coupling_residual(q[k], v[k], a[k]).total
        )
        np.testing.assert_array_equal(flange[k], model.flange_position(q[k]))
    assert np.ptp(flange, axis=0).max() > 0.1  # the flange moves with q1


# -- bad input -----------------------------------------------------------------


def test_missing_urdf_raises_model_load_error(tmp_path):
    """A missing file raises ModelLoadError naming the path and 'no such file'."""
    path = tmp_path / "nowhere.urdf"
    with pytest.raises(ModelLoadError) as info:
        load(path)
    assert "no such file" in str(info.value)
    assert "nowhere.urdf" in str(info.value)
    assert info.value.source == path


def test_malformed_xml_raises_model_load_error_keeping_the_cause(tmp_path):
    """Unbalanced tags raise ModelLoadError('malformed XML') from the parser's error."""
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='r'><link name='a'></robot>")
    with pytest.raises(ModelLoadError, match="malformed XML") as info:
        load(path)
    assert info.value.__cause__ is not None


def test_non_urdf_xml_raises_model_load_error(tmp_path):
    """Well-formed XML whose root is not <robot> is rejected by name."""
    path = tmp_path / "drawing.urdf"
    path.write_text("<svg><g/></svg>")
    with pytest.raises(ModelLoadError) as info:
        load(path)
    assert "root element is <svg>" in str(info.value)
    assert "expected <robot>" in str(info.value)


def test_urdf_pinocchio_cannot_read_raises_model_load_error(tmp_path):
    """A <robot> without links is wrapped: ModelLoadError from Pinocchio's error."""
    path = tmp_path / "nolinks.urdf"
    path.write_text("<robot name='r'></robot>")
    with pytest.raises(ModelLoadError, match="Pinocchio could not parse") as info:
        load(path)
    assert info.value.__cause__ is not None


def test_unknown_joint_raises_joint_not_found_listing_the_joints():
    """A misspelt joint raises JointNotFound; the message lists every joint."""
    with pytest.raises(JointNotFound) as info:
        load("planar_macro_mini.urdf", macro_joints=["macro"])
    message = str(info.value)
    assert "'macro'" in message
    for name in MACRO + MINI:
        assert name in message
    assert info.value.available == sorted(MACRO + MINI)


def test_unknown_end_effector_raises_frame_not_found_listing_the_frames(model):
    """An unknown task frame raises FrameNotFound listing the model's frames."""
    with pytest.raises(FrameNotFound) as info:
        load("planar_macro_mini.urdf", end_effector="tool0")
    message = str(info.value)
    assert "'tool0'" in message
    for frame in ("end_effector", "mini_link_2", "macro_link", "base_link"):
        assert frame in message
    assert set(info.value.available) == set(model.frame_names)


def test_frame_placement_of_unknown_frame_raises_frame_not_found(model, q0):
    """frame_placement with an unknown name raises FrameNotFound."""
    with pytest.raises(FrameNotFound, match="'tool0'"):
        model.frame_placement(q0, "tool0")


def test_continuous_joint_is_rejected(tmp_path, planar_urdf_text):
    """A 'continuous' joint (nq = 2, nv = 1) raises InvalidParameter naming it."""
    old = '<joint name="mini_joint_2" type="revolute">'
    assert old in planar_urdf_text
    path = tmp_path / "continuous.urdf"
    path.write_text(
        planar_urdf_text.replace(old, '<joint name="mini_joint_2" type="continuous">')
    )
    with pytest.raises(InvalidParameter) as info:
        load(path)
    assert "mini_joint_2" in str(info.value)
    assert "continuous" in str(info.value)


def test_task_dimension_above_mini_joints_is_rejected():
    """An xyz task on a 2-joint mini raises InvalidParameter (3 > 2)."""
    with pytest.raises(InvalidParameter) as info:
        load("planar_macro_mini.urdf", task="xyz")
    assert "task dimension 3 exceeds the mini's 2 joint(s)" in str(info.value)


def test_unassigned_joint_is_rejected():
    """A movable joint that is neither macro nor mini nor locked is rejected."""
    with pytest.raises(InvalidParameter, match="mini_joint_2"):
        load("planar_macro_mini.urdf", mini_joints=["mini_joint_1"])


@pytest.mark.parametrize(
    ("method", "args", "name", "expected", "actual"),
    [
        ("mass_matrix", ([0.0, 0.1],), "q", (3,), (2,)),
        ("mass_matrix", ([[0.0, 0.1, 0.2]],), "q", (3,), (1, 3)),
        ("nonlinear_effects", ([0.0] * 3, [0.0] * 4), "v", (3,), (4,)),
        ("forward_dynamics", ([0.0] * 3, [0.0] * 3, [1.0, 2.0]), "tau", (3,), (2,)),
        ("task_state", ([0.0] * 2, [0.0] * 3), "q", (3,), (2,)),
        ("task_jacobian", ([0.0] * 5,), "q", (3,), (5,)),
        (
            "coupling_residual",
            ([0.0] * 3, [0.0] * 3, [0.0, 0.0]),
            "a_macro",
            (1,),
            (2,),
        ),
    ],
)
def test_wrong_shape_raises_shape_mismatch(model, method, args, name, expected, actual):
    """A wrongly shaped array raises ShapeMismatch naming it and both shapes."""
    with pytest.raises(ShapeMismatch) as info:
        getattr(model, method)(*args)
    assert (info.value.name, info.value.expected, info.value.actual) == (
        name,
        expected,
        actual,
    )
    assert f"{name} has shape {actual}, expected {expected}" in str(info.value)


@pytest.mark.parametrize(
    ("method", "args", "name"),
    [
        ("mass_matrix", ([0.0, np.nan, 0.0],), "q"),
        ("nonlinear_effects", ([0.0] * 3, [0.0, np.inf, 0.0]), "v"),
        ("forward_dynamics", ([0.0] * 3, [0.0] * 3, [np.nan, 0.0, 0.0]), "tau"),
        ("coupling_residual", ([0.0] * 3, [0.0] * 3, [np.nan]), "a_macro"),
    ],
)
def test_non_finite_input_raises_non_finite_value(model, method, args, name):
    """NaN or infinity in an input raises NonFiniteValue naming the array."""
    with pytest.raises(NonFiniteValue) as info:
        getattr(model, method)(*args)
    assert info.value.name == name
    assert f"{name} holds non-finite values" in str(info.value)


def test_non_numeric_input_raises_invalid_parameter(model):
    """Strings for q raise InvalidParameter (an MmnnError), not numpy's error."""
    with pytest.raises(InvalidParameter, match="expected an array of numbers"):
        model.mass_matrix(["a", "b", "c"])


def test_joint_index_of_unknown_joint_raises_joint_not_found(model):
    """joint_index maps names to state indices; an unknown name lists the joints."""
    assert [model.joint_index(name) for name in MACRO + MINI] == [0, 1, 2]
    with pytest.raises(JointNotFound, match="available: macro_joint, mini_joint_1"):
        model.joint_index("elbow")


def test_every_error_the_model_raises_is_caught_as_an_mmnn_error(model, tmp_path):
    """Each misuse of the model API ends in its own MmnnError subclass.

    One ``except MmnnError`` catches them all: a missing URDF, an unknown
    joint or frame, a non-numeric, wrongly sized or non-finite q.
    """
    misuses = {
        ModelLoadError: lambda: MacroMiniModel.from_urdf(
            tmp_path / "missing.urdf", ["macro_joint"], ["mini_joint_1", "mini_joint_2"]
        ),
        JointNotFound: lambda: model.joint_index("elbow"),
        FrameNotFound: lambda: model.frame_placement([0.0, 0.6, -1.2], "tool0"),
        InvalidParameter: lambda: model.mass_matrix(["a", "b", "c"]),
        ShapeMismatch: lambda: model.mass_matrix([0.0, 0.6]),
        NonFiniteValue: lambda: model.mass_matrix([0.0, float("nan"), -1.2]),
    }
    for error, misuse in misuses.items():
        with pytest.raises(MmnnError) as info:
            misuse()
        assert type(info.value) is error, (error, info.value)
