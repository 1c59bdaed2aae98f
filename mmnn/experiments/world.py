"""The simulated world of a scenario: the true arm and the sensors.

:func:`build_plant` makes the plant from the nominal model and
``[plant]`` (model error, payload, a flexible macro, friction, the mini's
drives); :func:`build_sensor` makes the sensor hardware from ``[sensor]``,
and :func:`build_processing` what the mini's controller makes of its
readings. The plant touches nothing the controllers know: their models are
cut from the nominal model.
"""

from __future__ import annotations

import numpy as np

from ..controllers import (
    JointVelocityEstimator,
    LowPassDifferentiator,
    ReadingProcessing,
)
from ..errors import InvalidParameter, ScenarioError
from ..filters import butterworth_delay
from ..interfaces import PathKnowledge, Plant
from ..model import MacroMiniModel
from ..model.plant_model import (
    passive_joint_stiffness,
    with_link_changes,
    with_passive_joint,
    with_payload,
)
from ..sensors import (
    BaseImu,
    EndPointSensor,
    JointPath,
    SensorSuite,
    latency_steps,
    period_steps,
)
from ..simulation import INTEGRATORS, ArmPlant
from ..simulation.plant import JointFriction, MiniDrives
from .scenario import Scenario

#: Suffix of a flexible joint's name: ``<joint>_flex``.
FLEX_SUFFIX = "_flex"

#: What can integrate the true arm (``[plant] engine``).
ENGINES = ("pinocchio", "mujoco")


def build_plant(scenario: Scenario, nominal: MacroMiniModel, q0: np.ndarray) -> Plant:
    """The true arm of ``scenario``: the nominal model and ``[plant]``'s effects.

    Integrated by ``[plant] engine``: an :class:`~mmnn.simulation.ArmPlant`
    (Pinocchio), or a :class:`~mmnn.simulation.mujoco_plant.MujocoPlant`
    built from the same description.

    Args:
        scenario: the settings.
        nominal: the nominal model (what the controllers' knowledge is from).
        q0: initial actuated joint positions [rad] (the flexible joint's
            stiffness is set there).

    Raises:
        MmnnError: an invalid effect (unknown joint or link, negative
            friction, a torque limit <= 0, ...), naming its key.
    """
    if scenario.integrator not in INTEGRATORS:
        raise ScenarioError(
            f"integrator: {scenario.integrator!r} is not one of "
            f"{', '.join(INTEGRATORS)}"
        )
    settings = scenario.plant
    if settings.engine not in ENGINES:
        raise ScenarioError(
            f"[plant] engine: {settings.engine!r} is not one of {', '.join(ENGINES)}"
        )
    model = nominal.pinocchio_model
    if settings.model_error is not None:
        error = settings.model_error
        model = with_link_changes(
            model, error.mass_factor, error.inertia_factor, error.com_offset
        )
    if settings.payload is not None:
        payload = settings.payload
        model = with_payload(
            model, nominal.end_effector, payload.mass, payload.com, payload.inertia
        )
    passive, stiffness, damping = (), (), ()
    macro_joints = nominal.macro_joints
    if settings.flexible is not None:
        flex = settings.flexible
        if flex.joint not in nominal.macro_joints:
            raise InvalidParameter(
                "[plant.flexible] joint", flex.joint, "must be a macro joint"
            )
        name = flex.joint + FLEX_SUFFIX
        model = with_passive_joint(
            model, flex.joint, flex.position, name, flex.armature
        )
        split = list(nominal.macro_joints).index(flex.joint) + 1
        macro_joints = (
            *nominal.macro_joints[:split],
            name,
            *nominal.macro_joints[split:],
        )
        passive = (name,)
    true = MacroMiniModel(
        model,
        macro_joints,
        nominal.mini_joints,
        nominal.end_effector,
        nominal.task,
        nominal.urdf_path,
    )
    if settings.flexible is not None:
        stiffness, damping = _flexible_gains(scenario, true, passive[0], q0)
    friction = drives = None
    if settings.friction is not None:
        f = settings.friction
        names = nominal.joint_names
        friction = JointFriction(
            _per_joint(f.viscous, nominal, names, "[plant.friction] viscous", 0.0),
            _per_joint(f.coulomb, nominal, names, "[plant.friction] coulomb", 0.0),
            f.smoothing_velocity,
        )
    if settings.actuators is not None:
        a = settings.actuators
        limit = _per_joint(
            a.torque_limit,
            nominal,
            nominal.mini_joints,
            "[plant.actuators] torque_limit",
            np.inf,
        )
        drives = MiniDrives(limit, a.bandwidth_hz)
        if a.bandwidth_hz is not None and a.bandwidth_hz >= 0.5 / scenario.dt:
            raise InvalidParameter(
                "[plant.actuators] bandwidth_hz",
                a.bandwidth_hz,
                f"must be below Nyquist ({0.5 / scenario.dt:g} Hz)",
            )
    effects = dict(
        passive=passive,
        stiffness=stiffness,
        damping=damping,
        friction=friction,
        drives=drives,
    )
    integrator = INTEGRATORS[scenario.integrator]()
    if settings.engine == "mujoco":
        from ..simulation.mujoco_plant import MujocoPlant

        edited = _edited_joints(settings, true, passive)
        return MujocoPlant(true, integrator, inertia_from_model=edited, **effects)
    return ArmPlant(true, integrator, **effects)


