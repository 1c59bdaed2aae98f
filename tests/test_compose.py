"""URDF composition (mmnn.assemble) checked against Pinocchio's appendModel.

Also: round trips, knowledge boundaries on composed arms, and bad input.
"""

from __future__ import annotations

import dataclasses
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import mmnn
from mmnn.controllers import ConstantReference, MiniTaskSpaceLaw
from mmnn.errors import FrameNotFound, InvalidParameter, RobotNotFound
from mmnn.model import Placement, append_with_pinocchio, assemble, compose_urdf
from mmnn.model.robots import resolve_robot
from mmnn.signals import Measurement

# Relative agreement of two Pinocchio models of the same tree: both evaluate
# the same recursions on the same numbers (only the joint placements are
# composed differently), so the differences are a few ulps of the largest
# terms; 1e-10 leaves 5 orders of magnitude of margin.
RTOL = 1e-10

UR5_Q0 = np.array([0.0, -1.3, 1.6, -1.87, -1.57, 0.0, 0.0, 0.6, -1.2])
PANDA_Q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.785, 0.0, 0.6, -1.2])


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    path = tmp_path_factory.mktemp("ur5") / "ur5_mini.urdf"
    return assemble("ur5", "mini_spatial_3dof.urdf", "tool0", out_path=path)


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    path = tmp_path_factory.mktemp("panda") / "panda_mini.urdf"
    return assemble("panda", "mini_spatial_3dof.urdf", "panda_link8", out_path=path)


def _compare_with_append(model: mmnn.MacroMiniModel, reference: pin.Model, q0, seed):
    """M, nle and ABA of the composed URDF vs appendModel at random states."""
    assert tuple(reference.names[1:]) == model.joint_names
    data = reference.createData()
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(25):
        q = q0 + rng.uniform(-0.5, 0.5, model.nq)
        v = rng.normal(0.0, 1.0, model.nv)
        tau = rng.normal(0.0, 5.0, model.nv)
        ref_m = pin.crba(reference, data, q)
        ref_m = np.triu(ref_m) + np.triu(ref_m, 1).T
        worst = max(
            worst,
            _relative(model.mass_matrix(q), ref_m),
            _relative(
                model.nonlinear_effects(q, v),
                pin.nonLinearEffects(reference, data, q, v),
            ),
            _relative(
                model.forward_dynamics(q, v, tau), pin.aba(reference, data, q, v, tau)
            ),
        )
    return worst


def test_ur5_composition_agrees_with_append_model(ur5):
    """yourdfpy-composed URDF and pin.appendModel give the same M, nle, ABA."""
    reference = append_with_pinocchio("ur5", "mini_spatial_3dof.urdf", "tool0")
    assert _compare_with_append(ur5, reference, UR5_Q0, seed=3) < RTOL


def test_panda_composition_agrees_with_append_model(panda):
    """Same on the Panda, whose locked fingers are merged into the hand."""
    composition = compose_urdf("panda", "mini_spatial_3dof.urdf", "panda_link8")
    assert set(composition.locked_joints) == {
        "panda_finger_joint1",
        "panda_finger_joint2",
    }
    reference = append_with_pinocchio(
        "panda",
        "mini_spatial_3dof.urdf",
        "panda_link8",
        locked_joints=composition.locked_joints,
    )
    assert _compare_with_append(panda, reference, PANDA_Q0, seed=4) < RTOL


def test_planar_composition_reproduces_the_canonical_arm(tmp_path):
    """macro_planar_1dof + mini_planar_2dof at (1, 0, 0) is planar_macro_mini."""
    composed = assemble(
        "macro_planar_1dof.urdf",
        "mini_planar_2dof.urdf",
        "macro_link",
        Placement(xyz=(1.0, 0.0, 0.0)),
        task="xy",
        out_path=tmp_path / "planar.urdf",
    )
    canonical = mmnn.planar_macro_mini()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        v = rng.normal(0.0, 2.0, 3)
        tau = rng.normal(0.0, 10.0, 3)
        assert _relative(composed.mass_matrix(q), canonical.mass_matrix(q)) < RTOL
        assert (
            _relative(
                composed.forward_dynamics(q, v, tau),
                canonical.forward_dynamics(q, v, tau),
            )
            < RTOL
        )
        np.testing.assert_allclose(
            composed.task_position(q), canonical.task_position(q), rtol=0, atol=1e-14
        )


