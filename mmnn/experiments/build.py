"""Build the objects of one experiment from its :class:`Scenario`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers import (
    ConstantReference,
    CosineBlendReference,
    MacroComputedTorqueController,
    MacroPDGravityController,
    MiniTaskSpaceController,
    NoDecoupler,
    OracleDecoupler,
    SensorLimitedFloorController,
)
from ..disturbances import (
    Disturbance,
    FilteredNoiseDisturbance,
    NoDisturbance,
    SinusoidalDisturbance,
    StepDisturbance,
    SumDisturbance,
)
from ..errors import MmnnError, ScenarioError
from ..model import MacroMiniModel
from ..model.compose import Placement, assemble
from ..networks.inputs import NetworkInputs, available_inputs, input_values
from ..networks.settings import (
    build_prediction_error_decoupler,
    build_rbf_decoupler,
    expand_inputs,
    resolve_ranges,
)
from ..sensors import (
    EndPointSensor,
    IdealSensor,
    JointEncoders,
    LowPassDifferentiator,
    SensorSuite,
)
from ..simulation import INTEGRATORS, SimulationLog, Simulator
from .scenario import DECOUPLERS, DisturbanceSettings, Scenario, SensorSettings


@dataclass
class Experiment:
    """A scenario made concrete: the model, the simulator, the start state.

    Attributes:
        scenario: the settings it was built from.
        model: the full model (plant).
        simulator: ready to run.
        q0: initial joint positions [rad].
        v0: initial joint velocities [rad/s].
    """

    scenario: Scenario
    model: MacroMiniModel
    simulator: Simulator
    q0: np.ndarray
    v0: np.ndarray

    def run(self, progress=None) -> SimulationLog:
        """Run the scenario; the log's metadata records the seed and settings."""
        meta = {
            "scenario": self.scenario.name,
            "decoupler": self.scenario.decoupler.type,
            "seed": self.scenario.seed,
        }
        return self.simulator.run(
            self.q0, self.v0, self.scenario.duration, progress=progress, meta=meta
        )


def with_decoupler(scenario: Scenario, decoupler: str) -> Scenario:
    """The same scenario with another decoupler type (none, rbf, oracle)."""
    if decoupler not in DECOUPLERS:
        raise ScenarioError(
            f"decoupler {decoupler!r} is not one of {', '.join(DECOUPLERS)}"
        )
    return dataclasses.replace(
        scenario, decoupler=dataclasses.replace(scenario.decoupler, type=decoupler)
    )


def build_model(scenario: Scenario) -> MacroMiniModel:
    """Load the scenario's arm (from one URDF, or composed)."""
    settings = scenario.model
    if settings.macro is not None:
        if settings.mini is None or settings.attach_frame is None:
            raise ScenarioError("[model] macro: needs 'mini' and 'attach_frame' too")
        return assemble(
            _relative(settings.macro, scenario),
            _relative(settings.mini, scenario),
            settings.attach_frame,
            Placement(settings.placement.xyz, settings.placement.rpy),
            end_effector=settings.end_effector,
            task=settings.task,
        )
    return MacroMiniModel.from_urdf(
        _relative(settings.urdf, scenario),
        macro_joints=settings.macro_joints,
        mini_joints=settings.mini_joints,
        end_effector=settings.end_effector or "end_effector",
        task=settings.task,
        locked_joints=settings.locked_joints or None,
    )


