r"""The shapes of the pieces a simulation is made of.

The simulator (:class:`mmnn.simulation.Simulator`) uses only what is
declared here. Each piece sees only what the real one would:

- :class:`Plant`: the true dynamics. It may differ from the nominal model
  the controllers' knowledge comes from (model error, a payload, friction,
  actuators, a flexible macro) and may carry states of its own; everything
  outside it speaks of the actuated joints only.
- :class:`Sensor`: turns the true state into the :class:`Measurement` the
  mini controller reads.
- :class:`MacroController`: the macro's closed box; reads its own joints.
- :class:`MiniController`: the mini's law (eq. 17); reads a measurement and
  returns a :class:`MiniCommand`.
- :class:`Decoupler`: the term NN of eq. (17), from the measurement and the
  task errors the mini's law computed (:class:`TaskErrors`).
- :class:`PlantObserver`: the one hook through which a privileged reference
  (the oracle, the floor) is given the true plant at every step. Nothing
  else sees the plant.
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

from .sensors.measurement import Measurement

if TYPE_CHECKING:  # pragma: no cover - annotations only
    from .model.mini import MiniModel
    from .networks.inputs import InputSpace, NetworkInputs

#: Joint accelerations of the plant, ``accel(q, v, tau) -> a``.
Acceleration = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

__all__ = [
    "Acceleration",
    "Decoupler",
    "DecouplerContext",
    "Integrator",
    "MacroController",
    "Measurement",
    "MiniCommand",
    "MiniController",
    "Plant",
    "PlantDynamics",
    "PlantObserver",
    "PlantSnapshot",
    "Sensor",
    "TaskErrors",
]


class TaskErrors(NamedTuple):
    r"""What the mini's law computed at one step before asking the decoupler.

    Attributes:
        t: time of the readings [s].
        x_r: task reference :math:`x_r`, (m,) [m].
        xd_r: reference velocity, (m,) [m/s].
        xdd_r: reference acceleration, (m,) [m/s^2].
        error: :math:`e = x_r - \hat x`, from the measurement, (m,) [m].
        error_rate: :math:`\dot e = \dot x_r - \hat{\dot x}`, (m,) [m/s].
        filtered_error: :math:`e_v = \dot e + \lambda e` (eqs. 13-14), (m,)
            [m/s].
        desired_acceleration: :math:`a_{des} = \ddot x_r + K_d\dot e + K_p e`,
            the task acceleration eq. (17) asks for before NN, (m,) [m/s^2].
        model_terms: the mini's own model at the readings
            (:class:`mmnn.MiniTerms`: its inertia, nonlinear effects,
            Jacobian), as the law evaluated it this step; None when not
            evaluated. Views into the model's workspace: valid this step only.
    """

    t: float
    x_r: np.ndarray
    xd_r: np.ndarray
    xdd_r: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    filtered_error: np.ndarray
    desired_acceleration: np.ndarray
    model_terms: object = None


class MiniCommand(NamedTuple):
    """One step of the mini controller: the torque and what the log records.

    Attributes:
        torque: mini joint torques, (n_mini,) [N m].
        correction: the decoupler's output NN (eq. 17), (m,) [m/s^2].
        filtered_error: :math:`e_v` from the measurements, (m,) [m/s].
        condition_number: 2-norm condition number of the task Jacobian.
    """

    torque: np.ndarray
    correction: np.ndarray
    filtered_error: np.ndarray
    condition_number: float


class PlantSnapshot(NamedTuple):
    """The true plant at the start of a control step (privileged).

    Attributes:
        t: time [s].
        q: actuated joint positions, (nv,) [rad].
        v: actuated joint velocities, (nv,) [rad/s].
        x: true end-point position on the task axes, (m,) [m].
        xd: true end-point velocity, (m,) [m/s].
        tau_other: every torque on the actuated joints this step except the
            mini controller's: the macro controller's and the disturbance,
            (nv,) [N m].
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    tau_other: np.ndarray


class PlantDynamics(NamedTuple):
    r"""The true plant's terms at one state (for privileged references).

    Attributes:
        mass: joint-space inertia M, (nv, nv) [kg m^2].
        bias: every torque but the actuators' and the disturbance's
            (Coriolis, centrifugal, gravity, and the plant's own effects),
            :math:`h` in :math:`M\dot v + h = \tau`, (nv,) [N m].
        jacobian: world-aligned task Jacobian, (m, nv) [m/rad].
        jacobian_dot_times_v: :math:`\dot J v`, (m,) [m/s^2].
    """

    mass: np.ndarray
    bias: np.ndarray
    jacobian: np.ndarray
    jacobian_dot_times_v: np.ndarray