def test_joint_roles_come_from_the_composition(ur5):
    """Macro joints: the chain to the flange; mini joints: the mini's movable ones."""
    assert ur5.macro_joints == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )
    assert ur5.mini_joints == ("mini_yaw", "mini_pitch_1", "mini_pitch_2")
    assert ur5.end_effector == "mini_tip"
    assert ur5.task_dim == 3


def test_combined_urdf_round_trips(ur5, tmp_path):
    """Re-reading and re-writing the combined URDF changes nothing Pinocchio sees."""
    first = ur5.urdf_path
    again = tmp_path / "again.urdf"
    yourdfpy.URDF.load(
        str(first), build_scene_graph=False, load_meshes=False
    ).write_xml_file(str(again))
    a = pin.buildModelFromUrdf(str(first))
    b = pin.buildModelFromUrdf(str(again))
    assert list(a.names) == list(b.names)
    assert [f.name for f in a.frames] == [f.name for f in b.frames]
    data_a, data_b = a.createData(), b.createData()
    q = UR5_Q0 + 0.1
    v = np.linspace(-1.0, 1.0, a.nv)
    np.testing.assert_allclose(
        pin.crba(a, data_a, q), pin.crba(b, data_b, q), rtol=0, atol=1e-13
    )
    np.testing.assert_allclose(
        pin.nonLinearEffects(a, data_a, q, v),
        pin.nonLinearEffects(b, data_b, q, v),
        rtol=0,
        atol=1e-12,
    )


def test_combined_urdf_meshes_resolve_offline(ur5):
    """Every mesh path in the combined URDF is an existing absolute file."""
    root = ET.parse(ur5.urdf_path).getroot()
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes, "the UR5 has meshes"
    for name in meshes:
        assert not name.startswith("package://"), name
        assert Path(name).is_absolute() and Path(name).is_file(), name
    geometry = pin.buildGeomFromUrdf(
        pin.buildModelFromUrdf(str(ur5.urdf_path)), str(ur5.urdf_path), pin.VISUAL
    )
    assert geometry.ngeoms >= len(meshes) // 2


def _heavier_ur5_urdf(tmp_path) -> str:
    """A copy of the UR5 URDF with every macro link mass and inertia doubled."""
    source = resolve_robot("ur5")
    text = source.urdf.read_text()

    def double(match: re.Match) -> str:
        return f'{match.group(1)}="{2.0 * float(match.group(2))!r}"'

    text = re.sub(r'(value|ixx|iyy|izz|ixy|ixz|iyz)="([-0-9.eE+]+)"', double, text)
    # the copy lives elsewhere: point its package:// meshes at the package root
    path = tmp_path / "ur5_heavy.urdf"
    path.write_text(text.replace("package://", f"{source.package_dirs[0]}/"))
    return str(path)


def test_mini_controller_ignores_the_macro_masses(tmp_path, ur5):
    """Doubling the UR5's masses changes the plant but not the mini's torque."""
    heavy = assemble(
        _heavier_ur5_urdf(tmp_path),
        "mini_spatial_3dof.urdf",
        "tool0",
        out_path=tmp_path / "heavy_mini.urdf",
    )
    q = UR5_Q0 + 0.05
    v = np.linspace(-0.3, 0.3, ur5.nv)
    assert (
        _relative(heavy.mass_matrix(q), ur5.mass_matrix(q)) > 0.1
    )  # the plants differ
    x_r = ur5.task_position(UR5_Q0)
    torques = []
    for arm in (ur5, heavy):
        x, xd = arm.task_state(q, v)
        meas = Measurement.from_arrays(0.0, q, v, x, xd, arm.n_macro)
        law = MiniTaskSpaceLaw(
            arm.mini_knowledge(), 400.0, 40.0, 20.0, ConstantReference(x_r)
        )
        law.task_errors(meas)
        torques.append(law.torque(np.zeros((1, law.task_dim)), meas)[0].copy())
    np.testing.assert_array_equal(torques[0], torques[1])


def test_macro_knowledge_of_the_ur5_ignores_the_mini(ur5):
    """The UR5's own gravity torque is the bare UR5's (the 1.3 kg mini ignored)."""
    bare = pin.buildModelFromUrdf(str(resolve_robot("ur5").urdf))
    data = bare.createData()
    q = UR5_Q0[:6]
    np.testing.assert_allclose(
        ur5.macro_knowledge().gravity(q),
        pin.computeGeneralizedGravity(bare, data, q),
        rtol=0,
        atol=1e-12,
    )
    full_gravity = ur5.nonlinear_effects(UR5_Q0, np.zeros(ur5.nv))[:6]
    assert np.abs(full_gravity - ur5.macro_knowledge().gravity(q)).max() > 1.0  # [N m]