def _edited_joints(settings, true: MacroMiniModel, passive) -> tuple[str, ...]:
    """The joints whose inertia the model error, the payload or a split changed."""
    model = true.pinocchio_model
    joints = set(passive)
    links = set()
    if settings.model_error is not None:
        error = settings.model_error
        links |= set(error.mass_factor) | set(error.inertia_factor)
        links |= set(error.com_offset)
    for link in links:
        frame = model.frames[model.getFrameId(link)]
        joints.add(model.names[frame.parentJoint])
    if settings.payload is not None:
        frame = model.frames[model.getFrameId(true.end_effector)]
        joints.add(model.names[frame.parentJoint])
    for name in passive:
        joints.add(model.names[model.parents[model.getJointId(name)]])
    return tuple(sorted(joints))


def _flexible_gains(scenario, true: MacroMiniModel, name: str, q0: np.ndarray):
    """Stiffness and damping of the flexible joint from its requested mode."""
    flex = scenario.plant.flexible
    if not flex.frequency_hz > 0:
        raise InvalidParameter(
            "[plant.flexible] frequency_hz", flex.frequency_hz, "> 0"
        )
    if flex.frequency_hz >= 0.5 / scenario.dt:
        raise InvalidParameter(
            "[plant.flexible] frequency_hz",
            flex.frequency_hz,
            f"must be below Nyquist ({0.5 / scenario.dt:g} Hz)",
        )
    if not flex.damping_ratio >= 0:
        raise InvalidParameter(
            "[plant.flexible] damping_ratio", flex.damping_ratio, ">= 0"
        )
    q = np.zeros(true.nq)
    index = true.joint_index(name)
    actuated = [i for i in range(true.nq) if i != index]
    q[actuated] = q0
    k, d = passive_joint_stiffness(
        true.pinocchio_model, q, name, flex.frequency_hz, flex.damping_ratio
    )
    return (k,), (d,)


def _per_joint(values, model: MacroMiniModel, joints, key: str, default: float):
    """One value per joint of ``joints`` from a table of names or groups."""
    groups = {"macro": model.macro_joints, "mini": model.mini_joints}
    out = {name: default for name in joints}
    for name in values:
        members = groups.get(name, (name,))
        for member in members:
            if member not in out:
                raise InvalidParameter(
                    key, name, f"not one of {', '.join(joints)} (or macro, mini)"
                )
    for group in ("macro", "mini"):  # groups first, single joints win
        if group in values:
            for member in groups[group]:
                if member in out:
                    out[member] = float(values[group])
    for name, value in values.items():
        if name not in groups:
            out[name] = float(value)
    array = np.array([out[name] for name in joints])
    if np.any(np.isnan(array)) or np.any(array < 0.0):
        raise InvalidParameter(key, dict(values), "every value must be >= 0")
    return array


def build_sensor(scenario: Scenario, nominal: MacroMiniModel) -> SensorSuite:
    """The cell's sensor hardware: a :class:`SensorSuite` (exact parts for ideal ones).

    Raises:
        MmnnError: a rate that does not divide the control rate, a latency
            that is not a whole number of steps or outlasts the run, an exact
            velocity with a real end-point sensor, ..., naming the key.
    """
    s, dt = scenario.sensor, scenario.dt
    ep = s.end_point
    key = "[sensor.end_point]"
    latency = _latency(ep.latency_s, dt, f"{key} latency_s", scenario.duration)
    period = period_steps(ep.rate_hz, dt, f"{key} rate_hz")
    end_point = EndPointSensor(
        nominal.task_dim,
        noise_std=ep.noise_m,
        latency=latency,
        sample_period=period,
        seed=scenario.seed + ep.seed_offset,
        dt=dt,
        exact_velocity=ep.velocity == "exact",
    )
    if ep.velocity == "exact" and not end_point.exact:
        raise ScenarioError(
            f"{key} velocity: 'exact' needs an ideal end-point sensor; use "
            "'low_pass_differentiator' with noise, latency or a slower rate"
        )
    if ep.velocity not in ("exact", "low_pass_differentiator"):
        raise ScenarioError(
            f"{key} velocity: {ep.velocity!r} is not exact or low_pass_differentiator"
        )
    macro = _joint_path(s.macro_joints, nominal.n_macro, scenario, "macro_joints")
    mini = _joint_path(s.mini_joints, len(nominal.mini_joints), scenario, "mini_joints")
    imu = None
    if s.imu is not None:
        imu = _imu(s.imu, scenario, nominal)
    return SensorSuite(nominal.n_macro, dt, end_point, macro, mini, imu)


