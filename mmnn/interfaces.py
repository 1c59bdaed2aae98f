r"""The shapes of the pieces a simulation is made of.

The simulator (:class:`mmnn.simulation.Simulator`) uses only what is
declared here. Each piece sees only what the real one would, and steps N
environments at once (its arrays have a leading environment axis):

- :class:`Plant`: the true dynamics. It may differ from the nominal model
  the controllers' knowledge comes from (model error, a payload, friction,
  actuators, a flexible macro) and may carry states of its own; everything
  outside it speaks of the actuated joints only.
- :class:`Sensor`: the cell's sensor hardware; delivers samples of the true
  state as :class:`~mmnn.signals.Readings`.
- :class:`MacroController`: the macro's closed box; reads its own joints.
- :class:`MiniSide`: what drives the mini: the :class:`mmnn.Controller`
  (readings in, torques out), or a privileged reference.
- :class:`Decoupler`: the term NN of eq. (17), from the controller's
  :class:`~mmnn.signals.Measurement` and the task errors its law computed
  (:class:`TaskErrors`).
- :class:`PlantTruth`: what a privileged observer may ask of the true
  plant (its dynamics, passive joints, applied torques); a plant offers it
  as ``truth``, or none.
- :class:`PlantObserver`: the one hook through which a privileged reference
  (the oracle, the floor) is given the plant's truth at every step. Nothing
  else sees it but the IMU (the true motion) and the log.
- :class:`Integrator`: advances the plant's ODE over one step.

:class:`DecouplerContext` is what a decoupler is built from: the mini's
side of the cell only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from .signals import PATHS, Measurement, Readings

if TYPE_CHECKING:  # pragma: no cover - annotations only
    from .model.macro_mini import MacroMiniModel
    from .model.mini import MiniModel
    from .networks.inputs import InputSpace, NetworkInputs

#: Joint accelerations of the plant for every row, ``accel(q, v, tau, out)``.
Acceleration = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]

__all__ = [
    "Acceleration",
    "Decoupler",
    "DecouplerContext",
    "Integrator",
    "MacroController",
    "Measurement",
    "MiniCommand",
    "MiniSide",
    "PathKnowledge",
    "Plant",
    "PlantObserver",
    "PlantSnapshot",
    "PlantTruth",
    "Readings",
    "Sensor",
    "TaskErrors",
]


class TaskErrors:
    r"""What the mini's law computed at one tick before asking the decoupler.

    The law's own object, refreshed in place every tick (read it, do not
    keep it); every array has one row per environment.

    Attributes:
        t: time of the readings [s].
        x_r: task reference :math:`x_r`, (N, m) [m].
        xd_r: reference velocity, (N, m) [m/s].
        xdd_r: reference acceleration, (N, m) [m/s^2].
        error: :math:`e = x_r - \hat x`, from the measurement, (N, m) [m].
        error_rate: :math:`\dot e = \dot x_r - \hat{\dot x}`, (N, m) [m/s].
        filtered_error: :math:`e_v = \dot e + \lambda e` (eqs. 13-14),
            (N, m) [m/s].
        desired_acceleration: :math:`a_{des} = \ddot x_r + K_d\dot e + K_p e`,
            the task acceleration eq. (17) asks for before NN, (N, m) [m/s^2].
        model_terms: the mini's own model at the readings
            (:class:`mmnn.MiniTerms` of (N, ...) arrays: its inertia,
            nonlinear effects, Jacobian, J-dot v).
    """

    __slots__ = (
        "desired_acceleration",
        "error",
        "error_rate",
        "filtered_error",
        "model_terms",
        "t",
        "x_r",
        "xd_r",
        "xdd_r",
    )

    def __init__(
        self,
        t,
        x_r,
        xd_r,
        xdd_r,
        error,
        error_rate,
        filtered_error,
        desired_acceleration,
        model_terms=None,
    ):
        self.t, self.x_r, self.xd_r, self.xdd_r = t, x_r, xd_r, xdd_r
        self.error, self.error_rate = error, error_rate
        self.filtered_error = filtered_error
        self.desired_acceleration = desired_acceleration
        self.model_terms = model_terms

    def rows(self, start: int, stop: int) -> TaskErrors:
        """The rows ``start:stop`` (views, not copies)."""
        part = slice(start, stop)
        terms = self.model_terms
        return TaskErrors(
            self.t,
            self.x_r[part],
            self.xd_r[part],
            self.xdd_r[part],
            self.error[part],
            self.error_rate[part],
            self.filtered_error[part],
            self.desired_acceleration[part],
            None if terms is None else type(terms)(*(a[part] for a in terms)),
        )


class MiniCommand(NamedTuple):
    """One step of the mini's side: the torque and what the log records.

    Attributes:
        torque: mini joint torques, (N, n_mini) [N m].
        correction: the decoupler's output NN (eq. 17), (N, m) [m/s^2].
        filtered_error: :math:`e_v` from the measurements, (N, m) [m/s].
        condition_number: 2-norm condition number of the task Jacobian, (N,).
    """

    torque: np.ndarray
    correction: np.ndarray
    filtered_error: np.ndarray
    condition_number: np.ndarray


class PlantSnapshot(NamedTuple):
    """The true plant at the start of a control step (privileged).

    Attributes:
        t: time [s].
        q: actuated joint positions, (N, nv) [rad].
        v: actuated joint velocities, (N, nv) [rad/s].
        x: true end-point position on the task axes, (N, m) [m].
        xd: true end-point velocity, (N, m) [m/s].
        tau_other: every torque on the actuated joints this step except the
            mini controller's: the macro controller's and the disturbance,
            (N, nv) [N m].
        rows: which environments of the plant these rows are.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    tau_other: np.ndarray
    rows: slice = slice(None)


