"""The closed-form planar 3R reference, alone and against Pinocchio.

Two independent computations of the same physics: :mod:`mmnn.reference`
(hand-derived, numpy only) and :class:`mmnn.MacroMiniModel` (Pinocchio's
CRBA, RNEA, ABA and frame kinematics on a URDF). They must agree to rounding
error, so the agreement tolerance is 1e-10 relative: every quantity is a
short sum of O(10) terms, each computed to a few ulps (eps = 2.2e-16) in both
codes, which leaves 1e-10 some five orders of magnitude above rounding yet
far below any modelling mistake (a wrong mass, COM or sign is an O(1e-3..1)
relative error).

Norm-relative comparisons use ``||a - b|| <= RTOL * max(||b||, floor)``. The
floor is 1e-3 of the size of the *terms* that make up the quantity (total
mass times reach squared for M, the velocity-product coefficients times
|v|^2 for the Coriolis torques, the reach for positions). It only takes
over when the value is a near-total cancellation of such terms, where
rounding error scales with the terms rather than with the result; there the
bound becomes 1e-13 times the term size, still ~450 eps. For the sampled
states every value lies above its floor (the closest, a Coriolis torque, at
twice it), so the checks are purely relative.
"""

from __future__ import annotations

import ast
import inspect
import math

import numpy as np
import pytest

from mmnn import MacroMiniModel
from mmnn.errors import InvalidParameter
from mmnn.model.loading import load_urdf_model
from mmnn.model.planar import PLANAR_LENGTHS, PLANAR_MASSES, PLANAR_URDF
from mmnn.reference import Planar3R, PlanarLink, canonical_links, planar_3r_urdf
from mmnn.reference import planar_3r as planar_3r_module

#: Reference-vs-Pinocchio agreement, norm-relative (see module docstring).
RTOL = 1e-10
#: Floor of the relative comparison, as a fraction of the quantity's term size.
FLOOR_FRACTION = 1e-3
#: Random states per arm.
N_STATES = 200
#: Seed of the random states (the same states for every arm).
STATE_SEED = 20240611
#: Seeds of the random link-parameter sets.
LINK_SEEDS = (101, 202, 303, 404, 505, 606)
#: Finite-difference step [rad, or s along v] (pink/mink use 1e-6).
FD_STEP = 1e-6

MACRO_JOINTS = ["macro_joint"]
MINI_JOINTS = ["mini_joint_1", "mini_joint_2"]


def random_links(seed: int) -> tuple[PlanarLink, PlanarLink, PlanarLink]:
    """Three seeded random links.

    l ~ U[0.1, 1.5] m; m log-uniform in [0.1, 30] kg (so mass ratios up to
    300 occur); COM ~ U[0.05, 0.95] l; izz ~ U[0.1, 2] times the slender-rod
    value m l^2 / 12.
    """
    rng = np.random.default_rng(seed)
    links = []
    for _ in range(3):
        length = rng.uniform(0.1, 1.5)
        mass = math.exp(rng.uniform(math.log(0.1), math.log(30.0)))
        com = rng.uniform(0.05, 0.95) * length
        izz = rng.uniform(0.1, 2.0) * mass * length**2 / 12.0
        links.append(PlanarLink(length=length, mass=mass, com=com, izz=izz))
    return tuple(links)


#: Every arm under test: the shipped URDF, the same links through
#: planar_3r_urdf, and the random link sets.
ARMS = {
    "shipped": canonical_links(),
    "canonical-generated": canonical_links(),
    **{f"random-{seed}": random_links(seed) for seed in LINK_SEEDS},
}


def random_states(n: int = N_STATES, seed: int = STATE_SEED):
    """Seeded states q, v, tau, each (n, 3).

    q ~ U[-pi, pi] [rad], v ~ N(0, 2^2) [rad/s], tau ~ N(0, 10^2) [N m].
    """
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(n, 3))
    v = rng.normal(0.0, 2.0, size=(n, 3))
    tau = rng.normal(0.0, 10.0, size=(n, 3))
    return q, v, tau


def reach(links) -> float:
    """Sum of the link lengths [m]: the size of the kinematic terms."""
    return sum(link.length for link in links)


def inertia_scale(links) -> float:
    """Total mass times reach squared [kg m^2]: the size of M's terms."""
    return sum(link.mass for link in links) * reach(links) ** 2