class Integrator(Protocol):
    r"""One fixed step of :math:`\dot q = v,\ \dot v = a(q, v, \tau)`."""

    name: str

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt`` with ``tau`` held; ``(q_next, v_next, a_start)``."""


class Plant(Protocol):
    """The true dynamics of the arm, and its state.

    The privileged evaluations at the end (the full state, dynamics,
    forward dynamics, coupling) are for :class:`PlantObserver` references
    only.

    Attributes:
        nv: number of actuated joints (macro first, then mini).
        n_macro: number of macro joints.
        task_dim: task dimension m.
        joint_names: the actuated joints' names, in state order.
        q: actuated joint positions of the current state, (nv,) [rad].
        v: actuated joint velocities, (nv,) [rad/s].
        tau_applied: what the actuators applied over the last step (its
            mean), (nv,) [N m].
        deflection: the passive joints' positions (a flexible macro), (k,)
            [rad]; empty for a rigid arm.
        passive_state: their positions and velocities now, (2 k,).
        passive_accel: their accelerations at the start of the last step,
            (k,) [rad/s^2].
    """

    nv: int
    n_macro: int
    task_dim: int
    joint_names: tuple[str, ...]
    q: np.ndarray
    v: np.ndarray
    tau_applied: np.ndarray
    deflection: np.ndarray
    passive_state: np.ndarray
    passive_accel: np.ndarray

    def reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Set the state to (q0, v0)."""

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True end-point position (m,) [m] and velocity (m,) [m/s]."""

    def step(
        self, command: np.ndarray, disturbance: np.ndarray, dt: float
    ) -> np.ndarray:
        """Advance by ``dt`` with the controllers' command and the disturbance held.

        Args:
            command: the controllers' torques, (nv,) [N m].
            disturbance: external torque, (nv,) [N m].
            dt: step [s].

        Returns:
            The actuated joints' accelerations at the start of the step,
            (nv,) [rad/s^2]. The torque the actuators applied is
            ``tau_applied`` afterwards.
        """

    # privileged evaluations, in the plant's full coordinates (actuated and
    # passive joints), for the references only

    actuated_indices: np.ndarray
    mini_indices: np.ndarray

    def full_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Actuated (q, v) completed with the plant's current passive state."""

    def dynamics(self, q_full: np.ndarray, v_full: np.ndarray) -> PlantDynamics:
        """True joint-space terms and task kinematics at the full state."""

    def forward_dynamics(
        self, q_full: np.ndarray, v_full: np.ndarray, tau_full: np.ndarray
    ) -> np.ndarray:
        """True joint accelerations for the full torques ``tau_full``."""

    def coupling_residual(self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray):
        """The true task-space coupling at actuated (q, v).

        See :meth:`mmnn.MacroMiniModel.coupling_residual`.
        """


class Sensor(Protocol):
    """What the mini controller is allowed to read.

    Attributes:
        exact: True when every reading is the true state (the log then does
            not store them twice).
    """

    exact: bool

    def reset(self) -> None:
        """Restart noise from its seed and forget held readings."""

    def measure(
        self, t: float, q: np.ndarray, v: np.ndarray, x: np.ndarray, xd: np.ndarray
    ) -> Measurement:
        """Readings at time ``t`` [s] of the true joints and end-point."""

    def describe(self) -> dict:
        """The suite as used: macro_joints, mini_joints, end_point, imu."""


class MacroController(Protocol):
    """The macro's closed controller: its own joints in, its torques out."""

    def reset(self) -> None:
        """Forget any internal state."""

    def compute_torque(
        self, t: float, q_macro: np.ndarray, v_macro: np.ndarray
    ) -> np.ndarray:
        """Macro joint torques [N m] from the macro's own encoders."""


class Decoupler(Protocol):
    """The task-space correction NN of eq. (17).

    Attributes:
        task_dim: task dimension m.
        weights: what it learns, (n_features, m), recorded by the log; None
            for a decoupler that learns no weights.
    """

    task_dim: int
    weights: np.ndarray | None

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """NN for this step, (m,) [m/s^2].

        Called exactly once per control step; adaptive decouplers update
        their state here.
        """

    def reset(self) -> None:
        """Return to the initial state."""


class MiniController(Protocol):
    """The mini's controller.

    Attributes:
        task_dim: task dimension m.
        reference: the task reference it tracks.
        decoupler: its NN term.
    """

    task_dim: int
    reference: object
    decoupler: Decoupler

    def reset(self) -> None:
        """Forget internal state and reset the decoupler."""

    def compute_torque(self, measurement: Measurement) -> MiniCommand:
        """Mini torques and the step's logged quantities."""


class PlantObserver(Protocol):
    """A privileged reference: handed the true plant before each mini step."""

    def observe_plant(self, plant: Plant, snapshot: PlantSnapshot) -> None:
        """The true plant and its state at the start of this control step."""


@dataclass(frozen=True)
class DecouplerContext:
    """Everything a decoupler builder is given: the mini's side of the cell.

    Nothing here describes the macro's inertia or the true plant: the input
    space (signal names), the selected inputs with their declared ranges,
    the mini's own model and gains, the control period, and what the mini
    knows of its sensors' timing.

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
        end_point_latency: the end-point sensor's latency [control steps].
        joint_latency: latency of the macro's joint readings as the mini
            receives them [control steps].
        joint_age: mean age of those readings' positions [s]: the latency and
            half the hold between samples.
        joint_velocity_delay: how much further their velocity lags [s] (its
            filter's group delay; 0 for an exact velocity).
        joint_period: control steps between those readings' samples.
        imu: whether the measurements carry a base IMU's readings.
        imu_age: how late those readings are [s]: latency, half the hold,
            and the anti-alias filter's delay.
        imu_latency: the IMU's delivery delay [control steps].
        imu_period: control steps between the IMU's samples.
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
    end_point_latency: int = 0
    joint_latency: int = 0
    joint_age: float = 0.0
    joint_velocity_delay: float = 0.0
    joint_period: int = 1
    imu: bool = False
    imu_age: float = 0.0
    imu_latency: int = 0
    imu_period: int = 1
    source_dir: Path | None = None

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return self.space.task_dim

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The mini's ``(kp, kd, lam)``."""
        return self.kp, self.kd, self.lam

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
