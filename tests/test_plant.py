"""The true arm (:mod:`mmnn.simulation.plant`, :mod:`mmnn.model.plant_model`).

Each effect against a closed form: model error and payload change M by the
analytic amount (the hand-derived planar 3R); friction's free decay; the
drives' saturation and first-order step response; the flexible macro's
first mode. And every effect stays out of the controllers' knowledge.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mmnn
from mmnn.errors import InvalidParameter, MmnnError
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.sweep import patched
from mmnn.model.plant_model import (
    passive_joint_stiffness,
    with_link_changes,
    with_passive_joint,
    with_payload,
)
from mmnn.reference.planar_3r import Planar3R, PlanarLink, canonical_links
from mmnn.simulation import ArmPlant
from mmnn.simulation.plant import JointFriction, MiniDrives

DT = 1e-3


def planar(pin_model, macro=("macro_joint",)) -> mmnn.MacroMiniModel:
    return mmnn.MacroMiniModel(
        pin_model, macro, ("mini_joint_1", "mini_joint_2"), "end_effector", "xy"
    )


class Braked:
    """A model whose joints other than ``free`` are braked: a = 0 exactly (test-only).

    The free joints obey their rows of M a + h = tau with the others still,
    as ABA does for the arm with locked joints.
    """

    def __init__(self, model, free):
        self._model, self._free = model, list(free)

    def __getattr__(self, name):
        return getattr(self._model, name)

    def batch_forward_dynamics_function(self, size):
        """The braked accelerations of every row: ``accel(q, v, tau, out)``."""
        model, free = self._model, self._free

        def accel(q, v, tau, out):
            for e in range(q.shape[0]):
                mass = model.mass_matrix(q[e])
                bias = model.nonlinear_effects(q[e], v[e])
                out[e] = 0.0
                out[e, free] = np.linalg.solve(
                    mass[np.ix_(free, free)], (tau[e] - bias)[free]
                )

        return accel


# -- model error and payload ----------------------------------------------------------


def test_model_error_and_payload_change_m_by_the_analytic_amount(model):
    """The robust plant's M equals the planar 3R closed form with its true links.

    Link 1 x1.2 mass and izz, link 2 x0.8, CoMs +10 % of their lengths, and a
    0.5 kg point mass 2 cm beyond the end-effector, lumped into link 3 by
    the parallel-axis theorem; 1e-12 relative at seeded configurations.
    """
    pin_model = with_link_changes(
        model.pinocchio_model,
        {"mini_link_1": 1.2, "mini_link_2": 0.8},
        {"mini_link_1": 1.2, "mini_link_2": 0.8},
        {"mini_link_1": (0.03, 0.0, 0.0), "mini_link_2": (0.02, 0.0, 0.0)},
    )
    pin_model = with_payload(pin_model, "end_effector", 0.5, (0.02, 0.0, 0.0))
    true = planar(pin_model)
    macro, l2, l3 = canonical_links()
    l2 = PlanarLink(l2.length, 1.2 * l2.mass, l2.com + 0.03, 1.2 * l2.izz)
    m3, c3 = 0.8 * l3.mass, l3.com + 0.02
    mp, cp = 0.5, l3.length + 0.02
    mass3 = m3 + mp
    com3 = (m3 * c3 + mp * cp) / mass3
    izz3 = 0.8 * l3.izz + m3 * (c3 - com3) ** 2 + mp * (cp - com3) ** 2
    closed = Planar3R((macro, l2, PlanarLink(l3.length, mass3, com3, izz3)))
    rng = np.random.default_rng(5)
    for q in rng.uniform(-math.pi, math.pi, (20, 3)):
        expected = closed.mass_matrix(q)
        np.testing.assert_allclose(
            true.mass_matrix(q), expected, rtol=0, atol=1e-12 * np.abs(expected).max()
        )
        assert not np.allclose(model.mass_matrix(q), expected)  # it did change


def test_plant_effects_never_reach_the_controllers_knowledge():
    """The robust scenario's controllers hold the nominal models, its plant not."""
    robust = build_experiment(load_scenario("paper_a_robust"))
    plain = build_experiment(load_scenario("paper_a_realistic"))
    q = np.array([0.1, 0.6, -1.2])
    (mini,) = robust.simulator.controller.law.models.minis
    (plain_mini,) = plain.simulator.controller.law.models.minis
    assert np.array_equal(mini.mass_matrix(q[1:]), plain_mini.mass_matrix(q[1:]))
    assert not np.allclose(
        robust.plant.model.mass_matrix(q), plain.plant.model.mass_matrix(q)
    )
    assert robust.model.mass_matrix(q) == pytest.approx(plain.model.mass_matrix(q))


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"mass_factor": {"mini_link_1": -1.0}}, "mass_factor"),
        ({"inertia_factor": {"mini_link_2": 0.0}}, "inertia_factor"),
        ({"mass_factor": {"elbow": 2.0}}, "elbow"),
    ],
)
def test_invalid_model_error_is_refused(model, kwargs, key):
    with pytest.raises(MmnnError, match=key):
        with_link_changes(model.pinocchio_model, **kwargs)


