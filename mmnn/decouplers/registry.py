"""Every decoupler mmnn has, by name: its settings class and its builder.

``DECOUPLERS[name]`` is a :class:`DecouplerType`. A scenario names one in
``[decoupler] type`` and may give each its own table ``[decoupler.<name>]``,
read into that type's settings class. To add a decoupler: write its
settings dataclass and ``build(settings, context)`` in a module of its own,
and add one line to :data:`DECOUPLERS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from .._validation import positive_vector
from ..baselines import OracleDecoupler, SensorLimitedFloor
from ..controllers import MiniTaskSpaceController, NoDecoupler
from ..errors import MmnnError, ScenarioError
from ..estimators import dob, eso, feedforward, tde
from ..interfaces import Decoupler, DecouplerContext, MiniController
from ..networks import (
    InputSpace,
    NetworkInputs,
    PredictionErrorSettings,
    RBFSettings,
    build_prediction_error_decoupler,
    build_rbf_decoupler,
)
from ..networks.prediction_error import PredictedSignals
from ..networks.settings import RBFLayerSettings
from ..simulation.log import SimulationLog
from .settings import DEFAULT_INPUTS


@dataclass(frozen=True)
class NoSettings:
    """A decoupler type without settings of its own (its table must be empty)."""


@dataclass(frozen=True)
class DecouplerType:
    """One registered decoupler.

    Attributes:
        settings: the dataclass of its ``[decoupler.<name>]`` table.
        build: ``build(settings, context) -> Decoupler``.
        label: how tables and figures name it.
        privileged: it is a reference that needs the true plant (the
            simulator hands it over through the observer hook).
        controller: for a reference that replaces the mini's law (the
            floor): ``controller(law, settings, context) -> MiniController``.
    """

    settings: type
    build: Callable[[object, DecouplerContext], Decoupler]
    label: str
    privileged: bool = False
    controller: Callable[..., MiniController] | None = None


def _none(settings, context: DecouplerContext) -> Decoupler:
    return NoDecoupler(context.task_dim)


def _oracle(settings, context: DecouplerContext) -> Decoupler:
    return OracleDecoupler(context.task_dim, context.dt)


def _floor_controller(law: MiniTaskSpaceController, settings, context):
    return SensorLimitedFloor(law, context.dt)


def _rbf(settings: RBFSettings, context: DecouplerContext) -> Decoupler:
    inputs = context.network_inputs()
    return build_rbf_decoupler(
        settings, inputs, context.task_dim, context.dt, _trajectory(settings, context)
    )


def _prediction_error(
    settings: PredictionErrorSettings, context: DecouplerContext
) -> Decoupler:
    inputs = context.network_inputs()
    names = context.space.expand(settings.modulators)
    modulators = context.space.select(
        names, {n: context.ranges.get(n, (-1.0, 1.0)) for n in names}, context.dt
    )
    return build_prediction_error_decoupler(
        settings,
        inputs,
        modulators,
        context.gains,
        context.dt,
        latency=context.end_point_latency,
        trajectory_inputs=_trajectory(settings, context),
        predicted=PredictedSignals(
            names,
            context.space.macro_joints + context.space.mini_joints,
            context.dt,
            [modulator_lag(name, context) for name in names],
            settings.window,
            settings.order,
            [modulator_timing(name, context) for name in names],
        ),
        prior=_prior(settings, context),
        n_mini=len(context.space.mini_joints),
    )


def _prior(settings: PredictionErrorSettings, context: DecouplerContext):
    """The default decoupler's model-based prior, or None."""
    if settings.prior == "none":
        return None
    if settings.prior == "mini_model":
        defaults = feedforward.FeedforwardSettings()
        return feedforward.build(
            dataclasses.replace(defaults, window=settings.window, order=settings.order),
            context,
        )
    raise ScenarioError(
        f"[decoupler.prediction_error] prior: {settings.prior!r} is not none or "
        "mini_model"
    )


def modulator_lag(name: str, context: DecouplerContext) -> float:
    """How far ahead of its newest reading a modulator is wanted [s].

    A joint acceleration ``a[j]`` comes from velocity readings late by their
    positions' age and their velocity filter's delay; an IMU channel by the
    IMU's age; and the command it shapes acts over the coming step (half a
    step more).
    """
    if name.startswith("a["):
        return context.joint_age + context.joint_velocity_delay + 0.5 * context.dt
    if name.startswith(("acc[", "gyro[")):
        return context.imu_age + 0.5 * context.dt
    return 0.5 * context.dt


def modulator_timing(name: str, context: DecouplerContext) -> tuple[int, int]:
    """The ``(period, latency)`` of a modulator's data path [control steps]."""
    if name.startswith("a["):
        return context.joint_period, context.joint_latency
    if name.startswith(("acc[", "gyro[")):
        return context.imu_period, context.imu_latency
    return 1, 0