class Integrator(Protocol):
    r"""One fixed step of :math:`\dot q = v,\ \dot v = a(q, v, \tau)`, every row."""

    name: str

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt``, ``tau`` held: ``(q_next, v_next, a_start)``, (N, n)."""


class Plant(Protocol):
    """The true dynamics of the arm, and its state, for N environments.

    What every plant must provide: its state, a step, and the task frame.
    What only a privileged observer may ask of the true arm (its dynamics,
    passive joints, the torque its drives applied) is its :class:`PlantTruth`,
    which a plant may offer as ``truth``; without one, the privileged
    references and the sensors that sense the true motion refuse to run on
    it, and the log records the command as the applied torque.

    Attributes:
        n_env: number of environments.
        nv: number of actuated joints (macro first, then mini).
        n_macro: number of macro joints.
        task_dim: task dimension m.
        joint_names: the actuated joints' names, in state order.
        q: actuated joint positions of the current state, (N, nv) [rad].
        v: actuated joint velocities, (N, nv) [rad/s].
    """

    n_env: int
    nv: int
    n_macro: int
    task_dim: int
    joint_names: tuple[str, ...]
    q: np.ndarray
    v: np.ndarray

    def reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Set the state to (q0, v0), (nv,) or (N, nv)."""

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True end-point position (N, m) [m] and velocity (N, m) [m/s]."""

    def step(
        self, command: np.ndarray, disturbance: np.ndarray, dt: float
    ) -> np.ndarray:
        """Advance by ``dt`` with the controllers' command and the disturbance held.

        Args:
            command: the controllers' torques, (N, nv) [N m].
            disturbance: external torque, (N, nv) [N m].
            dt: step [s].

        Returns:
            The actuated joints' accelerations at the start of the step,
            (N, nv) [rad/s^2].
        """

    def keep(self, rows: np.ndarray) -> None:
        """Keep the environments ``rows`` (a run that ended leaves)."""


class PlantTruth(Protocol):
    r"""What a privileged observer may ask of the true plant (N environments).

    The observer side of the knowledge boundary: the simulator hands it to
    the privileged references (:class:`PlantObserver`), to the sensors that
    sense the true motion (an IMU) and to the log. "Full" arrays are in the
    true model's coordinates: the actuated joints and any passive one.

    Attributes:
        model: the true arm's :class:`mmnn.MacroMiniModel` (passive joints
            included), for the analysis of a log.
        passive_names: the passive joints' names (a flexible macro).
        actuated_indices: the actuated joints' indices in the full state.
        mini_indices: the mini joints' indices in the full state.
        tau_applied: what the actuators applied over the last step (its
            mean), (N, nv) [N m].
        passive_state: the passive joints' positions [rad] and velocities
            [rad/s] now, (N, 2 k); k = 0 for a rigid arm.
        passive_accel: their accelerations at the start of the last step,
            (N, k) [rad/s^2].
    """

    model: MacroMiniModel
    passive_names: tuple[str, ...]
    actuated_indices: np.ndarray
    mini_indices: np.ndarray
    tau_applied: np.ndarray
    passive_state: np.ndarray
    passive_accel: np.ndarray

    def full_states(
        self, q: np.ndarray, v: np.ndarray, rows: slice = slice(None)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actuated (q, v) (n, nv) of the environments ``rows``, with passive state."""

    def dynamics_rows(self, q_full, v_full, rows: slice, out: tuple) -> None:
        r"""True M, h, task J and :math:`\dot J v` of the environments ``rows``.

        ``out`` is ``(mass, bias, jacobian, jdv)`` (n, ...) arrays, written;
        the bias is every torque but the actuators' and the disturbance's.
        """

    def forward_dynamics_rows(self, q_full, v_full, tau_full, rows: slice, out):
        """True joint accelerations of the environments ``rows`` for full torques."""

    def coupling_residual(
        self,
        q: np.ndarray,
        v: np.ndarray,
        a_macro: np.ndarray,
        out: np.ndarray,
        rows: slice = slice(None),
    ) -> None:
        """The true coupling (eqs. 5, 20) at actuated (q, v), into ``out`` (n, m)."""

    def base_motion(self, frame: str):
        """Acceleration (world), angular velocity (frame axes), rotation of a frame.

        The motion now of every environment; (N, 3), (N, 3), (N, 3, 3).
        """