def coupling_scale(links) -> float:
    """Size of the velocity-product coefficients [kg m^2].

    The Coriolis/centrifugal torques are these coefficients times
    sin(angle) times products of joint rates:
    l1 (m2 |c2| + m3 l2) + m3 l1 |c3| + m3 l2 |c3|. Only a magnitude for the
    comparison floor, not the formula under test.
    """
    (l1, _, _, _), (l2, m2, c2, _), (_, m3, c3, _) = (
        (x.length, x.mass, x.com, x.izz) for x in links
    )
    return l1 * (m2 * abs(c2) + m3 * l2) + m3 * l1 * abs(c3) + m3 * l2 * abs(c3)


def relative_error(actual, expected, floor: float) -> float:
    """``||actual - expected|| / max(||expected||, floor)``."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    return float(
        np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), floor)
    )


def load(arm: str, tmp_path) -> MacroMiniModel:
    """Pinocchio model of an arm of ``ARMS`` (URDF written to ``tmp_path``)."""
    if arm == "shipped":
        path = PLANAR_URDF
    else:
        path = tmp_path / f"{arm}.urdf"
        path.write_text(planar_3r_urdf(ARMS[arm], name=arm))
    return MacroMiniModel.from_urdf(
        path,
        macro_joints=MACRO_JOINTS,
        mini_joints=MINI_JOINTS,
        end_effector="end_effector",
        task="xy",
    )


@pytest.fixture(params=list(ARMS))
def arm(request, tmp_path):
    """(Pinocchio model, closed-form reference, links) of one arm."""
    links = ARMS[request.param]
    return load(request.param, tmp_path), Planar3R(links), links


def worst(errors: list[float]) -> tuple[float, int]:
    """Largest error and the index of the state where it occurred."""
    index = int(np.argmax(errors))
    return errors[index], index


# -- reference vs Pinocchio ---------------------------------------------------


def test_mass_matrix_matches_crba(arm):
    """M(q) of the closed form equals Pinocchio's CRBA to 1e-10 relative."""
    model, ref, links = arm
    floor = FLOOR_FRACTION * inertia_scale(links)
    q, _, _ = random_states()
    errors = [
        relative_error(model.mass_matrix(qi), ref.mass_matrix(qi), floor) for qi in q
    ]
    error, i = worst(errors)
    assert error <= RTOL, f"relative error {error:.2e} at q = {q[i]}"


def test_nonlinear_effects_match_coriolis_vector(arm):
    """Pinocchio's nonlinear effects equal the closed-form C(q, v) v (1e-10).

    Pinocchio's value is RNEA at zero acceleration with gravity included;
    gravity is along -z and adds nothing about the z joints.
    """
    model, ref, links = arm
    q, v, _ = random_states()
    errors = [
        relative_error(
            model.nonlinear_effects(qi, vi),
            ref.coriolis_vector(qi, vi),
            FLOOR_FRACTION * coupling_scale(links) * (vi @ vi),
        )
        for qi, vi in zip(q, v, strict=True)
    ]
    error, i = worst(errors)
    assert error <= RTOL, f"relative error {error:.2e} at q = {q[i]}, v = {v[i]}"


def test_forward_dynamics_matches_aba(arm):
    """Pinocchio's ABA equals the closed-form M^-1 (tau - C v) to 1e-10."""
    model, ref, links = arm
    scale = inertia_scale(links)
    q, v, tau = random_states()
    errors = [
        relative_error(
            model.forward_dynamics(qi, vi, ti),
            ref.forward_dynamics(qi, vi, ti),
            # [rad/s^2]: the torque terms' size over the inertia terms' size.
            FLOOR_FRACTION * (np.linalg.norm(ti) + scale * (vi @ vi)) / scale,
        )
        for qi, vi, ti in zip(q, v, tau, strict=True)
    ]
    error, i = worst(errors)
    assert error <= RTOL, f"relative error {error:.2e} at q = {q[i]}, v = {v[i]}"


def test_end_point_matches_frame_placement(arm):
    """The end_effector frame's world x, y is the closed-form tip (1e-10)."""
    model, ref, links = arm
    floor = FLOOR_FRACTION * reach(links)
    q, _, _ = random_states()
    errors = [
        relative_error(model.task_position(qi), ref.end_point(qi), floor) for qi in q
    ]
    error, i = worst(errors)
    assert error <= RTOL, f"relative error {error:.2e} at q = {q[i]}"


def test_jacobian_matches_frame_jacobian(arm):
    """The world-aligned x, y rows of the frame Jacobian equal J(q) (1e-10)."""
    model, ref, links = arm
    floor = FLOOR_FRACTION * reach(links)
    q, _, _ = random_states()
    errors = [
        relative_error(model.task_jacobian(qi), ref.jacobian(qi), floor) for qi in q
    ]
    error, i = worst(errors)
    assert error <= RTOL, f"relative error {error:.2e} at q = {q[i]}"


