"""Bad input gets an MmnnError that names the problem, before any work.

Scenario files that are not UTF-8, negative seeds, durations that are not a
whole number of steps, empty metrics windows, zero widths, negative
inertias, frequencies above Nyquist, adaptation gains past the stability
limit, runs too large for memory, corrupt time series, wrong decoupler
shapes: each is refused with a message naming the setting, and nothing
outside the MmnnError tree escapes.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from mmnn.controllers import (
    ConstantReference,
    Controller,
    LowPassDifferentiator,
    MacroComputedTorqueController,
    MiniTaskSpaceLaw,
    ReadingProcessing,
)
from mmnn.disturbances import (
    FilteredNoiseDisturbance,
    SinusoidalDisturbance,
    StepDisturbance,
)
from mmnn.errors import (
    InvalidParameter,
    JointNotFound,
    MmnnError,
    ScenarioError,
    ShapeMismatch,
)
from mmnn.experiments.build import build_experiment
from mmnn.experiments.scenario import load_scenario
from mmnn.networks import decoupler as rbf_decoupler
from mmnn.networks.centers import grid_centers, grid_width
from mmnn.networks.rbf import RBFNetwork
from mmnn.resources import scenario_dir
from mmnn.sensors import EndPointSensor, JointPath, SensorSuite
from mmnn.simulation import ArmPlant, SimulationLog, Simulator
from mmnn.simulation.recorder import log_bytes_per_step

PAPER_A = (scenario_dir() / "paper_a.toml").read_text()
DT = 0.001  # [s], the shipped scenarios' step


def variant(tmp_path, old: str, new: str, name: str = "case.toml"):
    """paper_a.toml with one line changed, beside the shipped URDF's name."""
    assert old in PAPER_A, old
    path = tmp_path / name
    path.write_text(PAPER_A.replace(old, new, 1))
    return path


def appended(tmp_path, text: str, name: str = "case.toml"):
    """paper_a.toml with tables appended."""
    path = tmp_path / name
    path.write_text(PAPER_A + "\n" + text)
    return path


def load_error(path) -> str:
    with pytest.raises(ScenarioError) as info:
        build_experiment(load_scenario(path))
    return str(info.value)


# -- the scenario file -------------------------------------------------------


def test_non_utf8_scenario_names_the_byte(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(PAPER_A.encode().replace(b'"paper_a"', b'"paper_\xe9"', 1))
    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(byte \d+: b'\\xe9'\)"):
        load_scenario(path)


def test_a_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        ("seed = 1 ", "seed = -3 ", "seed: -3 must be an integer >= 0"),
        ("duration = 20.0 ", "duration = -1.0 ", "duration: -1.0 is not a positive"),
        ("duration = 20.0 ", "duration = nan ", "duration: nan is not a positive"),
        ("dt = 0.001 ", "dt = 0.0 ", "dt: 0.0 is not a positive"),
        (
            "duration = 20.0 ",
            "duration = 20.0005 ",
            "not a whole number of steps of dt = 0.001 s (20000.5 steps)",
        ),
        (
            "metrics_window = [10.0, 20.0]",
            "metrics_window = [19.9995, 20.0]",
            "shorter than one step",
        ),
        (
            "kd = 20.0                # [1/s]",
            "kd = 20.0\ninertia = -3.0",
            "[macro_controller] inertia: -3.0 kg m^2 is not a positive",
        ),
    ],
)
def test_top_level_values_are_checked_when_read(tmp_path, old, new, fragment):
    with pytest.raises(ScenarioError) as info:
        load_scenario(variant(tmp_path, old, new))
    assert fragment in str(info.value)


@pytest.mark.parametrize(
    ("table", "fragment"),
    [
        (
            "[[disturbance]]\ntype = 'filtered_noise'\nrms = 1.0\nseed_offset = -5",
            "[[disturbance]] #2 seed_offset: -5 gives the noise seed 1 + (-5) = -4",
        ),
        (
            "[sensor.end_point]\nseed_offset = -2\n",
            "[sensor.end_point] seed_offset: -2 gives the noise seed 1 + (-2)",
        ),
    ],
)
def test_every_derived_seed_is_non_negative(tmp_path, table, fragment):
    text = PAPER_A + "\n" + table
    if "[sensor.end_point]" in table:  # replace the table the file has
        header = "[sensor.end_point]       # ideal: the paper's exact x, xd\n"
        text = PAPER_A.replace(header, table)
    path = tmp_path / "seeds.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert fragment in str(info.value)