@pytest.mark.parametrize(
    ("mass", "inertia", "key"),
    [
        (-0.5, (0, 0, 0), "mass"),
        (0.0, (0, 0, 0), "mass"),
        (0.5, (-1e-3, 1e-3, 1e-3), "inertia"),
        (0.5, (1e-3, 1e-3, 5e-3), "triangle"),
    ],
)
def test_invalid_payload_is_refused(model, mass, inertia, key):
    """Negative or zero mass, a negative moment, a non-physical inertia."""
    with pytest.raises(InvalidParameter, match=key):
        with_payload(model.pinocchio_model, "end_effector", mass, (0, 0, 0), inertia)


# -- friction -------------------------------------------------------------------------


def _decay(model, friction, v0, seconds):
    """The macro joint's velocity after ``seconds`` of free motion, mini braked."""
    plant = ArmPlant(Braked(model, [0]), friction=friction)
    plant.reset(np.array([0.0, 0.6, -1.2]), np.array([v0, 0.0, 0.0]))
    zero = np.zeros((1, 3))
    out = []
    for _ in range(round(seconds / DT)):
        plant.step(zero, zero, DT)
        out.append(plant.v[0, 0])
    return np.array(out)


def test_viscous_friction_decays_exponentially(model):
    """B = 2 N m s/rad on a rigid 1-DOF arm: v(t) = v0 exp(-b t / I) (1e-9)."""
    inertia = model.mass_matrix([0.0, 0.6, -1.2])[0, 0]
    friction = JointFriction(np.array([2.0, 0, 0]), np.zeros(3))
    v = _decay(model, friction, 0.5, 1.0)
    t = np.arange(1, v.size + 1) * DT
    np.testing.assert_allclose(v, 0.5 * np.exp(-2.0 * t / inertia), rtol=1e-9)


def test_coulomb_friction_decays_linearly_then_stops(model):
    """F_c = 2 N m: v falls at F_c / I while |v| >> v_s, then stays near 0.

    With v_s = 1e-4 rad/s the smoothed law differs from the sign by
    1 - tanh(v / v_s) < 1e-8 once v > 1e-3 rad/s; the slope matches to 1e-6.
    """
    inertia = model.mass_matrix([0.0, 0.6, -1.2])[0, 0]
    friction = JointFriction(np.zeros(3), np.array([2.0, 0, 0]), 1e-4)
    v = _decay(model, friction, 0.5, 3.0)
    t = np.arange(1, v.size + 1) * DT
    moving = v > 1e-3
    np.testing.assert_allclose(v[moving], 0.5 - 2.0 / inertia * t[moving], rtol=1e-6)
    assert np.abs(v[-100:]).max() < 1e-3  # stopped at 2.75 s (within the smoothing)


def test_negative_friction_is_refused():
    with pytest.raises(InvalidParameter, match="viscous"):
        JointFriction(np.array([-1.0]), np.zeros(1))
    with pytest.raises(InvalidParameter, match="smoothing"):
        JointFriction(np.zeros(1), np.zeros(1), 0.0)


