"""The MuJoCo plant: the arm's URDF in MuJoCo, under mmnn's RK4.

Each test compares it with the Pinocchio plant on the same description:
the same arm and effects must give the same motion (to far below 1e-6 of
its peak-to-peak), and what MuJoCo's model cannot carry is refused by key.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("mujoco")

from mmnn.errors import ScenarioError
from mmnn.experiments import (
    build_experiment,
    build_model,
    load_scenario,
    with_decoupler,
)
from mmnn.experiments.plant_settings import (
    ActuatorSettings,
    FlexibleSettings,
    FrictionSettings,
)
from mmnn.experiments.world import build_plant
from mmnn.simulation.mujoco_plant import MujocoPlant
from mmnn.workflows._run import scenario_with


def _engine(scenario, engine: str):
    return scenario.replace(plant=dataclasses.replace(scenario.plant, engine=engine))


def _ideal_undecoupled(name: str, duration: float = 1.0):
    """``name`` with paper_a's ideal sensors, no decoupler, over ``duration``."""
    scenario = load_scenario(name).replace(sensor=load_scenario("paper_a").sensor)
    return with_decoupler(scenario, "none").with_duration(duration)


def _both(scenario):
    """The logs of ``scenario`` on the Pinocchio and the MuJoCo plant."""
    return [
        build_experiment(_engine(scenario, e)).run() for e in ("pinocchio", "mujoco")
    ]


def _agreement(scenario) -> tuple[float, float]:
    """Largest end-point deviation [m] and the end-point's peak-to-peak [m]."""
    pinocchio, mujoco = _both(scenario)
    return np.abs(mujoco.x - pinocchio.x).max(), np.ptp(pinocchio.x, axis=0).max()


@pytest.mark.parametrize(
    "name", ["paper_a", "paper_b", "ur5_spatial_sinusoid", "paper_a_flexible"]
)
def test_the_end_point_agrees_with_pinocchio_over_the_first_second(name):
    """Ideal sensors, no decoupler, 1 s: |x_mujoco - x_pinocchio| <= 1e-6 ptp.

    The planar arm (A and B's disturbances), the UR5 composed with the
    spatial mini (gravity, a composed URDF with meshes and tool0) and the
    flexible macro (a passive hinge with stiffness, damping and the split
    link's inertias).
    """
    deviation, ptp = _agreement(_ideal_undecoupled(name))
    assert ptp > 1e-4  # the end-point moves: there is something to agree on
    assert deviation <= 1e-6 * ptp


def test_model_error_payload_and_viscous_friction_map_exactly():
    """paper_a_robust's model error, payload and viscous friction (no Coulomb).

    The edited joints' bodies carry the true model's inertia; viscous
    friction is MuJoCo's joint damping: the same equations, so the same
    motion (1e-6 of peak-to-peak).
    """
    scenario = load_scenario("paper_a_robust")
    friction = dataclasses.replace(scenario.plant.friction, coulomb={})
    scenario = scenario.replace(
        plant=dataclasses.replace(scenario.plant, friction=friction)
    )
    deviation, ptp = _agreement(_ideal_undecoupled_from(scenario))
    assert deviation <= 1e-6 * ptp


def _ideal_undecoupled_from(scenario, duration: float = 1.0):
    scenario = scenario.replace(sensor=load_scenario("paper_a").sensor)
    return with_decoupler(scenario, "none").with_duration(duration)


def test_effects_go_to_mujocos_own_features():
    """Damping, frictionloss, armature, stiffness and motor limits, by joint."""
    scenario = load_scenario("paper_a_flexible")
    plant_settings = dataclasses.replace(
        scenario.plant,
        engine="mujoco",
        friction=FrictionSettings({"macro_joint": 2.0, "mini": 0.05}, {"mini": 0.1}),
        actuators=ActuatorSettings({"mini": 7.0}),
    )
    scenario = scenario.replace(plant=plant_settings)
    model = build_model(scenario)
    plant = build_plant(scenario, model, np.array(scenario.initial.q))
    assert isinstance(plant, MujocoPlant)
    import mujoco

    m = plant._mj

    def joint(name):
        return m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]

    flex = plant.passive_names[0]
    assert m.dof_damping[joint("macro_joint")] == 2.0
    assert m.dof_damping[joint("mini_joint_1")] == 0.05
    assert m.dof_frictionloss[joint("mini_joint_2")] == 0.1
    assert m.dof_frictionloss[joint("macro_joint")] == 0.0
    assert m.jnt_stiffness[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, flex)] > 0
    assert m.dof_damping[joint(flex)] > 0
    limited = m.actuator_ctrllimited.astype(bool)
    assert limited.tolist() == [False, True, True]
    np.testing.assert_array_equal(m.actuator_ctrlrange[1:], [[-7.0, 7.0]] * 2)