def test_seed_validator_refuses_what_numpy_would_refuse_deep_inside():
    with pytest.raises(InvalidParameter, match="seed = -1 is invalid"):
        FilteredNoiseDisturbance(3, [0], 1.0, duration=1.0, seed=-1)
    with pytest.raises(InvalidParameter, match="a seed must be an integer"):
        FilteredNoiseDisturbance(3, [0], 1.0, duration=1.0, seed=1.5)


def test_zero_width_is_refused_not_replaced_by_the_default(tmp_path):
    message = load_error(appended(tmp_path, "[decoupler.rbf]\nwidth = 0.0\n"))
    assert message == "[decoupler.rbf]: width = 0.0 is invalid: must be > 0"


def test_an_explicit_width_is_used_as_given(tmp_path):
    path = appended(tmp_path, "[decoupler.rbf]\nwidth = 0.37\n")
    controller = build_experiment(load_scenario(path)).simulator.controller
    widths = controller.decoupler.network.widths
    np.testing.assert_array_equal(widths, np.full((1, 9), 0.37))  # one environment


def test_a_macro_inertia_must_be_a_mass_matrix(model):
    own = model.macro_knowledge()
    with pytest.raises(InvalidParameter, match="symmetric positive definite"):
        MacroComputedTorqueController(own, 100.0, 20.0, inertia=[[-6.7]])


# -- frequencies and the step --------------------------------------------------


def test_disturbance_above_nyquist_is_refused(tmp_path):
    path = variant(tmp_path, "frequency = 1.0 ", "frequency = 700.0 ")
    with pytest.raises(InvalidParameter) as info:
        build_experiment(load_scenario(path))
    assert "disturbance frequency = 700.0" in str(info.value)
    assert "Nyquist frequency 500 Hz of dt = 0.001 s" in str(info.value)


def test_noise_cutoff_above_the_loops_nyquist_is_refused(model, q0):
    """Noise sampled at 2 kHz with a 700 Hz cut-off, in a 1 kHz loop."""
    noise = FilteredNoiseDisturbance(
        model, None, 1.0, duration=1.0, seed=0, cutoff=700.0, sample_rate=2000.0
    )
    with pytest.raises(InvalidParameter, match="below the Nyquist frequency 500 Hz"):
        simulator_with(model, q0, disturbance=noise)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        (
            "[sensor.end_point]\nnoise_m = 1e-5\nlatency_s = 0.0\n"
            'velocity = "low_pass_differentiator"\nvelocity_cutoff_hz = 900.0',
            "[sensor.end_point] velocity_cutoff_hz: 900.0 Hz",
        ),
        (
            '[sensor.macro_joints]\nvelocity = "differenced"\n'
            "velocity_cutoff_hz = 800.0",
            "[sensor.macro_joints] velocity_cutoff_hz: 800.0 Hz",
        ),
        ("[sensor.imu]\nbandwidth_hz = 650.0", "[sensor.imu] bandwidth_hz: 650.0 Hz"),
    ],
)
def test_sensor_filters_above_the_loops_nyquist_name_their_key(tmp_path, table, key):
    """Each filter runs in the 1 kHz loop: its cut-off must be below 500 Hz."""
    header = table.split("\n", 1)[0]
    text = PAPER_A
    start = text.find(header)
    if start >= 0:  # drop the file's own table of that name
        end = text.find("\n\n", start)
        text = text[:start] + text[end + 2 :]
    path = tmp_path / "filters.toml"
    path.write_text(text + "\n" + table + "\n")
    message = load_error(path)
    assert message.startswith(key), message
    assert "Nyquist frequency 500 Hz of the 1000 Hz control loop" in message


def test_velocity_estimator_refuses_a_cutoff_past_nyquist():
    with pytest.raises(InvalidParameter, match=r"velocity cutoff = 600\.0"):
        LowPassDifferentiator(2, 600.0, DT)