class Sensor(Protocol):
    """The cell's sensor hardware: what the mini's controller is delivered.

    Attributes:
        exact: True when every reading is the true state, every step (the
            log then does not store them twice).
    """

    exact: bool

    def reset(self) -> None:
        """Restart noise from its seed and forget the samples in flight."""

    def readings(self) -> Readings:
        """Empty readings of this hardware's layout."""

    def measure(
        self,
        step: int,
        q: np.ndarray,
        v: np.ndarray,
        x: np.ndarray,
        xd: np.ndarray,
        out: Readings,
        truth: PlantTruth | None = None,
    ) -> None:
        """Sample the true state (N rows) at control ``step``; deliver into ``out``.

        ``truth`` is the true plant's :class:`PlantTruth`, for hardware that
        senses its motion directly (an IMU): the sensors are part of the
        simulated world.
        """

    def describe(self, e: int = 0) -> dict:
        """Environment ``e``'s hardware: macro_joints, mini_joints, end_point, imu."""

    def keep(self, rows: np.ndarray) -> None:
        """Keep the environments ``rows``."""


class MacroController(Protocol):
    """The macro's closed controller: its own joints in, its torques out."""

    def reset(self) -> None:
        """Forget any internal state."""

    def compute_torque(
        self, t: float, q_macro: np.ndarray, v_macro: np.ndarray
    ) -> np.ndarray:
        """Macro joint torques (N, n_macro) [N m] from the macro's own encoders."""

    def keep(self, rows: np.ndarray) -> None:
        """Keep the environments ``rows``."""


class Decoupler(Protocol):
    """The task-space correction NN of eq. (17), for N environments.

    Attributes:
        task_dim: task dimension m.
        weights: what it learns, (N, n_features, m), recorded by the log;
            None for a decoupler that learns no weights.
    """

    task_dim: int
    weights: np.ndarray | None

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """NN for this tick, (N, m) [m/s^2] (valid until the next call).

        Called exactly once per control tick; adaptive decouplers update
        their state here.
        """

    def reset(self) -> None:
        """Return to the initial state."""