def test_the_mini_torque_limit_clips_as_the_pinocchio_plant_does():
    """A command past the limit: the same applied torque and the same motion."""
    scenario = load_scenario("paper_a")
    scenario = scenario.replace(
        plant=dataclasses.replace(
            scenario.plant, actuators=ActuatorSettings({"mini": 3.0})
        )
    )
    model = build_model(scenario)
    q0 = np.array(scenario.initial.q)
    plants = [
        build_plant(_engine(scenario, e), model, q0) for e in ("pinocchio", "mujoco")
    ]
    command = np.array([[5.0, -8.0, 2.0]])
    disturbance = np.array([[1.0, 0.2, -0.1]])
    for plant in plants:
        plant.reset(q0, np.zeros(3))
        for _ in range(200):
            plant.step(command, disturbance, 1e-3)
    pinocchio, mujoco = plants
    np.testing.assert_array_equal(mujoco.truth.tau_applied, [[5.0, -3.0, 2.0]])
    np.testing.assert_array_equal(pinocchio.truth.tau_applied, mujoco.truth.tau_applied)
    np.testing.assert_allclose(mujoco.q, pinocchio.q, rtol=0, atol=1e-11)


@pytest.mark.parametrize("name", ["ur5_spatial_sinusoid", "paper_a"])
def test_the_truth_terms_are_pinocchios(name):
    """M, h, J, J-dot v, forward dynamics and the base's motion.

    The UR5 with the spatial mini (its base a link of the URDF) and the
    planar arm (its base the frame mmnn adds at the mini's first joint).
    """
    scenario = load_scenario(name)
    model = build_model(scenario)
    q0 = np.array(scenario.initial.q)
    plants = [
        build_plant(_engine(scenario, e), model, q0) for e in ("pinocchio", "mujoco")
    ]
    rng = np.random.default_rng(3)
    nv = model.nv
    q = q0 + 0.3 * rng.standard_normal((4, nv))
    v = rng.standard_normal((4, nv))
    tau = 5.0 * rng.standard_normal((4, nv))
    terms, accels = [], []
    for plant in plants:  # one environment: each state as its row 0
        out = (
            np.empty((4, nv, nv)),
            np.empty((4, nv)),
            np.empty((4, model.task_dim, nv)),
            np.empty((4, model.task_dim)),
        )
        accel = np.empty((4, nv))
        for r in range(4):
            row = slice(r, r + 1)
            plant.truth.dynamics_rows(
                q[row], v[row], slice(0, 1), tuple(a[row] for a in out)
            )
            plant.truth.forward_dynamics_rows(
                q[row], v[row], tau[row], slice(0, 1), accel[row]
            )
        terms.append(out)
        accels.append(accel)
    for ours, theirs in zip(*terms, strict=True):
        np.testing.assert_allclose(theirs, ours, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(accels[1], accels[0], rtol=1e-9, atol=1e-9)
    motions = []
    for plant in plants:
        plant.reset(q[0], v[0])
        plant.step(tau[:1], np.zeros((1, nv)), 1e-3)
        motions.append(plant.truth.base_motion(model.mini_base_frame))
    for ours, theirs in zip(*motions, strict=True):
        np.testing.assert_allclose(theirs, ours, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (
            lambda s: dataclasses.replace(
                s.plant, actuators=ActuatorSettings({}, bandwidth_hz=50.0)
            ),
            r"\[plant.actuators\] bandwidth_hz",
        ),
        (
            lambda s: dataclasses.replace(
                s.plant, friction=FrictionSettings({}, {"mini": 0.1}, 0.05)
            ),
            r"\[plant.friction\] smoothing_velocity",
        ),
        (
            lambda s: dataclasses.replace(
                s.plant,
                flexible=FlexibleSettings(
                    "macro_joint", 3.0, position=0.0, armature=0.05
                ),
            ),
            r"\[plant.flexible\] position",
        ),
        (
            lambda s: dataclasses.replace(s.plant, engine="bullet"),
            r"\[plant\] engine",
        ),
    ],
)
def test_what_mujoco_cannot_carry_is_refused_by_key(change, key):
    scenario = load_scenario("paper_a")
    scenario = _engine(scenario, "mujoco")
    scenario = scenario.replace(plant=change(scenario))
    with pytest.raises(ScenarioError, match=key):
        build_experiment(scenario)


def test_locked_joints_are_refused_by_key():
    """A Panda with its fingers locked: MuJoCo would move them."""
    scenario = _engine(load_scenario("panda_spatial_sinusoid"), "mujoco")
    with pytest.raises(ScenarioError, match=r"\[model\] locked_joints"):
        build_experiment(scenario)


def test_the_engine_override_reaches_the_scenario():
    """``mmnn run ... --engine mujoco``: the scenario's [plant] engine changes."""
    scenario = scenario_with("paper_a", engine="mujoco")
    assert scenario.plant.engine == "mujoco"
    assert isinstance(build_experiment(scenario).plant, MujocoPlant)


def test_stacked_runs_equal_single_runs():
    """Three seeds of paper_b_realistic in one batch: each as it runs alone."""
    from mmnn.experiments.batch import run_experiments

    base = _engine(load_scenario("paper_b_realistic"), "mujoco").with_duration(0.2)
    experiments = [build_experiment(base.replace(seed=s)) for s in (1, 2, 3)]
    together = run_experiments(experiments)
    for seed, log in zip((1, 2, 3), together, strict=True):
        alone = build_experiment(base.replace(seed=seed)).run()
        np.testing.assert_array_equal(log.x, alone.x)
        np.testing.assert_array_equal(log.q, alone.q)
    assert not np.array_equal(together[0].x, together[1].x)