def test_composed_task_jacobian_matches_finite_differences(ur5):
    """J of the UR5 + mini vs central differences of the tip position (h = 1e-6)."""
    q = UR5_Q0 + 0.1
    h = 1e-6
    jac = ur5.task_jacobian(q)
    numeric = np.empty_like(jac)
    for i in range(ur5.nv):
        dq = np.zeros(ur5.nv)
        dq[i] = h
        numeric[:, i] = (ur5.task_position(q + dq) - ur5.task_position(q - dq)) / (
            2 * h
        )
    # central difference error ~ h^2 |x'''| (~1 m reach) plus rounding 1e-16/h
    np.testing.assert_allclose(jac, numeric, rtol=0, atol=1e-8)


def test_composed_jacobian_dot_times_v_matches_finite_differences(ur5):
    """Jdot v vs (J(q + h v) - J(q - h v)) v / 2h (h = 1e-6)."""
    q = UR5_Q0 + 0.1
    v = np.linspace(-1.0, 1.0, ur5.nv)
    h = 1e-6
    numeric = (
        (ur5.task_jacobian(q + h * v) - ur5.task_jacobian(q - h * v)) @ v / (2 * h)
    )
    np.testing.assert_allclose(
        ur5.task_jacobian_dot_times_v(q, v), numeric, rtol=0, atol=1e-7
    )


def test_unknown_attach_frame_lists_the_frames():
    """A frame the macro does not have is an error that lists the links."""
    with pytest.raises(FrameNotFound) as err:
        assemble("ur5", "mini_spatial_3dof.urdf", "flange_typo")
    message = str(err.value)
    assert "flange_typo" in message
    assert "tool0" in message and "wrist_3_link" in message


def test_mini_without_movable_joint_is_rejected(tmp_path):
    """A mini URDF with only fixed joints cannot be a mini."""
    rigid = tmp_path / "rigid.urdf"
    rigid.write_text(
        '<robot name="rigid"><link name="a"/><link name="b"/>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>'
        "</robot>"
    )
    with pytest.raises(InvalidParameter, match="no movable joint"):
        assemble("ur5", str(rigid), "tool0")


def test_task_larger_than_the_mini_is_rejected():
    """A 3-D task on a 2-DOF mini is an error naming both sizes."""
    with pytest.raises(InvalidParameter, match="task dimension 3 exceeds the mini's 2"):
        assemble("ur5", "mini_planar_2dof.urdf", "tool0", task="xyz")


def test_unknown_robot_name_lists_the_known_ones():
    """A macro name example-robot-data does not know lists the names it does know."""
    with pytest.raises(RobotNotFound) as err:
        assemble("ur55", "mini_spatial_3dof.urdf", "tool0")
    assert "ur55" in str(err.value)
    assert "ur5" in str(err.value) and "panda" in str(err.value)


@pytest.mark.slow
def test_ur5_decoupler_beats_no_decoupler_by_20(tmp_path):
    """UR5 + spatial mini, sinusoidal shaking: RMS(none)/RMS(rbf) >= 20 on 4 s runs.

    The 1 Hz disturbance and the response are periodic after the first
    second, so a 2-4 s window measures the same ratio as the scenario's
    10-20 s one (which `mmnn run ur5_spatial_sinusoid` prints); the flange
    moves >= 5 mm peak to peak without compensation.
    """
    from mmnn.experiments import load_scenario, run_scenario

    scenario = dataclasses.replace(
        load_scenario("ur5_spatial_sinusoid"), duration=4.0, metrics_window=(2.0, 4.0)
    )
    result = run_scenario(scenario, baseline=True)
    assert result.reduction >= 20.0
    assert result.baseline.metrics.flange_peak_to_peak_m >= 5e-3


def test_composed_urdfs_go_to_the_users_cache(tmp_path, monkeypatch):
    """Not a directory every user shares: $MMNN_CACHE_DIR, else XDG's cache."""
    from mmnn.model.compose import cache_dir

    monkeypatch.delenv("MMNN_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert cache_dir() == tmp_path / "xdg" / "mmnn"
    monkeypatch.setenv("MMNN_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"
    arm = assemble("ur5", "mini_spatial_3dof.urdf", "tool0")
    assert Path(arm.urdf_path).parent == tmp_path / "mine" / "composed"
