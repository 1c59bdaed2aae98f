"""Every decoupler mmnn has, by name: its settings class and its builder.

``DECOUPLERS[name]`` is a :class:`DecouplerType`. A scenario names one in
``[decoupler] type`` and may give each its own table ``[decoupler.<name>]``,
read into that type's settings class. To add a decoupler: write its
settings dataclass and ``build(settings, context)`` in a module of its own,
and add one line to :data:`DECOUPLERS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from .._validation import positive_vector
from ..baselines import OracleDecoupler, SensorLimitedFloor
from ..controllers import NoDecoupler
from ..errors import MmnnError, ScenarioError
from ..estimators import dob, eso, feedforward, tde
from ..interfaces import Decoupler, DecouplerContext, PathKnowledge
from ..networks import (
    InputSpace,
    NetworkInputs,
    PredictionErrorSettings,
    RBFSettings,
    build_prediction_error_decoupler,
    build_rbf_decoupler,
)
from ..networks.adaptive_feedforward import AdaptiveFeedforward
from ..networks.model_regressor import ModelRegressor
from ..networks.prediction_error import PredictedSignals
from ..networks.settings import RBFLayerSettings
from ..networks.supervisor import Supervisor
from ..signals import PATHS
from ..simulation.log import SimulationLog

#: The inputs a decoupler reads when a scenario names none: the macro's
#: joint angles and velocities, the coupling's main drivers.
DEFAULT_INPUTS: tuple[str, ...] = ("q[macro]", "v[macro]")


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
        reference: for a privileged reference (the oracle, the floor),
            ``reference(settings, controller, context)``: it runs the mini's
            controller (built with :attr:`build`'s decoupler, unused) on the
            simulator's side of the knowledge boundary.
    """

    settings: type
    build: Callable[[object, DecouplerContext], Decoupler]
    label: str
    privileged: bool = False
    reference: Callable[..., object] | None = None


def _none(settings, context: DecouplerContext) -> Decoupler:
    return NoDecoupler(context.task_dim)


def _oracle(settings, controller, context: DecouplerContext):
    return OracleDecoupler(controller, context.dt)


def _floor(settings, controller, context: DecouplerContext):
    return SensorLimitedFloor(controller, context.dt)


def _rbf(settings: RBFSettings, context: DecouplerContext) -> Decoupler:
    inputs = context.network_inputs()
    return build_rbf_decoupler(
        settings, inputs, context.task_dim, context.dt, _trajectory(settings, context)
    )


def _prediction_error(
    settings: PredictionErrorSettings, context: DecouplerContext
) -> Decoupler:
    if settings.regressor == "model":
        return _model_prediction_error(settings, context)
    if settings.regressor != "rbf":
        raise ScenarioError(
            f"[decoupler.prediction_error] regressor: {settings.regressor!r} is not "
            "model or rbf"
        )
    inputs = context.network_inputs()
    names = context.space.expand(settings.modulators)
    modulators = context.space.select(
        names, {n: context.ranges.get(n, (-1.0, 1.0)) for n in names}, context.dt
    )
    space = context.space
    return build_prediction_error_decoupler(
        settings,
        inputs,
        modulators,
        context.gains,
        context.dt,
        trajectory_inputs=_trajectory(settings, context),
        predicted=PredictedSignals(
            names,
            space.macro_joints + space.mini_joints,
            len(space.macro_joints),
            context.dt,
            settings.window,
            settings.order,
            context.paths,
        ),
        prior=_prior(settings, context),
        n_mini=len(space.mini_joints),
    )


def _model_prediction_error(
    settings: PredictionErrorSettings, context: DecouplerContext
) -> Decoupler:
    """The default decoupler on the model regressor: no input space to declare."""
    if settings.prior != "mini_model":
        raise ScenarioError(
            "[decoupler.prediction_error] prior: the model regressor starts from "
            f"the mini model's prediction (mini_model), not {settings.prior!r}; "
            'regressor = "rbf" learns it all'
        )
    regressor = ModelRegressor(
        context.mini_model,
        context.dt,
        context.joint_velocity_delay,
        settings.window,
        settings.order,
        context.joint_period,
        settings.lead,
        settings.lead_cutoff,
        settings.lead_window,
        settings.safe_window or None,
    )
    kp, kd, lam = context.gains
    safe = (
        f"the macro's acceleration fitted over {settings.safe_window} readings "
        f"instead of {settings.window}"
        if settings.safe_window
        else None
    )
    return AdaptiveFeedforward(
        regressor,
        kp,
        kd,
        lam,
        context.dt,
        filter_cutoff=settings.filter_cutoff,
        memory=settings.memory,
        initial_covariance=settings.initial_covariance_in_force,
        friction_velocity=settings.friction_velocity or None,
        torque_scale=context.mini_model.weight_torque(),
        n_mini=len(context.space.mini_joints),
        command_features=settings.command_features,
        supervisor=Supervisor(kp, kd, context.dt, safe_setting=safe)
        if settings.supervisor
        else None,
    )