def build_experiment(
    scenario: Scenario, model: MacroMiniModel | None = None
) -> Experiment:
    """Build the model, controllers, decoupler, disturbance and simulator.

    Args:
        scenario: the settings.
        model: reuse an already loaded model of the same arm.

    Raises:
        MmnnError: any inconsistency, with a message naming it.
    """
    model = model or build_model(scenario)
    q0 = _vector(scenario.initial.q, model.nq, "[initial] q")
    v0 = (
        np.zeros(model.nv)
        if scenario.initial.v is None
        else _vector(scenario.initial.v, model.nv, "[initial] v")
    )
    dt = scenario.dt
    macro = _macro_controller(scenario, model, q0)
    x_r = model.task_position(q0)  # the reference: the end-point at q0, held
    mini_settings = scenario.mini_controller
    decoupler = _decoupler(scenario, model, q0, v0, x_r)
    mini_class = MiniTaskSpaceController
    extra = {}
    if scenario.decoupler.type == "floor":
        mini_class = SensorLimitedFloorController
        extra = {"plant": model, "dt": dt}
    mini = mini_class(
        **extra,
        model=model.mini_knowledge(),
        kp=mini_settings.kp,
        kd=mini_settings.kd,
        lam=mini_settings.lam,
        reference=ConstantReference(x_r),
        decoupler=decoupler,
        condition_limit=mini_settings.condition_limit,
        damping=mini_settings.damping,
        damping_threshold=mini_settings.damping_threshold,
        posture=mini_settings.posture
        if mini_settings.posture is not None
        else q0[model.n_macro :],
        posture_kp=mini_settings.posture_kp,
        posture_kd=mini_settings.posture_kd,
    )
    if scenario.integrator not in INTEGRATORS:
        raise ScenarioError(
            f"integrator: {scenario.integrator!r} is not one of "
            f"{', '.join(INTEGRATORS)}"
        )
    simulator = Simulator(
        model,
        macro,
        mini,
        dt,
        disturbance=build_disturbance(scenario, model),
        sensor=build_sensor(scenario, model),
        integrator=INTEGRATORS[scenario.integrator](),
        error_bound=scenario.error_bound,
    )
    return Experiment(scenario, model, simulator, q0, v0)


def build_sensor(scenario: Scenario, model: MacroMiniModel):
    """The scenario's sensors: ideal, or a :class:`SensorSuite`."""
    s = scenario.sensor
    if s == SensorSettings():
        return IdealSensor(model.n_macro)
    dt = scenario.dt
    period = 1
    if s.sample_rate is not None:
        ratio = 1.0 / (s.sample_rate * dt)
        period = round(ratio)
        if period < 1 or abs(ratio - period) > 1e-6:
            raise ScenarioError(
                f"[sensor] sample_rate: {s.sample_rate} Hz is not the control rate "
                f"divided by a whole number ({1.0 / dt:g} Hz / n)"
            )
    end_point = EndPointSensor(
        model.task_dim,
        noise_std=s.noise_std,
        latency=s.latency_steps,
        sample_period=period,
        seed=scenario.seed + s.seed_offset,
    )
    if s.velocity == "exact":
        if s.noise_std or s.latency_steps or period != 1:
            raise ScenarioError(
                "[sensor] velocity: 'exact' needs an ideal end-point sensor; use "
                "'low_pass_differentiator' with noise, latency or a slower rate"
            )
        estimator = None
    elif s.velocity == "low_pass_differentiator":
        estimator = LowPassDifferentiator(
            model.task_dim, s.velocity_cutoff, dt, s.velocity_damping
        )
    else:
        raise ScenarioError(
            f"[sensor] velocity: {s.velocity!r} is not exact or low_pass_differentiator"
        )
    encoders = JointEncoders(s.encoder_resolution, s.encoder_velocity_cutoff, dt)
    return SensorSuite(model.n_macro, dt, end_point, encoders, estimator)


def _macro_controller(scenario: Scenario, model: MacroMiniModel, q0: np.ndarray):
    settings = scenario.macro_controller
    n = model.n_macro
    ref = settings.reference
    start = q0[:n] if ref.q is None else _vector(ref.q, n, "macro reference q")
    if ref.type == "constant":
        reference = ConstantReference(start)
    elif ref.type == "cosine_blend":
        if ref.goal is None:
            raise ScenarioError(
                "[macro_controller.reference] goal: required for cosine_blend"
            )
        goal = _vector(ref.goal, n, "macro reference goal")
        reference = CosineBlendReference(start, goal, ref.duration, ref.t_start)
    else:
        raise ScenarioError(
            f"[macro_controller.reference] type: {ref.type!r} is not constant or "
            "cosine_blend"
        )
    own = model.macro_knowledge()
    if settings.type == "computed_torque":
        inertia = None if settings.inertia is None else np.eye(n) * settings.inertia
        return MacroComputedTorqueController(
            own, settings.kp, settings.kd, reference, inertia=inertia
        )
    if settings.type == "pd_gravity":
        return MacroPDGravityController(own, settings.kp, settings.kd, reference)
    raise ScenarioError(
        f"[macro_controller] type: {settings.type!r} is not computed_torque or "
        "pd_gravity"
    )


