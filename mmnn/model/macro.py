r"""The macro controller's knowledge: the macro's own links, not its payload.

An industrial controller is tuned for the arm itself. It knows the macro's
links (for eq. 2, :math:`\tilde m_{11}\ddot\theta_1 = \tau_1`) and computes
gravity from them; it does not know the mini it carries.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validation import as_vector


class MacroModel:
    """Dynamics of the macro's own links (eq. 2), the mini removed.

    Built by :meth:`mmnn.MacroMiniModel.macro_knowledge`.

    Attributes:
        nv: number of macro joints.
        joint_names: macro joint names, in order.
        gravity_free: True when gravity can do no work on the macro for any
            configuration (every joint revolute about the gravity axis, like
            the paper's planar macro); the control loop then skips the
            gravity term, which is identically zero.
        constant_inertia: True for a single-joint macro, whose inertia about
            its own axis does not depend on its angle; the control loop then
            evaluates it once.
    """

    def __init__(self, model: pin.Model):
        self._model = model
        self._data = model.createData()
        self.nv = model.nv
        self.joint_names = tuple(model.names[1:])
        self.gravity_free = _gravity_free(model)
        self.constant_inertia = model.nv == 1

    def mass_matrix(self, q_macro) -> np.ndarray:
        r""":math:`\tilde M` of the macro's own links, (n, n) [kg m^2].

        For the paper's 1-link macro this is :math:`\tilde m_{11} = m_1 l_1^2/3`.
        """
        q_macro = as_vector(q_macro, self.nv, "q_macro")
        return pin.crba(self._model, self._data, q_macro)

    def gravity(self, q_macro) -> np.ndarray:
        """Gravity torque of the macro's own links, (n,) [N m]."""
        q_macro = as_vector(q_macro, self.nv, "q_macro")
        return pin.computeGeneralizedGravity(self._model, self._data, q_macro)

    def nonlinear_effects(self, q_macro, v_macro) -> np.ndarray:
        """Coriolis, centrifugal and gravity torque of the own links [N m]."""
        q_macro = as_vector(q_macro, self.nv, "q_macro")
        v_macro = as_vector(v_macro, self.nv, "v_macro")
        return pin.nonLinearEffects(self._model, self._data, q_macro, v_macro)

    def gravity_unchecked(self, q_macro: np.ndarray) -> np.ndarray:
        """:meth:`gravity` without input checks, for the control loop."""
        return pin.computeGeneralizedGravity(self._model, self._data, q_macro)

    def mass_matrix_unchecked(self, q_macro: np.ndarray) -> np.ndarray:
        """:meth:`mass_matrix` without input checks, for the control loop."""
        return pin.crba(self._model, self._data, q_macro)


def _gravity_free(model: pin.Model) -> bool:
    """Whether every joint is revolute about an axis parallel to gravity.

    Rotations about vertical axes keep the following axes vertical, so the
    gravity torque is then zero in every configuration.
    """
    g = np.array(model.gravity.linear)
    if not np.any(g):
        return True
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    jac = np.asarray(data.J).reshape(6, model.nv)  # world frame; 1-D when nv = 1
    g_hat = g / np.linalg.norm(g)
    for col in range(model.nv):
        angular = jac[3:, col]
        revolute = abs(np.linalg.norm(angular) - 1.0) < 1e-12
        if not revolute or np.linalg.norm(np.cross(angular, g_hat)) > 1e-12:
            return False
    return True