def _prior(settings: PredictionErrorSettings, context: DecouplerContext):
    """The default decoupler's model-based prior, or None."""
    if settings.prior == "none":
        return None
    if settings.prior == "mini_model":
        prior = feedforward.FeedforwardSettings(
            prediction=settings.prior_prediction,
            window=settings.window
            if settings.prior_window is None
            else settings.prior_window,
            order=settings.order
            if settings.prior_order is None
            else settings.prior_order,
        )
        return feedforward.build(prior, context)
    raise ScenarioError(
        f"[decoupler.prediction_error] prior: {settings.prior!r} is not none or "
        "mini_model"
    )


#: Every decoupler, by the name a scenario gives it.
DECOUPLERS: dict[str, DecouplerType] = {
    "none": DecouplerType(NoSettings, _none, "none"),
    "rbf": DecouplerType(RBFSettings, _rbf, "paper's RBF (eqs. 17-19, 29-30)"),
    "prediction_error": DecouplerType(
        PredictionErrorSettings, _prediction_error, "mmnn default (prediction error)"
    ),
    "oracle": DecouplerType(
        NoSettings,
        _none,
        "oracle (full model, causal)",
        privileged=True,
        reference=_oracle,
    ),
    "floor": DecouplerType(
        NoSettings,
        _none,
        "sensor-limited floor (non-causal)",
        privileged=True,
        reference=_floor,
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
    rows = [inputs.raw(meas, x_ref).copy() for meas, x_ref in log.measurements()]
    inputs.reset()
    return np.concatenate(rows) if rows else np.zeros((0, inputs.size))


def decoupler_context(
    space: InputSpace,
    mini_model,
    dt: float,
    kp,
    kd,
    lam,
    inputs=DEFAULT_INPUTS,
    ranges=None,
    spans=None,
    initial=None,
    paths=None,
    source_dir=None,
) -> DecouplerContext:
    """The one way a :class:`DecouplerContext` is made: checked, ranges resolved.

    Args:
        space: the arm's input space.
        mini_model: the mini's own model.
        dt: control period [s].
        kp: the mini's task stiffness [1/s^2] (scalar or per axis).
        kd: the mini's task damping [1/s].
        lam: the mini's filtered-error bandwidth [1/s].
        inputs: selected inputs.
        ranges: declared ranges per input (or group).
        spans: half-widths around the initial values.
        initial: every input's value at the start (for the spans).
        paths: what the mini knows of each data path (ideal paths by
            default).
        source_dir: where relative paths in settings are resolved from.
    """
    m = space.task_dim
    return DecouplerContext(
        space,
        mini_model,
        dt,
        positive_vector(kp, m, "mini kp"),
        positive_vector(kd, m, "mini kd"),
        positive_vector(lam, m, "mini lam"),
        inputs=tuple(inputs),
        ranges=space.ranges(ranges or {}, spans or {}, initial),
        paths=dict(paths) if paths is not None else {p: PathKnowledge() for p in PATHS},
        source_dir=source_dir,
    )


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
) -> Decoupler:
    """Build any registered decoupler for an arm, in one call.

    For example, mmnn's default for a custom model held around ``q0``::

        decoupler = build_decoupler(
            "prediction_error", model, dt=1e-3, kp=400, kd=40, lam=20, q0=q0,
            spans={"q[macro]": 0.1, "v[macro]": 0.5},
        )

    Args:
        kind: a name of :data:`DECOUPLERS` (not a privileged reference).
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
        ranges: declared ranges per input (or pass ``spans``).
        spans: half-widths around the initial values.

    Returns:
        The decoupler, for one environment, with ideal data paths.
    """
    if kind not in DECOUPLERS:
        raise ScenarioError(f"decoupler {kind!r} is not one of {', '.join(DECOUPLERS)}")
    entry = DECOUPLERS[kind]
    if entry.privileged:
        raise ScenarioError(
            f"decoupler {kind!r} is a privileged reference: it needs the true plant "
            "and is built with a scenario (mmnn.experiments.build_experiment)"
        )
    space = InputSpace.of(arm)
    q0 = np.asarray(q0, dtype=float)
    x0 = arm.task_position(q0)
    context = decoupler_context(
        space,
        arm.mini_knowledge(),
        dt,
        kp,
        kd,
        lam,
        inputs,
        ranges,
        spans,
        space.values(q0, np.zeros_like(q0), x0, x0),
    )
    return entry.build(settings if settings is not None else entry.settings(), context)
