"""The simulated arm: the true model, its state, and the integrator.

:class:`ArmPlant` is the :class:`~mmnn.interfaces.Plant` the simulator
drives. It owns the true state and integrates the true model (Pinocchio's
ABA) with the torque held over each step.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_vector
from ..interfaces import Integrator, PlantDynamics
from ..model import CouplingResidual, MacroMiniModel
from .integrators import RK4Integrator


class ArmPlant:
    """A macro-mini arm integrated on its true model.

    Args:
        model: the true model (what the arm really is).
        integrator: the fixed-step integrator; RK4 by default.

    Attributes:
        model: the true model.
        nv: number of actuated joints.
        n_macro: number of macro joints.
        task_dim: task dimension m.
        joint_names: joint names, state order.
        q: current joint positions, (nv,) [rad].
        v: current joint velocities, (nv,) [rad/s].
    """

    def __init__(self, model: MacroMiniModel, integrator: Integrator | None = None):
        self.model = model
        self.integrator = integrator or RK4Integrator()
        self.nv = model.nv
        self.n_macro = model.n_macro
        self.task_dim = model.task_dim
        self.joint_names = model.joint_names
        self._accel = model.forward_dynamics_function()
        self._task_state = model.task_state_unchecked
        self.reset(np.zeros(model.nq), np.zeros(model.nv))

    def reset(self, q0, v0) -> None:
        """Set the state to (q0, v0) (checked)."""
        self.q = as_vector(q0, self.model.nq, "q0").copy()
        self.v = as_vector(v0, self.model.nv, "v0").copy()

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True end-point position (m,) [m] and velocity (m,) [m/s]."""
        return self._task_state(self.q, self.v)

    def step(self, tau: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` with ``tau`` held; the acceleration at the start."""
        self.q, self.v, a = self.integrator.step(self._accel, self.q, self.v, tau, dt)
        return a

    def dynamics(self, q: np.ndarray, v: np.ndarray) -> PlantDynamics:
        """True M, h, task J and J̇v at (q, v) (privileged)."""
        model = self.model
        return PlantDynamics(
            model.mass_matrix(q),
            model.nonlinear_effects(q, v),
            model.task_jacobian(q),
            model.task_jacobian_dot_times_v(q, v),
        )

    def forward_dynamics(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """True joint accelerations by ABA (privileged) [rad/s^2]."""
        return self.model.forward_dynamics(q, v, tau)

    def coupling_residual(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray
    ) -> CouplingResidual:
        """The true coupling at (q, v) (:meth:`MacroMiniModel.coupling_residual`)."""
        return self.model.coupling_residual_unchecked(q, v, a_macro)
