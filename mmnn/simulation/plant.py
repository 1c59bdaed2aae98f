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
from ..interfaces import Integrator
from ..model import MacroMiniModel
from ..stacking import Stacked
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


class ArmPlant(Stacked):
    """A macro-mini arm integrated on its true model, N environments at once.

    Every environment is the same true arm (one Pinocchio model) in a state
    of its own, with effects of its own (friction, drive limits, a passive
    joint's stiffness).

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
        q: actuated joint positions, (N, nv) [rad] (a fresh array every step).
        v: actuated joint velocities, (N, nv) [rad/s].
        q_full: every joint's position, the model's order, (N, nq) [rad].
        v_full: every joint's velocity, (N, nv_full) [rad/s].
        a_prev: every joint's acceleration at the start of the last step,
            (N, nv_full) [rad/s^2].
        tau_applied: the actuated torque the last step applied, its mean over
            the step, (N, nv) [N m].
    """

    shared = (
        "model_digest",
        "passive_names",
        "_effects",
        "_drives_lag",
        "_has_drives",
        "integrator_name",
    )
    env_fields = (
        "_stiffness",
        "_damping",
        "_viscous",
        "_coulomb",
        "_smoothing",
        "_limit",
        "_bandwidth",
        "q_full",
        "v_full",
        "a_prev",
        "tau_applied",
        "_tau_last",
        "_drive_state",
    )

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
        self.model_digest = model.digest()  # environments of one batch: one arm
        self.integrator = integrator or RK4Integrator()
        self.integrator_name = self.integrator.name
        self.task_dim = model.task_dim
        set_joint_layout(self, model, passive)
        n_full = model.nv
        self._stiffness = np.zeros((1, n_full))
        self._damping = np.zeros((1, n_full))
        self._stiffness[0, self._pas] = as_vector(stiffness, len(passive), "stiffness")
        self._damping[0, self._pas] = as_vector(damping, len(passive), "damping")
        for name in ("stiffness", "damping"):
            if np.any(getattr(self, f"_{name}") < 0.0):
                raise InvalidParameter(f"passive {name}", list(stiffness), ">= 0")
        self._viscous = np.zeros((1, n_full))
        self._coulomb = np.zeros((1, n_full))
        self._smoothing = np.ones(1)
        if friction is not None:
            self._viscous[0, self._act] = as_vector(
                friction.viscous, self.nv, "viscous"
            )
            self._coulomb[0, self._act] = as_vector(
                friction.coulomb, self.nv, "coulomb"
            )
            self._smoothing[0] = float(friction.smoothing_velocity)
        self.friction = friction
        self.drives = drives
        n_mini = self.nv - self.n_macro
        self._has_drives = drives is not None
        self._drives_lag = drives is not None and drives.bandwidth is not None
        self._limit = np.full((1, n_mini), 1e300)
        self._bandwidth = np.zeros(1)
        if drives is not None:
            self._limit[0] = as_vector(
                np.where(np.isinf(drives.torque_limit), 1e300, drives.torque_limit),
                n_mini,
                "torque_limit",
            )
            if drives.bandwidth is not None:
                self._bandwidth[0] = drives.bandwidth
        self._effects = (
            friction is not None or len(self.passive_names) > 0 or drives is not None
        )
        self.n_env = 1
        self.q_full = np.zeros((1, model.nq))
        self.v_full = np.zeros((1, model.nv))
        self.a_prev = np.zeros((1, model.nv))
        self.tau_applied = np.zeros((1, self.nv))
        self._tau_last = np.zeros((1, model.nv))
        self._drive_state = np.zeros((1, n_mini))
        self._allocate()
        self.reset(np.zeros(self.nv), np.zeros(self.nv))

    def _allocate(self) -> None:
        n = self.n_env
        self._aba = self.model.batch_forward_dynamics_function(n)
        self._effective = np.empty((n, self.model.nv))
        self._full_tau = np.zeros((n, self.model.nv))
        self._task = (np.empty((n, 3)), np.empty((n, 3)))
        self._no_passive = np.zeros((n, 0))
        self._split()

    # -- state -------------------------------------------------------------

    def reset(self, q0, v0, passive_q0=None) -> None:
        """Set the actuated state to (q0, v0); passive joints at rest.

        Args:
            q0: actuated joint positions, (nv,) or (N, nv) [rad].
            v0: actuated joint velocities, (nv,) or (N, nv) [rad/s].
            passive_q0: passive joint deflections [rad]; their static
                equilibrium at (q0, v0 = 0) by default.
        """
        n = self.n_env
        q0 = _rows(q0, n, self.nv, "q0")
        v0 = _rows(v0, n, self.nv, "v0")
        self.q_full = np.zeros((n, self.model.nq))
        self.v_full = np.zeros((n, self.model.nv))
        self.q_full[:, self._act] = q0
        self.v_full[:, self._act] = v0
        if len(self._pas):
            for e in range(n):
                self.q_full[e, self._pas] = (
                    self.equilibrium(q0[e], e)
                    if passive_q0 is None
                    else as_vector(passive_q0, len(self._pas), "passive_q0")
                )
        self._split()
        self.tau_applied = np.zeros((n, self.nv))
        self._tau_last = np.zeros((n, self.model.nv))
        self._drive_state = np.zeros((n, self.nv - self.n_macro))
        self.a_prev = np.zeros((n, self.model.nv))

    def equilibrium(self, q0: np.ndarray, e: int = 0) -> np.ndarray:
        r"""Passive deflections at rest: :math:`k q_p + g_p(q) = 0` (Newton).

        Args:
            q0: actuated joint positions, (nv,) [rad].
            e: the environment (its stiffness).

        Raises:
            InvalidParameter: no equilibrium within 50 iterations.
        """
        q = np.zeros(self.model.nq)
        q[self._act] = q0
        return static_deflection(
            self.model.gravity_torque,
            self.model.gravity_torque_derivative,
            q,
            self._pas,
            self._stiffness[e, self._pas],
            self.passive_names,
        )

    def _split(self) -> None:
        if len(self._pas):
            self.q = self.q_full[:, self._act]
            self.v = self.v_full[:, self._act]
        else:
            self.q, self.v = self.q_full, self.v_full

    @property
    def deflection(self) -> np.ndarray:
        """The passive joints' positions, (N, n_passive) [rad]."""
        return self.q_full[:, self._pas]

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True end-point position (N, m) [m] and velocity (N, m) [m/s].

        Views of the plant's buffers, refreshed at every call.
        """
        return self.model.task_states(self.q_full, self.v_full, self._task)

    # -- one step ------------------------------------------------------------

    def step(
        self, command: np.ndarray, disturbance: np.ndarray, dt: float
    ) -> np.ndarray:
        """Advance by ``dt`` with the command and the disturbance held.

        Args:
            command: the controllers' torques on the actuated joints, (N, nv)
                [N m] (the mini's pass through its drives).
            disturbance: external torque on the actuated joints, (N, nv) [N m].
            dt: step [s].

        Returns:
            The actuated joints' accelerations at the start of the step,
            (N, nv) [rad/s^2].
        """
        if not self._effects:
            tau = command + disturbance
            self.tau_applied = command.copy()
            self.q_full, self.v_full, a = self.integrator.step(
                self._aba, self.q_full, self.v_full, tau, dt
            )
            self._tau_last = tau
            self.a_prev = a
            self.q, self.v = self.q_full, self.v_full
            return a
        taus = self._stage_torques(command, disturbance, dt)
        self.q_full, self.v_full, a = self.integrator.step(
            self._accel_with_effects, self.q_full, self.v_full, taus, dt
        )
        self._tau_last = taus[-1] if isinstance(taus, tuple) else taus
        self.a_prev = a
        self._split()
        return a[:, self._act] if len(self._pas) else a

    def _stage_torques(self, command, disturbance, dt):
        """Full torque vectors over the step: one, or (start, middle, end)."""
        nm = self.n_macro
        applied = command.copy()
        full = self._full_tau.copy()
        full[:, self._act] = disturbance
        if not self._has_drives:
            full[:, self._act] += applied
            self.tau_applied = applied
            return full
        target = np.clip(command[:, nm:], -self._limit, self._limit)
        state = self._drive_state
        if not self._drives_lag:
            applied[:, nm:] = target
            self._drive_state = target
            full[:, self._act] += applied
            self.tau_applied = applied
            return full
        # per environment, in the scalar arithmetic of the drive's equation
        tau_c = np.array([[1.0 / (2.0 * math.pi * bw)] for bw in self._bandwidth])
        half = np.array([[math.exp(-0.5 * dt / c)] for c in tau_c[:, 0]])
        whole = np.array([[math.exp(-dt / c)] for c in tau_c[:, 0]])
        gap = state - target
        mid = target + gap * half
        end = target + gap * whole
        mean = target + gap * tau_c / dt * (1.0 - whole)
        self._drive_state = end
        stages = []
        for mini_torque in (state, mid, end):
            stage = full.copy()
            stage[:, self._act[:nm]] += command[:, :nm]
            stage[:, self._mini] += mini_torque
            stages.append(stage)
        applied[:, nm:] = mean
        self.tau_applied = applied
        return tuple(stages)

    def _accel_with_effects(self, q, v, tau, out):
        batch_effect_torque(
            q,
            v,
            tau,
            self._viscous,
            self._coulomb,
            self._smoothing,
            self._stiffness,
            self._damping,
            self._effective,
        )
        self._aba(q, v, self._effective, out)

    @property
    def truth(self):
        """What a privileged observer may ask of this plant (:class:`ArmTruth`)."""
        from .truth import ArmTruth  # it evaluates this module's effects

        return ArmTruth(self)


def set_joint_layout(plant, model: MacroMiniModel, passive) -> None:
    """A plant's actuated and passive joints, in the true model's order.

    Sets ``passive_names``, ``joint_names`` (the actuated ones), ``nv``,
    ``n_macro`` and the index arrays ``_act``, ``_pas``, ``_mini`` of the
    full model's velocity vector.

    Raises:
        JointNotFound: a passive name that is not a joint.
        InvalidParameter: a passive joint of the mini.
    """
    plant.passive_names = tuple(passive)
    for name in plant.passive_names:
        model.joint_index(name)  # JointNotFound if it is not a joint
        if name in model.mini_joints:
            raise InvalidParameter("passive joint", name, "must be a macro joint")
    plant.joint_names = tuple(n for n in model.joint_names if n not in passive)
    plant._act = np.array([model.joint_index(n) for n in plant.joint_names])
    plant._pas = np.array([model.joint_index(n) for n in passive], dtype=int)
    plant.nv = len(plant.joint_names)
    plant.n_macro = model.n_macro - len(plant.passive_names)
    plant._mini = plant._act[plant.n_macro :]


def static_deflection(gravity, derivative, q, passive, stiffness, names) -> np.ndarray:
    r"""Passive deflections at rest: :math:`k q_p + g_p(q) = 0`, by Newton.

    Args:
        gravity: ``g(q)``, the generalised gravity torque (n,) [N m].
        derivative: ``dg/dq(q)`` (n, n) [N m/rad].
        q: the full positions, the actuated ones set (n,) [rad]; the passive
            ones are the first guess, and are overwritten.
        passive: the passive joints' indices in ``q``.
        stiffness: their stiffness k [N m/rad].
        names: their names (for the error).

    Raises:
        InvalidParameter: no equilibrium within 50 iterations.
    """
    pas, k = passive, stiffness
    for _ in range(50):
        g = gravity(q)[pas]
        residual = k * q[pas] + g
        if np.max(np.abs(residual)) <= 1e-12 * max(1.0, np.max(np.abs(g))):
            return q[pas].copy()
        jac = derivative(q)[np.ix_(pas, pas)]
        q[pas] -= np.linalg.solve(np.diag(k) + jac, residual)
    raise InvalidParameter("flexible joint", list(names), "found no static equilibrium")


def _rows(value, n_env: int, size: int, name: str) -> np.ndarray:
    """A (size,) vector for every environment, or (N, size) rows, as (N, size)."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 1:
        return np.repeat(as_vector(array, size, name)[None], n_env, axis=0)
    if array.shape != (n_env, size) or not np.all(np.isfinite(array)):
        from ..errors import ShapeMismatch

        raise ShapeMismatch(name, (n_env, size), array.shape)
    return array.copy()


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


@kernel
def batch_effect_torque(
    q, v, tau, viscous, coulomb, smoothing, stiffness, damping, out
):  # pragma: no cover - compiled
    """:func:`effect_torque` for each environment (row e of every array)."""
    for e in range(tau.shape[0]):
        effect_torque(
            q[e],
            v[e],
            tau[e],
            viscous[e],
            coulomb[e],
            smoothing[e],
            stiffness[e],
            damping[e],
            out[e],
        )