# -- the mini's drives ---------------------------------------------------------------


def test_saturation_caps_every_applied_torque(model):
    """A command beyond the limit is applied at the limit; the log shows both."""
    drives = MiniDrives(np.array([0.5, 0.3]))
    plant = ArmPlant(model, drives=drives)
    plant.reset(np.array([0.0, 0.6, -1.2]), np.zeros(3))
    plant.step(np.array([[10.0, 2.0, -4.0]]), np.zeros((1, 3)), DT)
    np.testing.assert_array_equal(plant.tau_applied, [[10.0, 0.5, -0.3]])
    scenario = patched(
        load_scenario("paper_a_realistic"),
        {
            "duration": 1.0,
            "metrics_window": [0.5, 1.0],
            "plant.actuators": {"torque_limit": {"mini": 0.3}},
        },
    )
    log = build_experiment(scenario).run()
    mini = log.tau_applied[:, 1:]
    assert np.abs(mini).max() <= 0.3
    assert np.abs(log.tau[:, 1:]).max() > 0.3  # the controller asked for more


def test_drive_bandwidth_gives_the_first_order_step_response(model):
    """A step command: the applied torque rises as tau (1 - exp(-t/T)).

    Logged is its exact mean over each step k, T = 1/(2 pi f_a).
    """
    f_a = 50.0
    tau_c = 1.0 / (2 * math.pi * f_a)
    plant = ArmPlant(model, drives=MiniDrives(np.full(2, np.inf), f_a))
    plant.reset(np.array([0.0, 0.6, -1.2]), np.zeros(3))
    command = np.array([0.0, 1.0, -0.5])
    means = []
    for _ in range(20):
        plant.step(command[None], np.zeros((1, 3)), DT)
        means.append(plant.tau_applied[0, 1:].copy())
    k = np.arange(20)[:, None]
    exact = 1.0 - tau_c / DT * np.exp(-k * DT / tau_c) * (1.0 - np.exp(-DT / tau_c))
    np.testing.assert_allclose(np.array(means), exact * command[1:], rtol=1e-12)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"torque_limit": {"mini": 0.0}}, "torque_limit"),
        ({"torque_limit": {"mini": -1.0}}, "torque_limit"),
        ({"bandwidth_hz": 0.0}, "bandwidth"),
        ({"bandwidth_hz": 900.0}, "Nyquist"),
    ],
)
def test_invalid_drives_are_refused_before_the_run(table, key):
    scenario = patched(load_scenario("paper_a_realistic"), {"plant.actuators": table})
    with pytest.raises(MmnnError, match=key):
        build_experiment(scenario)


# -- a flexible macro ------------------------------------------------------------------