# -- the adaptation gain ------------------------------------------------------


def paper_network() -> RBFNetwork:
    return RBFNetwork(grid_centers((3, 3)), grid_width((3, 3)), 2)


def test_peak_activation_energy_is_at_the_middle_of_the_grid():
    """phi^T phi >= 1 at any centre (a unit's own); the middle sees all nine."""
    network = paper_network()
    peak = rbf_decoupler.peak_activation_energy(network)
    middle = network.compute_activations(np.zeros(2))
    assert peak == pytest.approx(float(middle @ middle), rel=1e-15)
    assert peak > 1.0


@pytest.mark.parametrize("gain", [1e7, 1e300])
def test_an_adaptation_gain_past_the_one_step_limit_is_refused(tmp_path, gain):
    """Gamma dt^2 phi^T phi >= 4: refused, with the limit it passed."""
    path = appended(tmp_path, f"[decoupler.rbf]\nadaptation_gain = {gain:g}\n")
    with pytest.raises(InvalidParameter) as info:
        build_experiment(load_scenario(path))
    peak = rbf_decoupler.peak_activation_energy(paper_network())
    assert f"above {4.0 / (DT**2 * peak):.3g}" in str(info.value)


def test_the_limit_is_where_the_loop_breaks(monkeypatch):
    """With the check switched off, the limit separates converged from chattering.

    On experiment A (4 s) at 0.9 times 4 / (dt^2 max phi^T phi) the network
    converges (its correction is the coupling, ~0.24 m/s^2 RMS); at 1.05
    times the one-step loop is unstable, bounded only by the leakage: the
    correction is over 20 times larger and the error over 100 times.
    """
    from mmnn.experiments.runner import run_scenario
    from mmnn.experiments.sweep import patched

    limit = 4.0 / (DT**2 * rbf_decoupler.peak_activation_energy(paper_network()))
    monkeypatch.setattr(rbf_decoupler, "check_adaptation_gain", lambda *a: None)
    base = load_scenario("paper_a").with_duration(4.0)
    below, above = (
        run_scenario(
            patched(base, {"decoupler.rbf.adaptation_gain": f * limit}), baseline=False
        ).metrics
        for f in (0.9, 1.05)
    )
    assert above.correction_rms_m_s2 > 20 * below.correction_rms_m_s2
    assert above.rms_error_m > 100 * below.rms_error_m


# -- memory, files, shapes ---------------------------------------------------


def ideal_sensor(model) -> SensorSuite:
    """Exact hardware: the true joint state and end-point, every step, on time."""
    n_mini = len(model.mini_joints)
    return SensorSuite(
        model.n_macro,
        DT,
        EndPointSensor(model.task_dim, dt=DT, exact_velocity=True),
        JointPath(model.n_macro, DT),
        JointPath(n_mini, DT),
    )


def simulator_with(model, q0, **kwargs) -> Simulator:
    """The mini's controller (eq. 7, no decoupler) on ideal sensors, one run."""
    reference = ConstantReference(model.task_position(q0))
    law = MiniTaskSpaceLaw(model.mini_knowledge(), 400.0, 40.0, 20.0, reference)
    processing = ReadingProcessing(
        model.n_macro, len(model.mini_joints), model.task_dim, DT
    )
    mini = Controller(processing, law)
    macro = MacroComputedTorqueController(model.macro_knowledge(), 100.0, 20.0)
    sensor = ideal_sensor(model)
    assert sensor.exact
    return Simulator(ArmPlant(model), macro, mini, DT, sensor=sensor, **kwargs)


def test_a_run_too_large_for_memory_is_refused_before_allocating(model, q0):
    """1e9 s at 1 kHz: the message says how much the log would need."""
    simulator = simulator_with(model, q0)
    per_step = log_bytes_per_step(simulator.plant, None, True) + 8.0 * 4
    with pytest.raises(InvalidParameter) as info:
        simulator.start(q0, np.zeros(3), duration=1e9)
    needed = re.search(r"need(?:s)? ([0-9.e+]+) GiB", str(info.value))
    assert needed is not None, str(info.value)
    assert float(needed.group(1)) == pytest.approx(per_step * 1e12 / 2**30, rel=1e-2)


