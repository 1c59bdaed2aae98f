"""``mmnn cell`` (:mod:`mmnn.experiments.cell`, :func:`mmnn.cell`).

The gains against the cell's inertia computed a second way (ABA instead of
CRBA), the interfaces' documented figures, refusals of what is not a serial
arm, a continuous-joint arm that composes and runs, the written scenario as
``load_scenario`` reads it, and the command line.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import mmnn
from mmnn.cli import main
from mmnn.errors import (
    FrameNotFound,
    InvalidParameter,
    MmnnError,
    UnsupportedMacro,
)
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.cell import INTERFACES, CellRequest, check_serial_macro
from mmnn.experiments.cell.gains import macro_gains
from mmnn.experiments.cell.request import DT_S, SAMPLED_DAMPING
from mmnn.experiments.runner import compute_run

UR5_Q0 = (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)


@pytest.fixture(scope="module")
def ur5_cell(tmp_path_factory):
    """A UR5 cell with the amplitude given (no sizing runs), and its model."""
    out = tmp_path_factory.mktemp("cell") / "ur5_cell.toml"
    outcome = mmnn.cell(
        "ur5", "tool0", out, interface="rtde-e", amplitude=5.0, q0=UR5_Q0, seed=3
    )
    return outcome, mmnn.assemble("ur5", "mini_spatial_3dof.urdf", "tool0", task="xyz")


def test_gains_are_the_cell_inertia_times_the_bandwidth_squared(ur5_cell):
    """The rule: kp = M_jj w^2, kd = 2 zeta M_jj w (capped), M_jj by ABA."""
    outcome, model = ur5_cell
    q = outcome.q0
    n = model.n_macro
    # M from forward dynamics (ABA) rather than the CRBA the rule uses
    zero = np.zeros(model.nv)
    base = model.forward_dynamics(q, zero, zero)
    inverse = np.column_stack(
        [
            model.forward_dynamics(q, zero, np.eye(model.nv)[j]) - base
            for j in range(model.nv)
        ]
    )
    mass = np.linalg.inv(inverse)
    omega = 2.0 * math.pi * 8.0
    assert_allclose(outcome.kp, np.diag(mass)[:n] * omega**2, rtol=1e-5)
    effective = 1.0 / np.diag(inverse)[:n]
    expected_kd = np.minimum(
        2.0 * 0.7 * np.diag(mass)[:n] * omega, SAMPLED_DAMPING * effective / DT_S
    )
    assert_allclose(outcome.kd, expected_kd, rtol=1e-5)


def test_a_doubled_bandwidth_quadruples_the_stiffness(ur5_cell):
    """The stiffness scales with the bandwidth squared, kd with it (uncapped)."""
    _, model = ur5_cell
    q = np.array([*UR5_Q0, 0.0, 0.6, -1.2])
    kp8, kd8, inertia, effective = macro_gains(model, q, 8.0, 0.7)
    kp16, kd16, _, _ = macro_gains(model, q, 16.0, 0.7)
    assert_allclose(kp16, 4.0 * kp8, rtol=1e-5)
    free = 2 * 0.7 * inertia * 2 * math.pi * 16 <= SAMPLED_DAMPING * effective / DT_S
    assert free.any()
    assert_allclose(kd16[free], 2.0 * kd8[free], rtol=1e-5)


@pytest.mark.parametrize(
    ("name", "rate_hz", "latency_s"),
    [("fci", 1000.0, 0.001), ("rtde-e", 500.0, 0.002), ("rtde-cb3", 125.0, 0.008)],
)
def test_interface_presets_hold_the_vendors_figures(name, rate_hz, latency_s):
    """Each preset: its rate and latency, velocity reported, every figure sourced."""
    preset = INTERFACES[name]
    assert (preset.rate_hz, preset.latency_s) == (rate_hz, latency_s)
    assert preset.velocity == "reported" and preset.counts_per_rev == 2**20
    for key in ("rate_hz", "latency_s", "counts_per_rev", "velocity"):
        assert preset.sources[key].strip()
    assert not preset.exact


def test_the_ideal_interface_is_exact():
    """``ideal``: no latency, no quantisation, exact velocity."""
    preset = INTERFACES["ideal"]
    assert preset.exact and preset.latency_s == 0.0


def test_the_written_scenario_loads_with_what_the_cell_says(ur5_cell):
    """``load_scenario`` reads the file: gains, posture, interface, decoupler."""
    outcome, _ = ur5_cell
    scenario = load_scenario(outcome.path)
    assert_allclose(scenario.macro_controller.kp, outcome.kp)
    assert_allclose(scenario.macro_controller.kd, outcome.kd)
    assert_allclose(scenario.initial.q[:6], UR5_Q0)
    joints = scenario.sensor.macro_joints
    assert (joints.rate_hz, joints.latency_s) == (500.0, 0.002)
    assert scenario.sensor.end_point.noise_m == pytest.approx(1e-5)
    assert scenario.sensor.end_point.latency_s == pytest.approx(0.002)
    assert scenario.decoupler.kind == "prediction_error"
    assert scenario.seed == 3
    text = outcome.path.read_text()
    assert "[decoupler.prediction_error]" not in text  # no per-arm table
    assert scenario.disturbance[0].amplitude == (5.0, 5.0)


@pytest.mark.parametrize(
    ("macro", "attach", "words"),
    [
        ("talos", "gripper_left_base_link", "off the chain"),
        ("allegro_right_hand", "link_3.0_tip", "off the chain"),
        ("tiago", "arm_7_link", "mobile base"),
    ],
)
def test_a_humanoid_a_hand_and_a_mobile_base_are_refused(macro, attach, words):
    """Not a serial arm: UnsupportedMacro (an MmnnError) saying why."""
    with pytest.raises(UnsupportedMacro, match=words) as info:
        check_serial_macro(macro, attach)
    assert isinstance(info.value, MmnnError)
    assert "not a serial arm" in str(info.value)


def test_a_wrong_frame_lists_the_candidates(tmp_path):
    """--attach not a link: FrameNotFound listing the macro's links; no file."""
    out = tmp_path / "bad.toml"
    with pytest.raises(FrameNotFound) as info:
        mmnn.cell("ur5", "tool9", out, interface="fci", amplitude=1.0)
    assert "tool0" in info.value.available and "wrist_3_link" in str(info.value)
    assert not out.exists()