def test_jacobian_dot_times_v_matches_classical_acceleration(arm):
    """The end_effector's classical acceleration at qdd = 0 is Jdot v (1e-10)."""
    model, ref, links = arm
    q, v, _ = random_states()
    errors = [
        relative_error(
            model.task_jacobian_dot_times_v(qi, vi),
            ref.jacobian_dot_times_v(qi, vi),
            FLOOR_FRACTION * reach(links) * (vi @ vi),
        )
        for qi, vi in zip(q, v, strict=True)
    ]
    error, i = worst(errors)
    assert error <= RTOL, f"relative error {error:.2e} at q = {q[i]}, v = {v[i]}"


def test_gravity_does_no_work_in_the_plane(arm):
    """Gravity is along -z and its torque about the z joints is zero.

    Pinocchio's gravity torque must vanish to rounding (1e-12 of
    m_total g reach), which is what lets the reference omit it.
    """
    model, _, links = arm
    gravity = model.gravity
    assert gravity[0] == 0.0 and gravity[1] == 0.0 and gravity[2] < 0.0
    scale = sum(link.mass for link in links) * abs(gravity[2]) * reach(links)  # [N m]
    q, _, _ = random_states()
    for qi in q:
        torque = model.nonlinear_effects(qi, np.zeros(3))
        assert np.linalg.norm(torque) <= 1e-12 * scale, torque


def test_generated_urdf_has_the_canonical_structure(tmp_path):
    """A generated URDF has the shipped arm's joints, limits and tip frame.

    Joints revolute about z with +-pi limits, named as in the shipped URDF,
    and an end_effector frame fixed at the tip of link 3.
    """
    model = load("random-101", tmp_path)
    shipped = load("shipped", tmp_path)
    assert model.joint_names == shipped.joint_names == tuple(MACRO_JOINTS + MINI_JOINTS)
    np.testing.assert_array_equal(model.lower_limits, -np.pi)
    np.testing.assert_array_equal(model.upper_limits, np.pi)
    links = ARMS["random-101"]
    rotation, position = model.frame_placement(np.zeros(3), "end_effector")
    np.testing.assert_array_equal(rotation, np.eye(3))
    np.testing.assert_allclose(position, [reach(links), 0.0, 0.0], rtol=0, atol=1e-15)


def test_canonical_links_match_shipped_urdf():
    """canonical_links() is what Pinocchio reads from the shipped URDF.

    Mass, COM, izz and joint offsets of urdf/planar_macro_mini.urdf, and the
    issue's values: l = (1.0, 0.3, 0.2) m, m = (20, 2, 1) kg, COM at
    mid-length, izz = m l^2 / 12.

    The URDF writes each number to 16-17 significant digits, so parsing is
    exact to 1 ulp; rtol = 1e-14 allows that and nothing else.
    """
    model, _ = load_urdf_model(PLANAR_URDF)
    links = canonical_links()
    np.testing.assert_allclose([x.length for x in links], PLANAR_LENGTHS, rtol=0)
    np.testing.assert_allclose([x.mass for x in links], PLANAR_MASSES, rtol=0)
    for link, joint in zip(links, MACRO_JOINTS + MINI_JOINTS, strict=True):
        assert link.com == link.length / 2.0
        assert link.izz == pytest.approx(link.mass * link.length**2 / 12.0, rel=1e-14)
        inertia = model.inertias[model.getJointId(joint)]
        assert inertia.mass == pytest.approx(link.mass, rel=1e-14)
        np.testing.assert_allclose(inertia.lever, [link.com, 0.0, 0.0], rtol=1e-14)
        assert inertia.inertia[2, 2] == pytest.approx(link.izz, rel=1e-14)
        # No products of inertia: z stays a principal axis, as the reference assumes.
        assert inertia.inertia[0, 2] == inertia.inertia[1, 2] == 0.0
    # Joint offsets: each mini joint sits at the tip of the previous link.
    for joint, previous in zip(MINI_JOINTS, links[:2], strict=True):
        offset = model.jointPlacements[model.getJointId(joint)].translation
        np.testing.assert_allclose(offset, [previous.length, 0.0, 0.0], rtol=1e-14)
    tip = model.frames[model.getFrameId("end_effector")].placement.translation
    np.testing.assert_allclose(tip, [links[2].length, 0.0, 0.0], rtol=1e-14)