def test_flexible_planar_macro_keeps_the_arm_when_undeflected(model):
    """Split at mid-link: with q_p = 0 the plant is the rigid arm (M, x, J)."""
    flex = planar(
        with_passive_joint(model.pinocchio_model, "macro_joint", 0.5, "flex"),
        ("macro_joint", "flex"),
    )
    rng = np.random.default_rng(2)
    for q in rng.uniform(-2, 2, (10, 3)):
        full = np.array([q[0], 0.0, q[1], q[2]])
        keep = [0, 2, 3]
        mass = flex.mass_matrix(full)[np.ix_(keep, keep)]
        np.testing.assert_allclose(mass, model.mass_matrix(q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            flex.task_position(full), model.task_position(q), atol=1e-14
        )


@pytest.mark.parametrize(("frequency", "zeta"), [(3.0, 0.02), (8.0, 0.05)])
def test_flexible_macro_first_mode_is_the_requested_one(model, frequency, zeta):
    """Free vibration of the passive joint, actuated joints clamped: w_d within 2 %.

    The plant from a small deflection, every other joint braked; the damped
    frequency w sqrt(1 - zeta^2) from the zero crossings over 2 s, and the
    decay of successive peaks exp(-zeta w T).
    """
    pin_model = with_passive_joint(model.pinocchio_model, "macro_joint", 0.5, "flex")
    flex = planar(pin_model, ("macro_joint", "flex"))
    q0 = np.array([0.0, 0.0, 0.6, -1.2])
    k, d = passive_joint_stiffness(pin_model, q0, "flex", frequency, zeta)
    plant = ArmPlant(Braked(flex, [1]), passive=("flex",), stiffness=(k,), damping=(d,))
    plant.reset(q0[[0, 2, 3]], np.zeros(3), passive_q0=[1e-3])
    zero = np.zeros((1, 3))
    trace = []
    for _ in range(2000):
        plant.step(zero, zero, DT)
        trace.append(plant.deflection[0, 0])
    trace = np.array(trace)
    crossings = np.nonzero(np.diff(np.sign(trace)))[0]
    period = 2 * np.mean(np.diff(crossings)) * DT
    omega = 2 * np.pi * frequency
    damped = omega * math.sqrt(1 - zeta**2)
    assert 2 * np.pi / period == pytest.approx(damped, rel=0.02)


def test_flexible_scenario_starts_at_rest_and_logs_the_deflection():
    """paper_a_flexible: the passive joint is logged; controllers speak of 3 joints."""
    scenario = patched(
        load_scenario("paper_a_flexible"),
        {"duration": 0.5, "metrics_window": [0.0, 0.5]},
    )
    experiment = build_experiment(scenario)
    assert experiment.plant.passive_names == ("macro_joint_flex",)
    log = experiment.run()
    assert log.q.shape[1] == 3 and log.deflection.shape == (500, 1)
    np.testing.assert_array_equal(log.deflection[0], 0.0)  # planar: no gravity load
    assert np.abs(log.deflection).max() > 0.0


def test_series_elastic_ur5_elbow_rests_at_its_gravity_deflection():
    """UR5 elbow, series elasticity (position 0): at rest k q_p + g_p = 0."""
    arm = mmnn.assemble("ur5", "mini_spatial_3dof.urdf", "tool0", task="xyz")
    pin_model = with_passive_joint(
        arm.pinocchio_model, "elbow_joint", 0.0, "elbow_flex", armature=0.2
    )
    macro = list(arm.macro_joints)
    macro.insert(macro.index("elbow_joint") + 1, "elbow_flex")
    flex = mmnn.MacroMiniModel(
        pin_model, macro, arm.mini_joints, arm.end_effector, "xyz"
    )
    q0 = np.array([0.0, -1.3, 1.6, -1.87, -1.57, 0.0, 0.0, 0.6, -1.2])
    full = np.insert(q0, 3, 0.0)
    k, d = passive_joint_stiffness(pin_model, full, "elbow_flex", 5.0, 0.02)
    plant = ArmPlant(flex, passive=("elbow_flex",), stiffness=(k,), damping=(d,))
    plant.reset(q0, np.zeros(9))
    (q_full,) = plant.q_full
    gravity = flex.gravity_torque(q_full)[3]
    assert k * q_full[3] + gravity == pytest.approx(0.0, abs=1e-9 * abs(gravity))
    assert abs(q_full[3]) > 1e-4  # the forearm sags
    np.testing.assert_allclose(
        flex.mass_matrix(q_full)[3, 3], flex.mass_matrix(q_full)[2, 2] - 0.2, rtol=1e-9
    )


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"joint": "mini_joint_1", "frequency_hz": 3.0}, "macro joint"),
        ({"joint": "macro_joint", "frequency_hz": 0.0}, "frequency_hz"),
        ({"joint": "macro_joint", "frequency_hz": 600.0}, "Nyquist"),
        ({"joint": "macro_joint", "frequency_hz": 3.0, "position": 1.2}, "position"),
        ({"joint": "macro_joint", "frequency_hz": 3.0, "position": 0.0}, "armature"),
        (
            {"joint": "macro_joint", "frequency_hz": 3.0, "damping_ratio": -0.1},
            "damping",
        ),
    ],
)
def test_invalid_flexible_macro_is_refused_before_the_run(table, key):
    scenario = patched(load_scenario("paper_a_realistic"), {"plant.flexible": table})
    with pytest.raises(MmnnError, match=key):
        build_experiment(scenario)
