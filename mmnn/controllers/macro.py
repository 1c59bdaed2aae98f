r"""The macro's own controller: a closed box that reads only its encoders.

These controllers stand for an industrial robot's controller, which the
user cannot change. Each receives the macro's own model
(:class:`mmnn.MacroModel`, no knowledge of the mini it carries) and, at run
time, only the macro's joint readings. Every environment has its own gains
and reference; the law is one compiled call for all.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_matrix, positive_vector
from ..errors import InvalidParameter
from ..model import MacroModel
from ..stacking import Stacked
from ._kernels import batch_joint_torque
from .references import ConstantReference, Reference, check_reference


class _MacroJointController(Stacked):
    """Shared set-up: gains per joint and a joint reference of the right size."""

    shared = ("nv", "gravity_free", "scale")
    env_fields = ("kp", "kd", "models", "_inertia")
    parts = ("reference",)

    #: ``"inertia"`` (eq. 6: scaled by an inertia) or ``"unit"`` (PD + gravity).
    scale = "unit"

    def __init__(self, model: MacroModel, kp, kd, reference: Reference | None):
        n = model.nv
        self.nv = n
        self.models = [model]
        self.gravity_free = model.gravity_free
        self.kp = positive_vector(kp, n, "macro kp")[None]
        self.kd = positive_vector(kd, n, "macro kd")[None]
        self.n_env = 1
        self.reference = check_reference(
            reference or ConstantReference(np.zeros(n)), n, "macro reference"
        )
        self._inertia = np.eye(n)[None]

    @property
    def model(self) -> MacroModel:
        """The macro's own model (first environment)."""
        return self.models[0]

    def _allocate(self) -> None:
        self._gravity = np.zeros((self.n_env, self.nv))
        self._tau = np.empty((self.n_env, self.nv))

    def reset(self) -> None:
        """No internal state."""

    def feedback_gains(self, q_macro: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""The law's linear feedback at ``q_macro`` (first environment).

        :math:`\partial\tau/\partial\theta = -K` and
        :math:`\partial\tau/\partial\dot\theta = -D` at zero tracking error,
        the gravity term's gradient left out.

        Args:
            q_macro: the macro's joint positions, (n,) [rad].

        Returns:
            ``(K [N m/rad], D [N m s/rad])``, each (n, n).
        """
        scale = self._scale(np.asarray(q_macro, dtype=float))
        return scale * self.kp[0], scale * self.kd[0]

    def _scale(self, q_macro: np.ndarray) -> np.ndarray:
        """The matrix the PD terms are multiplied by, (n, n)."""
        return np.eye(self.nv)

    def _offset(self, q_macro: np.ndarray) -> np.ndarray:
        """Gravity torque of the macro's own links, (N, n) [N m] (zeros without)."""
        if not self.gravity_free:
            for e, model in enumerate(self.models):
                self._gravity[e] = model.gravity_unchecked(q_macro[e])
        return self._gravity

    def _law(self, scale, a_r, q_r, v_r, q_macro, v_macro) -> np.ndarray:
        batch_joint_torque(
            scale,
            a_r,
            self.kp,
            self.kd,
            q_r,
            v_r,
            q_macro,
            v_macro,
            self._offset(q_macro),
            self._tau,
        )
        return self._tau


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

    Attributes:
        inertia: the fixed inertia (first environment), or None when it is
            evaluated at every reading.
    """

    scale = "inertia"
    shared = ("nv", "gravity_free", "scale", "varying")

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
            inertia = as_matrix(inertia, (n, n), "macro inertia")
            symmetric = np.allclose(inertia, inertia.T)
            if not symmetric or np.linalg.eigvalsh(inertia).min() <= 0.0:
                raise InvalidParameter(
                    "macro inertia",
                    inertia.tolist(),
                    "a mass matrix must be symmetric positive definite [kg m^2]",
                )
        elif model.constant_inertia:
            inertia = model.mass_matrix(np.zeros(n))
        self.varying = inertia is None  # evaluated at every reading
        if not self.varying:
            self._inertia = np.array(inertia, dtype=float)[None]
        self._allocate()

    @property
    def inertia(self) -> np.ndarray | None:
        """The fixed inertia of the first environment, or None (evaluated)."""
        return None if self.varying else self._inertia[0]

    def _scale(self, q_macro: np.ndarray) -> np.ndarray:
        """The macro's own inertia at ``q_macro``, or the fixed one [kg m^2]."""
        if self.varying:
            return self.model.mass_matrix(q_macro)
        return self._inertia[0].copy()

    def compute_torque(
        self, t: float, q_macro: np.ndarray, v_macro: np.ndarray
    ) -> np.ndarray:
        """Macro joint torques (eq. 6) from its readings, (N, n) [N m]."""
        q_r, v_r, a_r = self.reference.evaluate(t)
        if self.varying:
            for e, model in enumerate(self.models):
                self._inertia[e] = model.mass_matrix_unchecked(q_macro[e])
        return self._law(self._inertia, a_r, q_r, v_r, q_macro, v_macro)

    def _allocate(self) -> None:
        super()._allocate()
        if self.varying:
            self._inertia = np.empty((self.n_env, self.nv, self.nv))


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
        self._allocate()

    def _allocate(self) -> None:
        super()._allocate()
        self._inertia = np.repeat(np.eye(self.nv)[None], self.n_env, axis=0)
        self._no_feedforward = np.zeros((self.n_env, self.nv))

    def compute_torque(
        self, t: float, q_macro: np.ndarray, v_macro: np.ndarray
    ) -> np.ndarray:
        """Macro joint torques from its readings, (N, n) [N m]."""
        q_r, v_r, _ = self.reference.evaluate(t)
        return self._law(
            self._inertia, self._no_feedforward, q_r, v_r, q_macro, v_macro
        )
