"""Build the objects of one experiment from its :class:`Scenario`."""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers import (
    ConstantReference,
    Controller,
    CosineBlendReference,
    MacroComputedTorqueController,
    MacroPDGravityController,
    MiniTaskSpaceLaw,
)
from ..decouplers import DECOUPLERS, DecouplerContext, decoupler_context
from ..disturbances import (
    Disturbance,
    FilteredNoiseDisturbance,
    NoDisturbance,
    SinusoidalDisturbance,
    StepDisturbance,
    SumDisturbance,
)
from ..errors import MmnnError, NotWithinConfigurationLimits, ScenarioError
from ..interfaces import Plant
from ..model import MacroMiniModel
from ..model.compose import Placement, assemble
from ..networks import InputSpace
from ..resources import resolve_urdf
from ..simulation import SimulationLog, Simulator
from .macro_check import check_macro_loop
from .scenario import DisturbanceSettings, Scenario
from .world import build_plant, build_processing, build_sensor, path_knowledge


@dataclass
class Experiment:
    """A scenario made concrete: the models, the simulator, the start state.

    Attributes:
        scenario: the settings it was built from.
        model: the nominal model (what the controllers' knowledge is cut
            from).
        plant: the true arm the simulator integrates (an ``ArmPlant``, or a
            ``MujocoPlant`` under ``[plant] engine = "mujoco"``).
        simulator: ready to run.
        q0: initial actuated joint positions [rad].
        v0: initial actuated joint velocities [rad/s].
    """

    scenario: Scenario
    model: MacroMiniModel
    plant: Plant
    simulator: Simulator
    q0: np.ndarray
    v0: np.ndarray

    @property
    def controller(self):
        """The mini's side: its :class:`mmnn.Controller`, or a privileged reference."""
        return self.simulator.controller

    def run(self, progress=None) -> SimulationLog:
        """Run the scenario; the log's metadata records the seed and settings."""
        meta = {
            "scenario": self.scenario.name,
            "decoupler": self.scenario.decoupler.kind,
            "seed": self.scenario.seed,
        }
        return self.simulator.run(
            self.q0, self.v0, self.scenario.duration, progress=progress, meta=meta
        )