def _decoupler(scenario: Scenario, model: MacroMiniModel, q0, v0, x_r):
    settings = scenario.decoupler
    if settings.type == "none":
        return NoDecoupler(model.task_dim)
    if settings.type == "oracle":
        return OracleDecoupler(model, scenario.dt)
    if settings.type == "floor":  # the floor controller cancels by itself
        return NoDecoupler(model.task_dim)
    initial = _initial_inputs(model, q0, v0, x_r)
    trajectory = None
    if settings.centers == "trajectory":
        if settings.trajectory is None:
            raise ScenarioError(
                "[decoupler] trajectory: centers = 'trajectory' needs the path of a "
                "timeseries.npz to take the centres from"
            )
        trajectory = recorded_inputs(
            SimulationLog.load(_relative(settings.trajectory, scenario)),
            model,
            settings,
            initial,
        )
    if settings.type == "prediction_error":
        mini = scenario.mini_controller
        return build_prediction_error_decoupler(
            settings,
            model.macro_joints,
            model.mini_joints,
            model.task_dim,
            scenario.dt,
            mini.kp,
            mini.kd,
            mini.lam,
            latency=scenario.sensor.latency_steps,
            trajectory_inputs=trajectory,
            initial_inputs=initial,
        )
    return build_rbf_decoupler(
        settings,
        model.macro_joints,
        model.mini_joints,
        model.task_dim,
        scenario.dt,
        trajectory_inputs=trajectory,
        initial_inputs=initial,
    )


def _initial_inputs(model: MacroMiniModel, q0, v0, x_r) -> dict[str, float]:
    """Every network input's value at the start of the run."""
    x0, _ = model.task_state(q0, v0)
    return input_values(model.macro_joints, model.mini_joints, q0, v0, x0, x_r)


def recorded_inputs(
    log: SimulationLog, model: MacroMiniModel, settings, initial_inputs=None
) -> np.ndarray:
    """Raw network inputs a recorded run visited, (steps, d).

    Raises:
        MmnnError: the log is of another arm.
    """
    if tuple(log.joint_names) != tuple(model.joint_names):
        raise MmnnError(
            f"recorded run is of joints {list(log.joint_names)}, the model has "
            f"{list(model.joint_names)}"
        )
    names = expand_inputs(
        settings.inputs, model.macro_joints, model.mini_joints, model.task_dim
    )
    ranges = resolve_ranges(
        settings, model.macro_joints, model.mini_joints, model.task_dim, initial_inputs
    )
    inputs = NetworkInputs(
        names,
        available_inputs(model.macro_joints, model.mini_joints, model.task_dim),
        ranges,
        log.dt,
    )
    return np.array([inputs.raw(meas, x_ref) for meas, x_ref in log.measurements()])


def build_disturbance(scenario: Scenario, model: MacroMiniModel) -> Disturbance:
    """The sum of the scenario's ``[[disturbance]]`` entries."""
    parts = [_one_disturbance(d, scenario, model) for d in scenario.disturbance]
    if not parts:
        return NoDisturbance(model.nv)
    return parts[0] if len(parts) == 1 else SumDisturbance(parts)


def _one_disturbance(
    settings: DisturbanceSettings, scenario: Scenario, model: MacroMiniModel
) -> Disturbance:
    names = settings.joints or model.macro_joints
    joints = [model.joint_index(name) for name in names]
    nv = model.nv
    if settings.type == "sinusoid":
        return SinusoidalDisturbance(
            nv, joints, settings.amplitude, settings.frequency, settings.phase
        )
    if settings.type == "filtered_noise":
        return FilteredNoiseDisturbance(
            nv,
            joints,
            settings.rms,
            scenario.duration,
            seed=scenario.seed + settings.seed_offset,
            cutoff=settings.cutoff,
            order=settings.order,
            sample_rate=settings.sample_rate,
            warmup=settings.warmup,
        )
    if settings.type == "step":
        return StepDisturbance(nv, joints, settings.amplitude, settings.t_start)
    raise ScenarioError(
        f"[[disturbance]] type: {settings.type!r} is not sinusoid, filtered_noise "
        "or step"
    )


def _vector(values, size: int, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (size,):
        raise ScenarioError(f"{name}: needs {size} value(s), got {len(values)}")
    return array


def _relative(path: str, scenario: Scenario) -> str:
    """Resolve a path relative to the scenario file, if it exists there."""
    if scenario.source is None:
        return path
    candidate = Path(scenario.source).parent / path
    return str(candidate) if candidate.is_file() else path
