r"""The Pinocchio plant as a privileged observer sees it.

:class:`ArmTruth` is the :class:`~mmnn.interfaces.PlantTruth` of an
:class:`~mmnn.simulation.ArmPlant`: the true model's terms at a state (for
the sensor-limited floor), the true coupling (for the oracle), the motion of
a frame (for a base IMU), the passive joints and the torque the drives
applied (for the log). The plant itself only steps; everything here reads
its state and effects and changes nothing.
"""

from __future__ import annotations

import numpy as np

from .plant import batch_effect_torque, effect_torque


class FullStateTruth:
    """What every plant that keeps a full state shares in its privileged view.

    The plant's state in the true model's coordinates (``q_full``,
    ``v_full``, the accelerations ``a_prev`` of the last step's start), its
    actuated and passive joints, and the coupling residual (eqs. 5, 20) on
    its true model at that state. Reads the plant, changes nothing.

    Args:
        plant: the plant (an :class:`ArmPlant` or a plant with its fields).
    """

    def __init__(self, plant):
        self.plant = plant

    @property
    def model(self):
        """The true model (passive joints included), Pinocchio's."""
        return self.plant.model

    @property
    def passive_names(self) -> tuple[str, ...]:
        """The passive joints' names."""
        return self.plant.passive_names

    @property
    def actuated_indices(self) -> np.ndarray:
        """The actuated joints' indices in the full state."""
        return self.plant._act

    @property
    def mini_indices(self) -> np.ndarray:
        """The mini joints' indices in the full state."""
        return self.plant._mini

    @property
    def tau_applied(self) -> np.ndarray:
        """The actuated torque the last step applied (its mean), (N, nv) [N m]."""
        return self.plant.tau_applied

    @property
    def passive_state(self) -> np.ndarray:
        """Passive joints' positions [rad] and velocities [rad/s] now, (N, 2 k)."""
        plant = self.plant
        pas = plant._pas
        if not len(pas):
            return plant._no_passive
        return np.concatenate((plant.q_full[:, pas], plant.v_full[:, pas]), axis=1)

    @property
    def passive_accel(self) -> np.ndarray:
        """Passive joints' accelerations at the start of the last step, (N, k)."""
        plant = self.plant
        if not len(plant._pas):
            return plant._no_passive
        return plant.a_prev[:, plant._pas]

    def full_states(
        self, q: np.ndarray, v: np.ndarray, rows: slice = slice(None)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actuated (q, v) (n, nv) of the environments ``rows``, with passive state."""
        plant = self.plant
        if not len(plant._pas):
            return q, v
        q_full, v_full = plant.q_full[rows].copy(), plant.v_full[rows].copy()
        q_full[:, plant._act], v_full[:, plant._act] = q, v
        return q_full, v_full

    def coupling_residual(
        self,
        q: np.ndarray,
        v: np.ndarray,
        a_macro: np.ndarray,
        out: np.ndarray,
        rows: slice = slice(None),
    ) -> None:
        """The true coupling at actuated (q, v) and macro accelerations.

        Into ``out`` (n, m) [m/s^2], for the environments ``rows`` of the
        plant; passive joints take their current state and last acceleration.
        """
        plant = self.plant
        model = plant.model
        if not len(plant._pas):
            model.coupling_residual_rows(q, v, a_macro, out)
            return
        for e, plant_e in enumerate(range(plant.n_env)[rows]):
            q_full, v_full = self.full_states(
                q[e : e + 1], v[e : e + 1], slice(plant_e, plant_e + 1)
            )
            a_full = plant.a_prev[plant_e].copy()
            a_full[plant._act[: plant.n_macro]] = a_macro[e]
            out[e] = model.coupling_residual_unchecked(
                q_full[0], v_full[0], a_full[: model.n_macro]
            ).total


class ArmTruth(FullStateTruth):
    """The privileged view of an :class:`ArmPlant`: its terms from Pinocchio.

    Args:
        plant: the plant.
    """

    def _effects(self, q_full, v_full, tau_full, rows, out) -> None:
        """``tau_full`` less friction and the passive springs, rows ``rows``."""
        plant = self.plant
        batch_effect_torque(
            q_full,
            v_full,
            tau_full,
            plant._viscous[rows],
            plant._coulomb[rows],
            plant._smoothing[rows],
            plant._stiffness[rows],
            plant._damping[rows],
            out,
        )

    def dynamics_rows(self, q_full, v_full, rows: slice, out: tuple) -> None:
        r"""True M, h, task J and :math:`\dot J v` of the environments ``rows``.

        Args:
            q_full: their full states' positions, (n, nq) [rad].
            v_full: velocities, (n, nv_full) [rad/s].
            rows: which environments of the plant they are.
            out: ``(mass, bias, jacobian, jdv)`` (n, ...) arrays, written; the
                bias is every torque but the actuators' and the disturbance's
                (the nonlinear effects, friction, passive springs and dampers).
        """
        self.plant.model.dynamics_rows(q_full, v_full, out)
        bias = out[1]
        effects = np.empty(bias.shape)
        self._effects(q_full, v_full, np.zeros(bias.shape), rows, effects)
        np.subtract(bias, effects, out=bias)

    def forward_dynamics_rows(self, q_full, v_full, tau_full, rows: slice, out) -> None:
        """True joint accelerations of the environments ``rows`` for full torques."""
        effective = np.empty(tau_full.shape)
        self._effects(q_full, v_full, tau_full, rows, effective)
        self.plant.model.forward_dynamics_rows(q_full, v_full, effective, out)

    def base_motion(self, frame: str):
        """Acceleration (world), angular velocity (frame axes), rotation of a frame.

        The motion now of every environment, under the torque held over the
        last step (zero acceleration before the first step: the arm was at
        rest); (N, 3), (N, 3), (N, 3, 3).
        """
        plant = self.plant
        model, n = plant.model, plant.n_env
        acc, omega, rot = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        for e in range(n):
            if np.any(plant._tau_last[e]):
                a = model.forward_dynamics_unchecked(
                    plant.q_full[e], plant.v_full[e], self._effective_last(e)
                )
            else:
                a = np.zeros(model.nv)
            acc[e], omega[e], rot[e] = model.frame_motion(
                plant.q_full[e], plant.v_full[e], a, frame
            )
        return acc, omega, rot

    def _effective_last(self, e: int) -> np.ndarray:
        plant = self.plant
        if not plant._effects:
            return plant._tau_last[e]
        out = np.empty(plant.model.nv)
        effect_torque(
            plant.q_full[e],
            plant.v_full[e],
            plant._tau_last[e],
            plant._viscous[e],
            plant._coulomb[e],
            plant._smoothing[e],
            plant._stiffness[e],
            plant._damping[e],
            out,
        )
        return out