# -- the reference alone ------------------------------------------------------


@pytest.mark.parametrize("name", list(ARMS)[1:])
def test_mass_matrix_is_symmetric_positive_definite(name):
    """M(q) is exactly symmetric and positive definite at every sampled q."""
    ref = Planar3R(ARMS[name])
    q, _, _ = random_states()
    for qi in q:
        mass = ref.mass_matrix(qi)
        np.testing.assert_array_equal(mass, mass.T)
        assert np.linalg.eigvalsh(mass).min() > 0.0, qi


@pytest.mark.parametrize("name", list(ARMS)[1:])
def test_mdot_minus_2c_is_skew_symmetric(name):
    """Mdot - 2C(q, v) is skew-symmetric (the passivity property).

    Mdot is a central difference along v, (M(q + h v) - M(q - h v)) / 2h with
    h = 1e-6 s. Its error is rounding, ~eps ||M|| / h ~ 2e-10 S, plus
    truncation, ~h^2 S |v|^3 / 6 ~ 2e-13 S |v|^3, with S the inertia scale;
    the tolerance 1e-8 S [kg m^2/s] is 25x above both for |v| < 10 rad/s,
    while an error in C shows at O(S |v|).
    """
    links = ARMS[name]
    ref = Planar3R(links)
    tolerance = 1e-8 * inertia_scale(links)
    q, v, _ = random_states()
    for qi, vi in zip(q, v, strict=True):
        mass_dot = (
            ref.mass_matrix(qi + FD_STEP * vi) - ref.mass_matrix(qi - FD_STEP * vi)
        ) / (2.0 * FD_STEP)
        s = mass_dot - 2.0 * ref.coriolis_matrix(qi, vi)
        assert np.linalg.norm(s + s.T) <= tolerance, (qi, vi)


def test_skew_check_rejects_a_non_christoffel_factorization():
    """The skew-symmetry check fails for a non-Christoffel factorization.

    C + N with N v = 0 still gives the Coriolis vector but makes Mdot - 2C'
    non-skew, by far more than the tolerance of
    test_mdot_minus_2c_is_skew_symmetric.
    """
    links = canonical_links()
    ref = Planar3R(links)
    q, v = np.array([0.3, -1.1, 0.7]), np.array([1.0, -2.0, 0.5])
    other = np.cross(v, [0.0, 0.0, 1.0])  # (3,), orthogonal to v
    null = np.outer([0.0, 1.0, 0.0], other)  # (3, 3) kg m^2/s, null @ v == 0
    coriolis = ref.coriolis_matrix(q, v) + null
    np.testing.assert_allclose(coriolis @ v, ref.coriolis_vector(q, v), atol=1e-12)
    mass_dot = (ref.mass_matrix(q + FD_STEP * v) - ref.mass_matrix(q - FD_STEP * v)) / (
        2.0 * FD_STEP
    )
    s = mass_dot - 2.0 * coriolis
    assert np.linalg.norm(s + s.T) > 1e3 * 1e-8 * inertia_scale(links)


@pytest.mark.parametrize("name", list(ARMS)[1:])
def test_coriolis_matrix_times_v_is_coriolis_vector(name):
    """C(q, v) v equals coriolis_vector(q, v) to 1e-12 relative.

    Two closed forms of ~10 terms each, so they agree to ~10 eps.
    """
    links = ARMS[name]
    ref = Planar3R(links)
    q, v, _ = random_states()
    for qi, vi in zip(q, v, strict=True):
        floor = FLOOR_FRACTION * coupling_scale(links) * (vi @ vi)
        error = relative_error(
            ref.coriolis_matrix(qi, vi) @ vi, ref.coriolis_vector(qi, vi), floor
        )
        assert error <= 1e-12, (qi, vi)


@pytest.mark.parametrize("name", list(ARMS)[1:])
def test_jacobian_matches_finite_difference_of_end_point(name):
    """J(q) equals a central difference of end_point with h = 1e-6 rad.

    Rounding gives ~eps R / h ~ 2e-10 R and truncation ~h^2 R / 6 ~ 2e-13 R,
    with R the reach [m]; the tolerance 1e-8 R [m/rad] is 45x above that.
    """
    links = ARMS[name]
    ref = Planar3R(links)
    tolerance = 1e-8 * reach(links)
    q, _, _ = random_states()
    steps = FD_STEP * np.eye(3)
    for qi in q:
        fd = np.column_stack(
            [
                (ref.end_point(qi + step) - ref.end_point(qi - step)) / (2.0 * FD_STEP)
                for step in steps
            ]
        )
        assert np.abs(fd - ref.jacobian(qi)).max() <= tolerance, qi


