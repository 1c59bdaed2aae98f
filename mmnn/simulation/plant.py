r"""The simulated arm: the true model, its effects, its state, the integrator.

:class:`ArmPlant` is the :class:`~mmnn.interfaces.Plant` the simulator
drives. It integrates the true model (Pinocchio's ABA) with every torque
held over the step, and adds what no controller knows:

- joint friction, viscous and smoothed Coulomb (:class:`JointFriction`);
- the mini's drives: saturation and a first-order current loop
  (:class:`MiniDrives`);
- passive elastic joints (a flexible macro): torque
  :math:`-k q_p - d\dot q_p` on joints no controller commands or reads.

Outside the plant everything speaks of the actuated joints; the plant keeps
the full state and reports the passive joints' deflection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .._validation import as_vector
from ..errors import InvalidParameter
from ..interfaces import Integrator, PlantDynamics
from ..model import CouplingResidual, MacroMiniModel
from .integrators import RK4Integrator


@dataclass(frozen=True)
class JointFriction:
    r"""Viscous and smoothed Coulomb friction per actuated joint.

    .. math:: \tau_f = b\,\dot q + F_c \tanh(\dot q / v_s)

    Smoothing: the tanh replaces the sign of the velocity; it reaches 76 % of
    :math:`F_c` at :math:`v_s` and 99.9 % at :math:`4 v_s`, so the joint is
    never stuck (no stiction) and the dynamics stay smooth for the
    integrator.

    Attributes:
        viscous: b per actuated joint, (nv,) [N m s/rad].
        coulomb: :math:`F_c` per actuated joint, (nv,) [N m].
        smoothing_velocity: :math:`v_s` [rad/s], > 0.
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing_velocity: float = 0.01

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            values = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(values)) or np.any(values < 0.0):
                raise InvalidParameter(
                    f"friction {name}", values.tolist(), "every entry must be >= 0"
                )
        if not self.smoothing_velocity > 0:
            raise InvalidParameter(
                "friction smoothing_velocity", self.smoothing_velocity, "must be > 0"
            )

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque at the velocities ``v`` (actuated joints) [N m]."""
        return self.viscous * v + self.coulomb * np.tanh(v / self.smoothing_velocity)


@dataclass(frozen=True)
class MiniDrives:
    r"""The mini's drives: saturation, then a first-order current loop.

    The command, held over the control step, is clipped to
    :math:`\pm\tau_{max}`; the applied torque follows it as
    :math:`T\dot\tau_a = \mathrm{sat}(\tau_c) - \tau_a` with
    :math:`T = 1/(2\pi f_a)`, integrated exactly over the step.

    Attributes:
        torque_limit: :math:`\tau_{max}` per mini joint, (n_mini,) [N m]
            (inf for none).
        bandwidth: :math:`f_a` [Hz]; None for an instantaneous drive.
    """

    torque_limit: np.ndarray
    bandwidth: float | None = None

    def __post_init__(self):
        limit = np.asarray(self.torque_limit, dtype=float)
        if np.any(np.isnan(limit)) or np.any(limit <= 0.0):
            raise InvalidParameter(
                "actuators torque_limit", limit.tolist(), "every limit must be > 0"
            )
        if self.bandwidth is not None and not (
            math.isfinite(self.bandwidth) and self.bandwidth > 0
        ):
            raise InvalidParameter("actuators bandwidth_hz", self.bandwidth, "> 0")


class ArmPlant:
    """A macro-mini arm integrated on its true model.

    Args:
        model: the true model; its joints are the actuated ones plus any
            ``passive`` joint.
        integrator: the fixed-step integrator; RK4 by default.
        passive: names of passive elastic joints (not actuated, not read).
        stiffness: their stiffness k, (n_passive,) [N m/rad].
        damping: their damping d, (n_passive,) [N m s/rad].
        friction: friction on the actuated joints, or None.
        drives: the mini's drives, or None (ideal).

    Attributes:
        model: the true model.
        nv: number of actuated joints.
        n_macro: number of actuated macro joints.
        task_dim: task dimension m.
        joint_names: actuated joint names, state order.
        passive_names: passive joint names.
        q: actuated joint positions, (nv,) [rad] (a fresh array every step).
        v: actuated joint velocities, (nv,) [rad/s].
        q_full: every joint's position, the model's order [rad].
        v_full: every joint's velocity [rad/s].
        a_prev: every joint's acceleration at the start of the last step
            [rad/s^2].
        tau_applied: the actuated torque the last step applied, its mean over
            the step [N m].
    """

    def __init__(
        self,
        model: MacroMiniModel,
        integrator: Integrator | None = None,
        passive: tuple[str, ...] = (),
        stiffness=(),
        damping=(),
        friction: JointFriction | None = None,
        drives: MiniDrives | None = None,
    ):
        self.model = model
        self.integrator = integrator or RK4Integrator()
        self.task_dim = model.task_dim
        self.passive_names = tuple(passive)
        for name in self.passive_names:
            model.joint_index(name)  # JointNotFound if it is not a joint
            if name in model.mini_joints:
                raise InvalidParameter("passive joint", name, "must be a macro joint")
        self.joint_names = tuple(n for n in model.joint_names if n not in passive)
        self._act = np.array([model.joint_index(n) for n in self.joint_names])
        self._pas = np.array([model.joint_index(n) for n in passive], dtype=int)
        self.nv = len(self.joint_names)
        self.n_macro = model.n_macro - len(self.passive_names)
        self._mini = self._act[self.n_macro :]
        n_full = model.nv
        self._stiffness = np.zeros(n_full)
        self._damping = np.zeros(n_full)
        self._stiffness[self._pas] = as_vector(stiffness, len(passive), "stiffness")
        self._damping[self._pas] = as_vector(damping, len(passive), "damping")
        for name in ("stiffness", "damping"):
            if np.any(getattr(self, f"_{name}") < 0.0):
                raise InvalidParameter(f"passive {name}", list(stiffness), ">= 0")
        self._viscous = np.zeros(n_full)
        self._coulomb = np.zeros(n_full)
        self._smoothing = 1.0
        if friction is not None:
            self._viscous[self._act] = as_vector(friction.viscous, self.nv, "viscous")
            self._coulomb[self._act] = as_vector(friction.coulomb, self.nv, "coulomb")
            self._smoothing = float(friction.smoothing_velocity)
        self.friction = friction
        self.drives = drives
        if drives is not None:
            self._limit = as_vector(
                np.where(np.isinf(drives.torque_limit), 1e300, drives.torque_limit),
                self.nv - self.n_macro,
                "torque_limit",
            )
        self._effects = (
            friction is not None or len(self.passive_names) > 0 or drives is not None
        )
        self._aba = model.forward_dynamics_function()
        self._accel = self._aba if not self._effects else self._accel_with_effects
        self._task_state = model.task_state_unchecked
        self._full_tau = np.zeros(n_full)
        self.reset(np.zeros(self.nv), np.zeros(self.nv))

    # -- state -------------------------------------------------------------

    def reset(self, q0, v0, passive_q0=None) -> None:
        """Set the actuated state to (q0, v0); passive joints at rest.

        Args:
            q0: actuated joint positions, (nv,) [rad].
            v0: actuated joint velocities, (nv,) [rad/s].
            passive_q0: passive joint deflections [rad]; their static
                equilibrium at (q0, v0 = 0) by default.
        """
        q0 = as_vector(q0, self.nv, "q0")
        v0 = as_vector(v0, self.nv, "v0")
        self.q_full = np.zeros(self.model.nq)
        self.v_full = np.zeros(self.model.nv)
        self.q_full[self._act] = q0
        self.v_full[self._act] = v0
        if len(self._pas):
            self.q_full[self._pas] = (
                self.equilibrium(q0)
                if passive_q0 is None
                else as_vector(passive_q0, len(self._pas), "passive_q0")
            )
        self._split()
        self.tau_applied = np.zeros(self.nv)
        self._tau_last = np.zeros(self.model.nv)
        self._drive_state = np.zeros(self.nv - self.n_macro)
        self.a_prev = np.zeros(self.model.nv)

    def equilibrium(self, q0: np.ndarray) -> np.ndarray:
        r"""Passive deflections at rest: :math:`k q_p + g_p(q) = 0` (Newton).

        Raises:
            InvalidParameter: no equilibrium within 50 iterations.
        """
        q = np.zeros(self.model.nq)
        q[self._act] = q0
        pas, k = self._pas, self._stiffness[self._pas]
        for _ in range(50):
            g = self.model.gravity_torque(q)[pas]
            residual = k * q[pas] + g
            if np.max(np.abs(residual)) <= 1e-12 * max(1.0, np.max(np.abs(g))):
                return q[pas].copy()
            jac = self.model.gravity_torque_derivative(q)[np.ix_(pas, pas)]
            q[pas] -= np.linalg.solve(np.diag(k) + jac, residual)
        raise InvalidParameter(
            "flexible joint", list(self.passive_names), "found no static equilibrium"
        )

    def _split(self) -> None:
        if len(self._pas):
            self.q = self.q_full[self._act]
            self.v = self.v_full[self._act]
        else:
            self.q, self.v = self.q_full, self.v_full

    @property
    def deflection(self) -> np.ndarray:
        """The passive joints' positions, (n_passive,) [rad]."""
        return self.q_full[self._pas]

    @property
    def passive_state(self) -> np.ndarray:
        """Passive joints' positions [rad] and velocities [rad/s] now, (2 k,)."""
        pas = self._pas
        return np.concatenate((self.q_full[pas], self.v_full[pas]))

    @property
    def passive_accel(self) -> np.ndarray:
        """Passive joints' accelerations at the start of the last step [rad/s^2]."""
        return self.a_prev[self._pas]

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True end-point position (m,) [m] and velocity (m,) [m/s]."""
        return self._task_state(self.q_full, self.v_full)

    # -- one step ------------------------------------------------------------

    def step(
        self, command: np.ndarray, disturbance: np.ndarray, dt: float
    ) -> np.ndarray:
        """Advance by ``dt`` with the command and the disturbance held.

        Args:
            command: the controllers' torques on the actuated joints, (nv,)
                [N m] (the mini's pass through its drives).
            disturbance: external torque on the actuated joints, (nv,) [N m].
            dt: step [s].

        Returns:
            The actuated joints' accelerations at the start of the step,
            (nv,) [rad/s^2].
        """
        if not self._effects:
            tau = command + disturbance
            self.tau_applied = command
            self.q_full, self.v_full, a = self.integrator.step(
                self._aba, self.q_full, self.v_full, tau, dt
            )
            self._tau_last = tau
            self.a_prev = a
            self.q, self.v = self.q_full, self.v_full
            return a
        taus = self._stage_torques(command, disturbance, dt)
        self.q_full, self.v_full, a = self.integrator.step(
            self._accel, self.q_full, self.v_full, taus, dt
        )
        self._tau_last = taus[-1] if isinstance(taus, tuple) else taus
        self.a_prev = a
        self._split()
        return a[self._act] if len(self._pas) else a

    def _stage_torques(self, command, disturbance, dt):
        """Full torque vectors over the step: one, or (start, middle, end)."""
        nm = self.n_macro
        applied = command.copy()
        full = self._full_tau.copy()
        full[self._act] = disturbance
        if self.drives is None:
            full[self._act] += applied
            self.tau_applied = applied
            return full
        target = np.clip(command[nm:], -self._limit, self._limit)
        state = self._drive_state
        if self.drives.bandwidth is None:
            applied[nm:] = target
            self._drive_state = target
            full[self._act] += applied
            self.tau_applied = applied
            return full
        tau_c = 1.0 / (2.0 * math.pi * self.drives.bandwidth)
        gap = state - target
        mid = target + gap * math.exp(-0.5 * dt / tau_c)
        end = target + gap * math.exp(-dt / tau_c)
        mean = target + gap * tau_c / dt * (1.0 - math.exp(-dt / tau_c))
        self._drive_state = end
        stages = []
        for mini_torque in (state, mid, end):
            stage = full.copy()
            stage[self._act[:nm]] += command[:nm]
            stage[self._mini] += mini_torque
            stages.append(stage)
        applied[nm:] = mean
        self.tau_applied = applied
        return tuple(stages)

    def _accel_with_effects(self, q, v, tau):
        out = np.empty(tau.size)
        effect_torque(
            q,
            v,
            tau,
            self._viscous,
            self._coulomb,
            self._smoothing,
            self._stiffness,
            self._damping,
            out,
        )
        return self._aba(q, v, out)

    # -- privileged evaluations (for the references) ---------------------------

    def bias(self, q_full: np.ndarray, v_full: np.ndarray) -> np.ndarray:
        """Every torque but the actuators' and the disturbance's (nv_full,) [N m].

        Coriolis, centrifugal and gravity, friction, and the passive joints'
        springs and dampers.
        """
        zero = np.zeros(self.model.nv)
        effects = np.empty(self.model.nv)
        effect_torque(
            q_full,
            v_full,
            zero,
            self._viscous,
            self._coulomb,
            self._smoothing,
            self._stiffness,
            self._damping,
            effects,
        )
        return self.model.nonlinear_effects(q_full, v_full) - effects

    def dynamics(self, q_full: np.ndarray, v_full: np.ndarray) -> PlantDynamics:
        """True M, h, task J and J̇v at the full state (privileged)."""
        model = self.model
        return PlantDynamics(
            model.mass_matrix(q_full),
            self.bias(q_full, v_full),
            model.task_jacobian(q_full),
            model.task_jacobian_dot_times_v(q_full, v_full),
        )

    def forward_dynamics(
        self, q_full: np.ndarray, v_full: np.ndarray, tau_full: np.ndarray
    ) -> np.ndarray:
        """True joint accelerations for the full torques ``tau_full`` (privileged)."""
        tau = as_vector(tau_full, self.model.nv, "tau")
        return self._accel_with_effects(
            as_vector(q_full, self.model.nq, "q"),
            as_vector(v_full, self.model.nv, "v"),
            tau,
        )

    @property
    def mini_indices(self) -> np.ndarray:
        """The mini joints' indices in the full state."""
        return self._mini

    @property
    def actuated_indices(self) -> np.ndarray:
        """The actuated joints' indices in the full state."""
        return self._act

    def full_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Actuated (q, v) completed with the plant's current passive state."""
        if not len(self._pas):
            return q, v
        q_full, v_full = self.q_full.copy(), self.v_full.copy()
        q_full[self._act], v_full[self._act] = q, v
        return q_full, v_full

    def coupling_residual(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray
    ) -> CouplingResidual:
        """The true coupling at actuated (q, v) and macro accelerations (privileged).

        Passive joints take the plant's current state and last acceleration.
        """
        if not len(self._pas):
            return self.model.coupling_residual_unchecked(q, v, a_macro)
        q_full, v_full = self.full_state(q, v)
        a_full = self.a_prev.copy()
        a_full[self._act[: self.n_macro]] = a_macro
        return self.model.coupling_residual_unchecked(
            q_full, v_full, a_full[: self.model.n_macro]
        )

    def base_motion(self, frame: str):
        """Acceleration (world), angular velocity (frame axes), rotation of a frame.

        The motion now, under the torque held over the last step (zero
        acceleration before the first step: the arm was at rest).
        """
        if np.any(self._tau_last):
            a = self._aba(self.q_full, self.v_full, self._effective_last())
        else:
            a = np.zeros(self.model.nv)
        return self.model.frame_motion(self.q_full, self.v_full, a, frame)

    def _effective_last(self) -> np.ndarray:
        if not self._effects:
            return self._tau_last
        out = np.empty(self.model.nv)
        effect_torque(
            self.q_full,
            self.v_full,
            self._tau_last,
            self._viscous,
            self._coulomb,
            self._smoothing,
            self._stiffness,
            self._damping,
            out,
        )
        return out


@kernel
def effect_torque(
    q, v, tau, viscous, coulomb, smoothing, stiffness, damping, out
):  # pragma: no cover - compiled
    r"""The torque the dynamics see: ``tau`` minus friction and passive springs.

    .. math:: \tau - b\dot q - F_c\tanh(\dot q/v_s) - k q - d\dot q

    per joint, into ``out`` (every coefficient zero where an effect is
    absent).
    """
    for i in range(tau.size):
        out[i] = (
            tau[i]
            - viscous[i] * v[i]
            - coulomb[i] * math.tanh(v[i] / smoothing)
            - stiffness[i] * q[i]
            - damping[i] * v[i]
        )