def test_noise_too_large_for_memory_is_refused_before_drawing():
    with pytest.raises(InvalidParameter, match="GiB, more than the"):
        FilteredNoiseDisturbance(3, [0], 1.0, duration=1e10, seed=0)


@pytest.mark.parametrize("damage", ["truncated", "flipped"])
def test_a_corrupt_time_series_is_an_mmnn_error(tmp_path, model, q0, damage):
    log = simulator_with(model, q0).run(q0, np.zeros(3), 0.05)
    path = tmp_path / "timeseries.npz"
    log.save(path)
    data = bytearray(path.read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 2]
    else:
        middle = len(data) // 2
        data[middle : middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(MmnnError, match="is not a complete mmnn time-series file"):
        SimulationLog.load(path)


class WrongShapeDecoupler:
    """Claims the two task axes, returns three numbers (of the given shape)."""

    weights = None
    task_dim = 2

    def __init__(self, shape):
        self.shape = shape

    def compute_correction(self, measurement, task):
        """Three zeros [m/s^2]: unbatched (3,) or one environment's (1, 3)."""
        return np.zeros(self.shape)

    def reset(self):
        """No state."""


@pytest.mark.parametrize(
    ("shape", "pattern"), [((3,), r"\(3,\)"), ((1, 3), r"\(1, 3\)")]
)
def test_a_decoupler_of_the_wrong_shape_is_a_shape_mismatch(model, q0, shape, pattern):
    """Not a divergence of the run: the wiring is wrong (the task needs (1, 2))."""
    simulator = simulator_with(model, q0)
    simulator.controller.decoupler = WrongShapeDecoupler(shape)
    with pytest.raises(
        ShapeMismatch,
        match=rf"decoupler correction has shape {pattern}, expected \(1, 2\)",
    ):
        simulator.run(q0, np.zeros(3), 0.01)


# -- disturbances: the same names in Python as in TOML -------------------------


def test_disturbance_joints_by_name_match_those_by_index(model):
    times = np.linspace(0.0, 1.0, 11)
    by_name = SinusoidalDisturbance(model, ["macro_joint"], 20.0, 1.0)
    by_index = SinusoidalDisturbance(model.nv, [0], 20.0, 1.0)
    default = SinusoidalDisturbance(model, None, 20.0, 1.0)  # the macro's joints
    np.testing.assert_array_equal(by_name.sample(times), by_index.sample(times))
    np.testing.assert_array_equal(default.sample(times), by_index.sample(times))
    step = StepDisturbance(model, ["mini_joint_2"], 1.5)
    np.testing.assert_array_equal(step.joints, [2])


def test_disturbance_joint_names_are_checked(model):
    with pytest.raises(JointNotFound, match="unknown joint 'elbow' in the arm"):
        SinusoidalDisturbance(model, ["elbow"], 20.0, 1.0)
    with pytest.raises(InvalidParameter, match="joint names need the arm"):
        SinusoidalDisturbance(3, ["macro_joint"], 20.0, 1.0)
    with pytest.raises(InvalidParameter, match="each joint once"):
        SinusoidalDisturbance(model, ["macro_joint", "macro_joint"], 20.0, 1.0)


# -- Scenario.with_duration / replace -------------------------------------------


def test_with_duration_keeps_the_metrics_window_in_proportion():
    scenario = load_scenario("paper_a")
    short = scenario.with_duration(4.0)
    assert short.duration == 4.0
    assert short.metrics_window == pytest.approx((2.0, 4.0), abs=1e-12)
    assert scenario.replace(duration=4.0).metrics_window == short.metrics_window


def test_replace_checks_names_and_values():
    scenario = load_scenario("paper_a")
    with pytest.raises(ScenarioError, match="unknown setting"):
        scenario.replace(durashun=3.0)
    with pytest.raises(ScenarioError, match="seed: -1 must be"):
        scenario.replace(seed=-1)
    with pytest.raises(ScenarioError, match="duration: -1"):
        scenario.with_duration(-1.0)
    assert dataclasses.replace(scenario, seed=5).seed == 5
