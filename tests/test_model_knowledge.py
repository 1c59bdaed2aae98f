"""The controllers' knowledge (:mod:`mmnn.model.mini`, :mod:`mmnn.model.macro`).

The mini controller may know the mini's own dynamics placed at the flange
(eq. 3) and nothing of the macro's inertia; the macro controller knows its
own links (eq. 2) and nothing of the mini it carries. Each is checked
against the full model (eq. 1) with the macro held still, and by changing
the *other* arm's masses in a modified URDF and showing the knowledge does
not move.

Agreement with the full model is to 1e-12 relative: the same Pinocchio
algorithms on models that differ only by zeroed inertias, so only the order
of floating-point sums differs.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from mmnn import MacroMiniModel
from mmnn.model import MiniTerms

MACRO = ["macro_joint"]
MINI = ["mini_joint_1", "mini_joint_2"]
RTOL = 1e-12
#: Canonical macro link: m1 = 20 kg, l1 = 1 m, a uniform rod about its end.
M1, L1 = 20.0, 1.0


def random_states(seed: int, n: int = 40):
    """Seeded q ~ U[-pi, pi] [rad], v ~ N(0, 2^2) [rad/s], each (n, 3)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, size=(n, 3)), rng.normal(0.0, 2.0, size=(n, 3))