def with_decoupler(scenario: Scenario, decoupler: str) -> Scenario:
    """The same scenario running another decoupler type.

    The scenario's own table for that type is kept (its defaults where it
    has none); the tables of the other types stay as they are.

    Raises:
        ScenarioError: not a registered type.
    """
    if decoupler not in DECOUPLERS:
        raise ScenarioError(
            f"decoupler {decoupler!r} is not one of {', '.join(DECOUPLERS)}"
        )
    return dataclasses.replace(
        scenario, decoupler=scenario.decoupler.with_type(decoupler)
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


def model_files(scenario: Scenario) -> dict[str, dict]:
    """The files the scenario's arm is built from, resolved, with their sha256.

    ``{"urdf": {"path": ..., "sha256": ...}}`` for one URDF, or ``macro``
    and ``mini`` entries for a composed arm (a library robot's name is kept
    as given, without a hash). Recorded in ``metrics.json`` so that a result
    can be re-read with the arm it was computed on, or refused.
    """
    settings = scenario.model
    names = (
        {"macro": settings.macro, "mini": settings.mini}
        if settings.macro is not None
        else {"urdf": settings.urdf}
    )
    out = {}
    for key, name in names.items():
        if name is None:
            continue
        local = _relative(name, scenario)
        try:
            path = resolve_urdf(local)
        except MmnnError:  # a library robot (example-robot-data), by name
            out[key] = {"path": name, "sha256": None}
            continue
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        out[key] = {"path": str(path), "sha256": digest}
    return out


def build_experiment(
    scenario: Scenario, model: MacroMiniModel | None = None
) -> Experiment:
    """Build the model, controllers, decoupler, disturbance and simulator.

    Args:
        scenario: the settings.
        model: reuse an already loaded model of the same arm.

    Raises:
        MacroLoopUnstable: the macro's controller cannot hold the macro
            (:func:`~mmnn.experiments.macro_check.check_macro_loop`).
        MmnnError: any inconsistency, with a message naming it.
    """
    model = model or build_model(scenario)
    q0 = _vector(scenario.initial.q, model.nq, "[initial] q")
    _within_limits(model, q0, "[initial] q")
    v0 = (
        np.zeros(model.nv)
        if scenario.initial.v is None
        else _vector(scenario.initial.v, model.nv, "[initial] v")
    )
    disturbance = build_disturbance(scenario, model)  # checked before any kernel
    macro = _macro_controller(scenario, model, q0)
    check_macro_loop(
        macro, model, q0, v0, scenario.dt, scenario.duration, scenario.integrator
    )
    plant = build_plant(scenario, model, q0)
    plant.reset(q0, v0)  # at static equilibrium
    x_r = plant.task_state()[0][0].copy()  # the reference: the end-point at q0, held
    sensor = build_sensor(scenario, model)
    mini = build_mini_side(scenario, model, q0, v0, x_r)
    simulator = Simulator(
        plant,
        macro,
        mini,
        scenario.dt,
        disturbance=disturbance,
        sensor=sensor,
        error_bound=scenario.error_bound,
        actuation_delay=scenario.mini_controller.actuation_delay_steps,
    )
    return Experiment(scenario, model, plant, simulator, q0, v0)


def _within_limits(model: MacroMiniModel, q: np.ndarray, where: str) -> None:
    """Refuse a position outside a joint's URDF limits (unlimited joints pass)."""
    lower, upper = model.lower_limits, model.upper_limits
    if lower.shape != q.shape:
        return  # a joint of more than one coordinate (continuous): no range
    for i in range(q.size):
        bounded = (
            np.isfinite(lower[i]) and np.isfinite(upper[i]) and lower[i] < upper[i]
        )
        tol = 1e-9 * max(1.0, abs(lower[i]), abs(upper[i])) if bounded else 0.0
        if bounded and not lower[i] - tol <= q[i] <= upper[i] + tol:
            raise NotWithinConfigurationLimits(
                model.joint_names[i],
                float(q[i]),
                float(lower[i]),
                float(upper[i]),
                where,
            )


def build_mini_side(scenario: Scenario, model: MacroMiniModel, q0, v0, x_r):
    """The mini's side of a scenario: its controller, or the privileged reference.

    Args:
        scenario: the settings.
        model: the arm (the mini's knowledge is cut from it).
        q0: initial joint positions [rad].
        v0: initial joint velocities [rad/s].
        x_r: the task reference, (m,) [m].
    """
    processing = build_processing(scenario, model)
    kind = scenario.decoupler.kind
    entry = DECOUPLERS[kind]
    settings = scenario.decoupler.settings_of(kind)
    context = scenario_context(scenario, model, processing, q0, v0, x_r)
    mini = scenario.mini_controller
    law = MiniTaskSpaceLaw(
        model=model.mini_knowledge(),
        kp=mini.kp,
        kd=mini.kd,
        lam=mini.lam,
        reference=ConstantReference(x_r),
        condition_limit=mini.condition_limit,
        damping=mini.damping,
        damping_threshold=mini.damping_threshold,
        posture=mini.posture if mini.posture is not None else q0[model.n_macro :],
        posture_kp=mini.posture_kp,
        posture_kd=mini.posture_kd,
    )
    controller = Controller(processing, law, entry.build(settings, context))
    if entry.reference is not None:  # a privileged reference runs the controller
        return entry.reference(settings, controller, context)
    return controller


def sensor_record(experiment: Experiment, e: int = 0) -> dict:
    """The sensors as a run used them (``metrics.json["sensor"]``), environment ``e``.

    The hardware's record, with the controller's own velocity estimates.
    """
    record = experiment.simulator.sensor.describe(e)
    processing = experiment.controller.processing.describe(e)
    record["end_point"].update(processing["end_point"])
    for path in ("macro_joints", "mini_joints"):
        if processing[path] is not None:
            record[path]["velocity_cutoff_hz"] = processing[path]
    return record


def scenario_context(
    scenario: Scenario, model: MacroMiniModel, processing, q0, v0, x_r
) -> DecouplerContext:
    """What the scenario's decoupler may be built from (the mini's side only).

    What the mini knows of its data paths is their specification (the
    vendors' data sheets: rates, filters); how late the samples arrive it
    reads from their time stamps.
    """
    space = InputSpace.of(model, imu=processing.imu)
    x0, _ = model.task_state(q0, v0)
    settings = scenario.decoupler
    mini = scenario.mini_controller
    return decoupler_context(
        space,
        model.mini_knowledge(),
        scenario.dt,
        mini.kp,
        mini.kd,
        mini.lam,
        inputs=settings.inputs,
        ranges=settings.ranges,
        spans=settings.spans,
        initial=space.values(q0, v0, x0, x_r),
        paths=path_knowledge(scenario, processing),
        source_dir=Path(scenario.source).parent if scenario.source else None,
    )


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


def build_disturbance(scenario: Scenario, model: MacroMiniModel) -> Disturbance:
    """The sum of the scenario's ``[[disturbance]]`` entries."""
    parts = [_one_disturbance(d, scenario, model) for d in scenario.disturbance]
    if not parts:
        return NoDisturbance(model.nv)
    return parts[0] if len(parts) == 1 else SumDisturbance(parts)


def _one_disturbance(
    settings: DisturbanceSettings, scenario: Scenario, model: MacroMiniModel
) -> Disturbance:
    joints = settings.joints or None  # None: every macro joint
    if settings.type == "sinusoid":
        return SinusoidalDisturbance(
            model, joints, settings.amplitude, settings.frequency, settings.phase
        )
    if settings.type == "filtered_noise":
        return FilteredNoiseDisturbance(
            model,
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
        if settings.t_start >= scenario.duration:
            raise ScenarioError(
                f"[[disturbance]] t_start = {settings.t_start:g} s: the step comes "
                f"after the run's end ({scenario.duration:g} s), so nothing "
                "disturbs the run and its reduction means nothing"
            )
        return StepDisturbance(model, joints, settings.amplitude, settings.t_start)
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