class MiniSide(Protocol):
    """What drives the mini's joints: a :class:`mmnn.Controller`, or a reference.

    The simulator ticks it once per control step with the readings the
    hardware delivered. A privileged reference (the oracle, the floor) also
    has ``observe_plant``.

    Attributes:
        measurement: this tick's signals (:class:`~mmnn.signals.Measurement`).
        correction: this tick's NN, (N, m) [m/s^2].
        condition: the task Jacobian's condition number, (N,).
        weights: what it learns, (N, n_features, m), or None.
    """

    measurement: Measurement
    correction: np.ndarray
    condition: np.ndarray
    weights: np.ndarray | None

    def reset(self) -> None:
        """Forget every estimate and learned weight."""

    def tick(self, t: float, readings: Readings, strict: bool = True) -> np.ndarray:
        """The mini torques for this tick, (N, n_mini) [N m]."""

    def singular(self) -> np.ndarray:
        """Environments whose task Jacobian was singular this tick, (N,) bool."""

    def keep(self, rows: np.ndarray) -> None:
        """Keep the environments ``rows``."""


class PlantObserver(Protocol):
    """A privileged reference: handed the true plant before each mini step."""

    def observe_plant(self, truth: PlantTruth, snapshot: PlantSnapshot) -> None:
        """The true plant's :class:`PlantTruth` and its state at this step's start."""


@dataclass(frozen=True)
class PathKnowledge:
    """What the mini knows of one data path from its specification (data sheet).

    How late each sample arrives it reads from the samples' time stamps.

    Attributes:
        period: control steps between the path's samples (its rate).
        delay: how much the signal lags its sample beyond the sample's age
            [s]: the velocity filter's group delay of a joint path, the
            anti-alias filter's of an IMU; 0 for an exact signal.
    """

    period: int = 1
    delay: float = 0.0


@dataclass(frozen=True)
class DecouplerContext:
    """Everything a decoupler builder is given: the mini's side of the cell.

    Nothing here describes the macro's inertia or the true plant: the input
    space (signal names), the selected inputs with their declared ranges,
    the mini's own model and gains, the control period, and what the mini
    knows of its data paths (their rates and filters).

    Attributes:
        space: the arm's :class:`~mmnn.networks.InputSpace`.
        mini_model: the mini's own model (:class:`mmnn.MiniModel`), placed
            on the flange by the macro's joint readings.
        dt: control period [s].
        kp: the mini's task stiffness per axis, (m,) [1/s^2].
        kd: the mini's task damping per axis, (m,) [1/s].
        lam: the mini's filtered-error bandwidth per axis, (m,) [1/s].
        inputs: selected inputs (groups allowed).
        ranges: declared range per single input (ranges and spans resolved).
        paths: what the mini knows of each data path, by name
            (:data:`mmnn.signals.PATHS`).
        source_dir: directory relative paths in settings are resolved from.
    """

    space: InputSpace
    mini_model: MiniModel
    dt: float
    kp: np.ndarray
    kd: np.ndarray
    lam: np.ndarray
    inputs: tuple[str, ...]
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    paths: Mapping[str, PathKnowledge] = field(
        default_factory=lambda: {p: PathKnowledge() for p in PATHS}
    )
    source_dir: Path | None = None

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return self.space.task_dim

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The mini's ``(kp, kd, lam)``."""
        return self.kp, self.kd, self.lam

    @property
    def joint_period(self) -> int:
        """Control steps between the macro's joint samples."""
        return self.paths["macro_joints"].period

    @property
    def joint_velocity_delay(self) -> float:
        """How much the macro's reported velocity lags its positions [s]."""
        return self.paths["macro_joints"].delay

    @property
    def imu(self) -> bool:
        """Whether the cell has a base IMU."""
        return self.space.imu

    def network_inputs(self) -> NetworkInputs:
        """The selected inputs with their normalisation."""
        return self.space.select(self.inputs, self.ranges, self.dt)

    def resolve(self, path: str) -> Path:
        """A path from the settings, relative to :attr:`source_dir` if it is there."""
        candidate = Path(path).expanduser()
        if not candidate.is_absolute() and self.source_dir is not None:
            local = self.source_dir / candidate
            if local.exists():
                return local
        return candidate