#: Every decoupler, by the name a scenario gives it.
DECOUPLERS: dict[str, DecouplerType] = {
    "none": DecouplerType(NoSettings, _none, "none"),
    "rbf": DecouplerType(RBFSettings, _rbf, "paper's RBF (eqs. 17-19, 29-30)"),
    "prediction_error": DecouplerType(
        PredictionErrorSettings, _prediction_error, "mmnn default (prediction error)"
    ),
    "oracle": DecouplerType(
        NoSettings, _oracle, "oracle (full model, causal)", privileged=True
    ),
    "floor": DecouplerType(
        NoSettings,
        _none,
        "sensor-limited floor (non-causal)",
        privileged=True,
        controller=_floor_controller,
    ),
    "dob": DecouplerType(dob.DOBSettings, dob.build, "disturbance observer (DOB)"),
    "tde": DecouplerType(tde.TDESettings, tde.build, "time-delay estimation (TDE)"),
    "eso": DecouplerType(eso.ESOSettings, eso.build, "extended state observer (ESO)"),
    "feedforward": DecouplerType(
        feedforward.FeedforwardSettings,
        feedforward.build,
        "mini-model feedforward",
    ),
}

#: What a scenario without ``[decoupler] type`` runs.
DEFAULT_DECOUPLER = "prediction_error"

#: The decouplers the league compares, in the tables' order: no decoupler,
#: the paper's, mmnn's default, the alternatives, then the privileged
#: references. A new type enters ``mmnn paper`` and the frequency sweep here.
LEAGUE: tuple[str, ...] = (
    "none",
    "rbf",
    "prediction_error",
    "dob",
    "tde",
    "eso",
    "feedforward",
    "oracle",
    "floor",
)


def owner_of(key: str) -> list[str]:
    """The decoupler types whose settings have a field named ``key``."""
    return [
        name
        for name, entry in DECOUPLERS.items()
        if key in {f.name for f in fields(entry.settings)}
    ]


def _trajectory(settings: RBFLayerSettings, context: DecouplerContext):
    """Raw inputs of a recorded run, for ``centers = "trajectory"``; else None."""
    if settings.centers != "trajectory":
        return None
    if settings.trajectory is None:
        raise ScenarioError(
            "trajectory: centers = 'trajectory' needs the path of a "
            "timeseries.npz to take the centres from"
        )
    log = SimulationLog.load(context.resolve(settings.trajectory))
    return recorded_inputs(log, context.space, context.network_inputs())


def recorded_inputs(
    log: SimulationLog, space: InputSpace, inputs: NetworkInputs
) -> np.ndarray:
    """Raw inputs a recorded run visited, (steps, d).

    Raises:
        MmnnError: the log is of another arm.
    """
    joints = space.macro_joints + space.mini_joints
    if tuple(log.joint_names) != joints:
        raise MmnnError(
            f"recorded run is of joints {list(log.joint_names)}, the model has "
            f"{list(joints)}"
        )
    inputs.reset()
    rows = [inputs.raw(meas, x_ref) for meas, x_ref in log.measurements()]
    inputs.reset()
    return np.array(rows)


def build_decoupler(
    kind: str,
    arm,
    *,
    dt: float,
    kp,
    kd,
    lam,
    q0,
    settings=None,
    inputs=DEFAULT_INPUTS,
    ranges=None,
    spans=None,
    end_point_latency: int = 0,
) -> Decoupler:
    """Build any registered decoupler for an arm, in one call.

    For example, mmnn's default for a custom model held around ``q0``::

        decoupler = build_decoupler(
            "prediction_error", model, dt=1e-3, kp=400, kd=40, lam=20, q0=q0,
            spans={"q[macro]": 0.1, "v[macro]": 0.5},
        )

    Args:
        kind: a name of :data:`DECOUPLERS`.
        arm: the :class:`~mmnn.MacroMiniModel` (only its joint names, task
            dimension and initial end-point are read).
        dt: control period [s].
        kp: the mini's task stiffness [1/s^2] (scalar or per axis).
        kd: the mini's task damping [1/s].
        lam: the mini's filtered-error bandwidth [1/s].
        q0: initial joint positions [rad] (the reference is the end-point
            there; spans are taken around the inputs' values there).
        settings: the type's settings; its defaults if None.
        inputs: selected inputs.
        ranges: declared ranges per input.
        spans: half-widths around the initial values.
        end_point_latency: the end-point sensor's latency [control steps].

    Returns:
        The decoupler. A privileged one (``oracle``) still needs the true
        plant, which the :class:`~mmnn.simulation.Simulator` hands over when
        it is listed among its observers.
    """
    if kind not in DECOUPLERS:
        raise ScenarioError(f"decoupler {kind!r} is not one of {', '.join(DECOUPLERS)}")
    entry = DECOUPLERS[kind]
    space = InputSpace.of(arm)
    q0 = np.asarray(q0, dtype=float)
    x0 = arm.task_position(q0)
    initial = space.values(q0, np.zeros_like(q0), x0, x0)
    m = space.task_dim
    context = DecouplerContext(
        space,
        arm.mini_knowledge(),
        dt,
        positive_vector(kp, m, "mini kp"),
        positive_vector(kd, m, "mini kd"),
        positive_vector(lam, m, "mini lam"),
        inputs=tuple(inputs),
        ranges=space.ranges(ranges or {}, spans or {}, initial),
        end_point_latency=end_point_latency,
    )
    return entry.build(settings if settings is not None else entry.settings(), context)