def close(actual, expected, scale=1.0):
    """Norm-relative agreement to RTOL, with a floor for near-zero values."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    bound = RTOL * max(np.linalg.norm(expected), scale)
    return np.linalg.norm(actual - expected) <= bound


def set_inertial(urdf: str, link: str, mass: float, izz: float) -> str:
    """Copy of ``urdf`` with new mass and izz (and iyy) for one link."""
    pattern = re.compile(
        rf'(<link name="{link}">\s*<inertial>.*?<mass value=")[^"]*(".*?iyy=")[^"]*'
        rf'(".*?izz=")[^"]*(")',
        re.DOTALL,
    )
    new, count = pattern.subn(rf"\g<1>{mass}\g<2>{izz}\g<3>{izz}\g<4>", urdf)
    assert count == 1, f"link {link} not found in the URDF"
    return new


def load(path) -> MacroMiniModel:
    return MacroMiniModel.from_urdf(path, macro_joints=MACRO, mini_joints=MINI)


# -- the mini's knowledge -------------------------------------------------------


def test_mini_terms_equal_the_full_model_with_the_macro_still(model):
    """MiniModel's terms are the full model's with v_macro = 0.

    M22 = M[1:, 1:], C~ = nle(q, [0, v_mini])[1:], J2 = J[:, 1:],
    Jdot v with v_macro = 0, and the end-point position (task_position).
    """
    mini = model.mini_knowledge()
    q, v = random_states(11)
    for qi, vi in zip(q, v, strict=True):
        still = np.concatenate(([0.0], vi[1:]))
        terms = mini.evaluate(qi[:1], qi[1:], vi[1:])
        assert close(terms.mass_matrix, model.mass_matrix(qi)[1:, 1:])
        assert close(terms.nonlinear_effects, model.nonlinear_effects(qi, still)[1:])
        assert close(terms.jacobian, model.task_jacobian(qi)[:, 1:])
        assert close(
            terms.jacobian_dot_times_v, model.task_jacobian_dot_times_v(qi, still)
        )
        assert close(mini.task_position(qi[:1], qi[1:]), model.task_position(qi))


def test_the_minis_coupling_leaves_the_terms_of_the_step_alone(model):
    """The mini's coupling, evaluated amid a step, leaves the step's terms alone.

    A model-based decoupler computes it between the law's evaluation of its
    terms and their use; the terms are views of Pinocchio's workspace, which
    the coupling must not share.
    """
    mini = model.mini_knowledge()
    q, v = random_states(13, n=5)
    for qi, vi in zip(q, v, strict=True):
        terms = mini.evaluate_readings(qi, vi[1:])
        mass, nle = terms.mass_matrix.copy(), terms.nonlinear_effects.copy()
        mini.coupling_residual(qi, vi, np.array([0.7]))  # macro moving: v[0] != 0
        np.testing.assert_array_equal(terms.mass_matrix, mass)
        np.testing.assert_array_equal(terms.nonlinear_effects, nle)


def test_mini_checked_accessors_agree_with_evaluate(model):
    """The checked one-quantity accessors return what evaluate returns.

    The terms are copied before the accessors run (evaluate may hand out
    views of its workspace). The mass matrix accessor evaluates with the
    macro at zero: equal to evaluate there bit for bit, and to evaluate at
    the state's macro angle to rounding (the block does not depend on it;
    the world-frame CRBA rotates by it: a few eps of its largest entry).
    """
    mini = model.mini_knowledge()
    q, v = random_states(12, n=10)
    for qi, vi in zip(q, v, strict=True):
        terms = MiniTerms(*(np.array(t) for t in mini.evaluate(qi[:1], qi[1:], vi[1:])))
        still = np.array(mini.evaluate(np.zeros(1), qi[1:], np.zeros(2)).mass_matrix)
        mass = mini.mass_matrix(qi[1:])
        np.testing.assert_array_equal(mass, still)
        scale = np.abs(terms.mass_matrix).max()
        np.testing.assert_allclose(mass, terms.mass_matrix, rtol=0, atol=1e-13 * scale)
        np.testing.assert_array_equal(
            mini.nonlinear_effects(qi[:1], qi[1:], vi[1:]), terms.nonlinear_effects
        )
        np.testing.assert_array_equal(
            mini.task_jacobian(qi[:1], qi[1:]), terms.jacobian
        )
        np.testing.assert_array_equal(
            mini.task_jacobian_dot_times_v(qi[:1], qi[1:], vi[1:]),
            terms.jacobian_dot_times_v,
        )


def test_mini_knowledge_contains_no_macro_inertia(tmp_path, planar_urdf_text):
    """Changing the macro link's mass and inertia leaves MiniModel unchanged.

    The second URDF has m1 = 35 kg, izz1 = 4 kg m^2 (from 20 kg, 1.667 kg
    m^2). The full mass matrices differ (so the change took effect) while
    every MiniModel output is bit-identical: its Pinocchio model zeroes the
    macro inertias, so both evaluate the very same numbers.
    """
    path = tmp_path / "heavy_macro.urdf"
    path.write_text(set_inertial(planar_urdf_text, "macro_link", 35.0, 4.0))
    heavy = load(path)
    light = load("planar_macro_mini.urdf")
    q, v = random_states(13, n=20)
    for qi, vi in zip(q, v, strict=True):
        assert abs(heavy.mass_matrix(qi)[0, 0] - light.mass_matrix(qi)[0, 0]) > 1.0
        a = light.mini_knowledge().evaluate(qi[:1], qi[1:], vi[1:])
        b = heavy.mini_knowledge().evaluate(qi[:1], qi[1:], vi[1:])
        for field, x, y in zip(a._fields, a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=field)
        np.testing.assert_array_equal(
            light.mini_knowledge().task_position(qi[:1], qi[1:]),
            heavy.mini_knowledge().task_position(qi[:1], qi[1:]),
        )


def test_mini_mass_matrix_does_not_depend_on_the_macro_angle(model):
    """M22 is the same at every macro angle (rigid-body invariance of the mini)."""
    mini = model.mini_knowledge()
    q_mini, v_mini = np.array([0.6, -1.2]), np.zeros(2)
    reference = mini.evaluate(np.zeros(1), q_mini, v_mini).mass_matrix.copy()
    for angle in np.linspace(-np.pi, np.pi, 9):
        mass = mini.evaluate(np.array([angle]), q_mini, v_mini).mass_matrix
        assert close(mass, reference)


def test_mini_knowledge_sizes(model):
    """The mini knows 2 joints, a 2-D task, and reads 1 macro encoder."""
    mini = model.mini_knowledge()
    assert (mini.nv, mini.n_macro, mini.task_dim) == (2, 1, 2)
    assert mini.joint_names == tuple(MINI)


# -- the macro's knowledge ------------------------------------------------------


def test_macro_mass_is_its_own_rod_inertia(model):
    """MacroModel's inertia is m1 l1^2 / 3 = 20/3 kg m^2 at every angle (1e-12).

    A uniform rod about its end; the mini's 3 kg at 1 m is not in it, which
    the full M11 (> 20/3 + 3 kg m^2) shows.
    """
    macro = model.macro_knowledge()
    for angle in np.linspace(-np.pi, np.pi, 7):
        mass = macro.mass_matrix([angle])
        assert mass.shape == (1, 1)
        assert mass[0, 0] == pytest.approx(M1 * L1**2 / 3.0, rel=1e-12, abs=0)
        assert model.mass_matrix([angle, 0.6, -1.2])[0, 0] > M1 * L1**2 / 3.0 + 3.0


def test_macro_knowledge_ignores_the_minis_masses(tmp_path, planar_urdf_text):
    """Changing both mini links' masses leaves MacroModel's inertia unchanged."""
    text = set_inertial(planar_urdf_text, "mini_link_1", 7.0, 0.2)
    text = set_inertial(text, "mini_link_2", 5.0, 0.1)
    path = tmp_path / "heavy_mini.urdf"
    path.write_text(text)
    heavy = load(path)
    light = load("planar_macro_mini.urdf")
    q = np.array([0.3, 0.6, -1.2])
    assert abs(heavy.mass_matrix(q)[0, 0] - light.mass_matrix(q)[0, 0]) > 1.0
    np.testing.assert_array_equal(
        heavy.macro_knowledge().mass_matrix(q[:1]),
        light.macro_knowledge().mass_matrix(q[:1]),
    )


def test_planar_macro_is_gravity_free(model):
    """The z-axis macro under -z gravity: gravity_free, and its gravity is 0."""
    macro = model.macro_knowledge()
    assert macro.gravity_free is True
    for angle in np.linspace(-np.pi, np.pi, 7):
        np.testing.assert_array_equal(macro.gravity([angle]), [0.0])
    assert macro.joint_names == tuple(MACRO)


def test_tilted_macro_is_not_gravity_free(tmp_path, planar_urdf_text):
    """A macro axis along y (gravity along -z does work) is not gravity_free.

    Counter-check of the flag: the same arm with every joint about y.
    """
    text = planar_urdf_text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>')
    assert text != planar_urdf_text
    path = tmp_path / "vertical.urdf"
    path.write_text(text)
    macro = load(path).macro_knowledge()
    assert macro.gravity_free is False
    # the rod's own weight at the horizontal: |tau| = m1 g l1 / 2
    assert abs(macro.gravity([0.0])[0]) == pytest.approx(M1 * 9.81 * L1 / 2, rel=1e-3)
