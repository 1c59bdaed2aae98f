r"""The macro's own controller: a closed box that reads only its encoders.

These controllers stand for an industrial robot's controller, which the
user cannot change. Each receives the macro's own model
(:class:`mmnn.MacroModel`, no knowledge of the mini it carries) and, at run
time, only the macro's joint readings.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_matrix, positive_vector
from ..errors import InvalidParameter
from ..model import MacroModel
from ._kernels import joint_torque
from .references import ConstantReference, Reference, check_reference


class _MacroJointController:
    """Shared set-up: gains per joint and a joint reference of the right size."""

    def __init__(self, model: MacroModel, kp, kd, reference: Reference | None):
        n = model.nv
        self.model = model
        self.kp = positive_vector(kp, n, "macro kp")
        self.kd = positive_vector(kd, n, "macro kd")
        self.reference = check_reference(
            reference or ConstantReference(np.zeros(n)), n, "macro reference"
        )
        self._zero_gravity = np.zeros(n)

    def reset(self) -> None:
        """No internal state."""

    def _gravity(self, q_macro: np.ndarray) -> np.ndarray:
        """Gravity torque of the macro's own links [N m] (zeros when it has none)."""
        if self.model.gravity_free:
            return self._zero_gravity
        return self.model.gravity_unchecked(q_macro)


class MacroComputedTorqueController(_MacroJointController):
    r"""Inertia-scaled PD on the macro's own model (eq. 6).

    .. math::

        \tau_1 = \tilde M(\theta_1)\left(\ddot\theta_{1r}
            + k_{d1}(\dot\theta_{1r} - \dot\theta_1)
            + k_{p1}(\theta_{1r} - \theta_1)\right) + \tilde g(\theta_1)

    For the paper's 1-link macro, :math:`\tilde M = \tilde m_{11} = m_1 l_1^2/3`
    and :math:`\tilde g = 0` (gravity out of the plane).

    Args:
        model: the macro's own model.
        kp: stiffness per joint [1/s^2].
        kd: damping per joint [1/s].
        reference: joint reference; a constant set-point by default.
        inertia: fixed inertia matrix :math:`\tilde M` [kg m^2]; by default
            the macro's own mass matrix at the current reading.
    """

    def __init__(
        self,
        model: MacroModel,
        kp,
        kd,
        reference: Reference | None = None,
        inertia=None,
    ):
        super().__init__(model, kp, kd, reference)
        n = model.nv
        if inertia is not None:
            self.inertia = as_matrix(inertia, (n, n), "macro inertia")
            symmetric = np.allclose(self.inertia, self.inertia.T)
            if not symmetric or np.linalg.eigvalsh(self.inertia).min() <= 0.0:
                raise InvalidParameter(
                    "macro inertia",
                    self.inertia.tolist(),
                    "a mass matrix must be symmetric positive definite [kg m^2]",
                )
        elif model.constant_inertia:
            self.inertia = model.mass_matrix(np.zeros(n))
        else:
            self.inertia = None  # evaluated at every reading

    def compute_torque(
        self, t: float, q_macro: np.ndarray, v_macro: np.ndarray
    ) -> np.ndarray:
        """Macro joint torque (eq. 6) from the macro's readings [N m]."""
        q_r, v_r, a_r = self.reference.evaluate(t)
        mass = (
            self.inertia
            if self.inertia is not None
            else self.model.mass_matrix_unchecked(q_macro)
        )
        return joint_torque(
            mass,
            a_r,
            self.kp,
            self.kd,
            q_r,
            v_r,
            q_macro,
            v_macro,
            self._gravity(q_macro),
        )


class MacroPDGravityController(_MacroJointController):
    r"""Joint-space PD with gravity compensation from the macro's own model.

    .. math:: \tau = K_p(q_r - q) + K_d(\dot q_r - \dot q) + \tilde g(q)

    The gravity term ignores the mini's mass, as an industrial controller
    tuned for the bare arm would.

    Args:
        model: the macro's own model.
        kp: stiffness per joint [N m/rad].
        kd: damping per joint [N m s/rad].
        reference: joint reference; a constant set-point by default.
    """

    def __init__(self, model: MacroModel, kp, kd, reference: Reference | None = None):
        super().__init__(model, kp, kd, reference)
        n = model.nv
        self._identity = np.eye(n)
        self._no_feedforward = np.zeros(n)

    def compute_torque(
        self, t: float, q_macro: np.ndarray, v_macro: np.ndarray
    ) -> np.ndarray:
        """Macro joint torque from the macro's readings [N m]."""
        q_r, v_r, _ = self.reference.evaluate(t)
        return joint_torque(
            self._identity,
            self._no_feedforward,
            self.kp,
            self.kd,
            q_r,
            v_r,
            q_macro,
            v_macro,
            self._gravity(q_macro),
        )