def test_bad_options_are_refused_by_name():
    """A bad interface or frequency: InvalidParameter naming the option."""
    with pytest.raises(InvalidParameter, match="--interface"):
        CellRequest("ur5", "tool0", interface="ethercat")
    with pytest.raises(InvalidParameter, match="--frequency"):
        CellRequest("ur5", "tool0", interface="fci", frequency=-1.0)


def test_a_continuous_joint_arm_composes_and_runs(tmp_path):
    """Kinova (continuous joints: nq = 2 in Pinocchio) composes, and runs 0.5 s."""
    structure = check_serial_macro("kinova", "j2s6s200_end_effector")
    assert structure.continuous  # the URDF has continuous joints
    out = tmp_path / "kinova.toml"
    outcome = mmnn.cell(
        "kinova", "j2s6s200_end_effector", out, interface="fci", amplitude=0.5
    )
    scenario = load_scenario(out).with_duration(0.5)
    result = compute_run(scenario, baseline=False)
    assert result.log.steps == 500
    model = build_experiment(scenario).model
    assert model.nq == model.nv == len(outcome.q0)
    assert np.all(np.isfinite(result.log.q))


def test_the_command_writes_a_scenario(tmp_path, capsys):
    """``mmnn cell ... --out F`` exits 0, writes F and says how to run it."""
    out = tmp_path / "cli.toml"
    code = main(
        [
            "cell", "--macro", "ur3", "--attach", "tool0", "--interface",
            "rtde-cb3", "--disturbance", "random", "--amplitude", "2",
            "--q0", *map(str, UR5_Q0), "--seed", "5", "--out", str(out),
        ]
    )  # fmt: skip
    assert code == 0 and out.is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["cli.toml"]  # no temporary left
    assert "mmnn run" in capsys.readouterr().out
    scenario = load_scenario(out)
    assert scenario.sensor.macro_joints.rate_hz == 125.0
    assert scenario.disturbance[0].type == "filtered_noise"


def test_the_command_refuses_a_hand_in_one_line(tmp_path, capsys):
    """A hand as --macro: a non-zero exit and a one-line error, no traceback."""
    out = tmp_path / "hand.toml"
    code = main(
        ["cell", "--macro", "allegro_right_hand", "--attach", "link_3.0_tip",
         "--interface", "fci", "--amplitude", "1", "--out", str(out)]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code != 0 and "not a serial arm" in err and "Traceback" not in err
    assert not out.exists()