@pytest.mark.parametrize("name", list(ARMS)[1:])
def test_jacobian_dot_times_v_matches_finite_difference_of_jacobian(name):
    """Jdot v equals (J(q + h v) - J(q - h v)) / 2h times v, h = 1e-6 s.

    Rounding gives ~eps R |v| / h ~ 2e-10 R |v| and truncation
    ~h^2 R |v|^4 / 6 ~ 2e-13 R |v|^4; the tolerance 1e-8 R (1 + |v|)^2
    [m/s^2] (|v| in rad/s) is above both, while an error in the formula
    shows at O(R |v|^2).
    """
    links = ARMS[name]
    ref = Planar3R(links)
    q, v, _ = random_states()
    for qi, vi in zip(q, v, strict=True):
        jac_dot = (
            ref.jacobian(qi + FD_STEP * vi) - ref.jacobian(qi - FD_STEP * vi)
        ) / (2.0 * FD_STEP)
        tolerance = 1e-8 * reach(links) * (1.0 + np.linalg.norm(vi)) ** 2
        error = np.abs(jac_dot @ vi - ref.jacobian_dot_times_v(qi, vi)).max()
        assert error <= tolerance, (qi, vi)


def test_forward_dynamics_inverts_the_equation_of_motion():
    """M qdd + C v reproduces tau to 1e-12 of the torque terms' size."""
    links = ARMS["random-202"]
    ref = Planar3R(links)
    q, v, tau = random_states()
    for qi, vi, ti in zip(q, v, tau, strict=True):
        qdd = ref.forward_dynamics(qi, vi, ti)
        residual = ref.mass_matrix(qi) @ qdd + ref.coriolis_vector(qi, vi) - ti
        size = np.linalg.norm(ti) + inertia_scale(links) * (vi @ vi)
        assert np.linalg.norm(residual) <= 1e-12 * size, (qi, vi, ti)


def test_planar_3r_does_not_import_pinocchio():
    """The reference module imports no Pinocchio, so it stays independent."""
    tree = ast.parse(inspect.getsource(planar_3r_module))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            imported.add(node.module.split(".")[0])
    assert "pinocchio" not in imported
    allowed = {"__future__", "collections", "dataclasses", "math", "numpy", "xml"}
    assert imported <= allowed


# -- invalid parameters --------------------------------------------------------

VALID = {"length": 0.5, "mass": 2.0, "com": 0.25, "izz": 0.04}


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("length", 0.0),
        ("length", -0.3),
        ("length", math.nan),
        ("length", math.inf),
        ("mass", 0.0),
        ("mass", -1.0),
        ("mass", math.nan),
        ("izz", -1e-9),
        ("izz", math.inf),
        ("com", math.nan),
        ("com", "centre"),
        ("mass", True),
    ],
)
def test_invalid_link_parameter_raises(field, value):
    """An out-of-range, non-finite or non-numeric field raises InvalidParameter.

    Length and mass must be > 0, izz >= 0, com finite; the error names the
    field.
    """
    with pytest.raises(InvalidParameter) as info:
        PlanarLink(**{**VALID, field: value})
    assert info.value.name == f"PlanarLink.{field}"


def test_valid_link_parameters_are_accepted():
    """Physical boundary values (izz = 0: a point mass) are accepted.

    They are stored as floats, and the dataclass is frozen.
    """
    link = PlanarLink(length=1, mass=3, com=0, izz=0)
    assert (link.length, link.mass, link.com, link.izz) == (1.0, 3.0, 0.0, 0.0)
    assert all(type(x) is float for x in (link.length, link.mass, link.com, link.izz))
    with pytest.raises(AttributeError):
        link.mass = 4.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "links", [canonical_links()[:2], [*canonical_links()[:2], 1.0]]
)
def test_planar_3r_needs_three_links(links):
    """Planar3R and planar_3r_urdf reject anything but three PlanarLinks."""
    with pytest.raises(InvalidParameter):
        Planar3R(links)
    with pytest.raises(InvalidParameter):
        planar_3r_urdf(links)


@pytest.mark.parametrize("ixx", [0.0, -1e-4, [1e-3, 0.0, 1e-3]])
def test_planar_3r_urdf_rejects_non_positive_ixx(ixx):
    """planar_3r_urdf requires every ixx to be > 0."""
    with pytest.raises(InvalidParameter):
        planar_3r_urdf(canonical_links(), ixx=ixx)