def build_processing(scenario: Scenario, nominal: MacroMiniModel) -> ReadingProcessing:
    """What the mini's controller makes of its readings, from ``[sensor]``.

    The velocity estimates of the paths that send positions only: a joint
    path's ``"differenced"`` velocity, the end-point's low-pass
    differentiator.
    """
    s, dt = scenario.sensor, scenario.dt
    estimators = {}
    for name, settings, n in (
        ("macro_joints", s.macro_joints, nominal.n_macro),
        ("mini_joints", s.mini_joints, len(nominal.mini_joints)),
    ):
        key = f"[sensor.{name}]"
        estimators[name] = None
        if settings.velocity == "differenced":
            estimators[name] = JointVelocityEstimator(
                n,
                dt,
                period_steps(settings.rate_hz, dt, f"{key} rate_hz"),
                _below_nyquist(
                    settings.velocity_cutoff_hz, dt, f"{key} velocity_cutoff_hz"
                ),
            )
    ep = s.end_point
    velocity = None
    if ep.velocity == "low_pass_differentiator":
        key = "[sensor.end_point] velocity_cutoff_hz"
        velocity = LowPassDifferentiator(
            nominal.task_dim,
            _below_nyquist(ep.velocity_cutoff_hz, dt, key),
            dt,
            ep.velocity_damping,
        )
    return ReadingProcessing(
        nominal.n_macro,
        len(nominal.mini_joints),
        nominal.task_dim,
        dt,
        s.macro_joints.velocity,
        s.mini_joints.velocity,
        estimators["macro_joints"],
        estimators["mini_joints"],
        velocity,
        imu=s.imu is not None,
    )


def path_knowledge(scenario: Scenario, processing: ReadingProcessing) -> dict:
    """What the mini knows of each data path: its rate and its signal's filter delay.

    A reported velocity lags its positions by the reporting controller's
    filter and half a control step (its backward difference); a
    differenced one by the controller's own estimate; an IMU's readings by
    the anti-alias filter. How late the samples arrive the controller reads
    from their time stamps.
    """
    s, dt = scenario.sensor, scenario.dt
    out = {}
    for name, settings, estimator in (
        ("macro_joints", s.macro_joints, processing.macro_estimator),
        ("mini_joints", s.mini_joints, processing.mini_estimator),
    ):
        period = period_steps(settings.rate_hz, dt, f"[sensor.{name}] rate_hz")
        if settings.velocity == "reported":
            delay = butterworth_delay(settings.velocity_cutoff_hz, dt) + 0.5 * dt
        elif settings.velocity == "differenced":
            delay = estimator.delay
        else:
            delay = 0.0
        out[name] = PathKnowledge(period, delay)
    ep = s.end_point
    out["end_point"] = PathKnowledge(
        period_steps(ep.rate_hz, dt, "[sensor.end_point] rate_hz")
    )
    if s.imu is not None:
        out["imu"] = PathKnowledge(
            period_steps(s.imu.rate_hz, dt, "[sensor.imu] rate_hz"),
            butterworth_delay(s.imu.bandwidth_hz, dt),
        )
    else:
        out["imu"] = PathKnowledge()
    return out


def _latency(seconds: float, dt: float, key: str, duration: float) -> int:
    steps = latency_steps(seconds, dt, key)
    if steps * dt >= duration:
        raise InvalidParameter(key, seconds, f"outlasts the run ({duration:g} s)")
    return steps


def _below_nyquist(frequency: float, dt: float, key: str) -> float:
    """A filter running at the control rate must cut below its Nyquist."""
    if not frequency < 0.5 / dt:
        raise ScenarioError(
            f"{key}: {frequency} Hz is not below the Nyquist frequency "
            f"{0.5 / dt:g} Hz of the {1.0 / dt:g} Hz control loop the filter runs in"
        )
    return frequency


def _joint_path(settings, n: int, scenario: Scenario, name: str) -> JointPath:
    key, dt = f"[sensor.{name}]", scenario.dt
    if settings.velocity == "reported":
        _below_nyquist(settings.velocity_cutoff_hz, dt, f"{key} velocity_cutoff_hz")
    return JointPath(
        n,
        dt,
        period=period_steps(settings.rate_hz, dt, f"{key} rate_hz"),
        latency=_latency(settings.latency_s, dt, f"{key} latency_s", scenario.duration),
        counts_per_rev=settings.counts_per_rev,
        velocity=settings.velocity,
        velocity_cutoff=settings.velocity_cutoff_hz,
    )


def _imu(settings, scenario: Scenario, nominal: MacroMiniModel):
    key, dt = "[sensor.imu]", scenario.dt
    _below_nyquist(settings.bandwidth_hz, dt, f"{key} bandwidth_hz")
    return BaseImu(
        dt,
        nominal.mini_base_frame,
        nominal.gravity,
        settings.accel_noise_density,
        settings.gyro_noise_density,
        settings.accel_bias_std,
        settings.accel_bias_walk,
        settings.gyro_bias_std,
        settings.gyro_bias_walk,
        settings.bandwidth_hz,
        period=period_steps(settings.rate_hz, dt, f"{key} rate_hz"),
        latency=_latency(settings.latency_s, dt, f"{key} latency_s", scenario.duration),
        seed=scenario.seed + settings.seed_offset,
    )
