r"""The mini's task-space computed-torque law (eqs. 7 and 17).

The law holds only :class:`mmnn.MiniModel` — the mini's own model placed on
the flange — and reads only the controller's
:class:`~mmnn.signals.Measurement`. A decoupler adds the task-space
correction NN of eq. (17).
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_vector, non_negative, positive, positive_vector
from ..errors import InvalidParameter, ShapeMismatch, SingularJacobian
from ..interfaces import TaskErrors
from ..model import MiniModel, MiniModels
from ..signals import Measurement
from ..stacking import Stacked
from ._kernels import (
    batch_square_task_torque,
    batch_task_errors,
    singular_values,
    task_acceleration,
)
from .references import Reference, check_reference


class MiniTaskSpaceLaw(Stacked):
    r"""Task-space computed torque on the mini's own model (eq. 17).

    .. math::

        \tau_{mini} = \tilde M_{22} J^{-1}\left(\ddot x_r + K_d(\dot x_r - \dot x)
            + K_p(x_r - x) - \dot J\dot\theta + NN\right) + \tilde C

    With ``NN = 0`` this is eq. (7). Without coupling, the task error
    :math:`e = x_r - x` obeys :math:`\ddot e + K_d\dot e + K_p e = 0`
    (eqs. 11-12). The filtered error :math:`e_v = \dot e + \lambda e`
    (eqs. 13-14) drives the decoupler's adaptation.

    For a redundant mini (more joints than task axes) :math:`J^{-1}` is the
    (damped) least-squares inverse and a null-space term pulls the joints
    towards a posture. Near a singularity the inverse is damped
    (:math:`J^T(JJ^T + \mu^2 I)^{-1}`, :math:`\mu` growing as the smallest
    singular value falls below ``damping_threshold``).

    Args:
        model: the mini's knowledge.
        kp: task stiffness per axis [1/s^2].
        kd: task damping per axis [1/s].
        lam: filtered-error bandwidth lambda per axis [1/s].
        reference: task reference (position [m], velocity, acceleration).
        condition_limit: largest admissible condition number of J when no
            damping is used; beyond it the law reports the Jacobian singular.
        damping: largest damping factor mu [m/rad]; 0 disables damping.
        damping_threshold: smallest singular value below which damping
            starts [m/rad].
        posture: mini joint posture for the null-space term [rad]
            (redundant minis only); defaults to zeros.
        posture_kp: null-space stiffness [1/s^2].
        posture_kd: null-space damping [1/s].

    Attributes:
        condition: the task Jacobian's condition number at the last torque,
            per environment, (N,).
    """

    shared = ("task_dim", "nv", "square")
    env_fields = (
        "kp",
        "kd",
        "lam",
        "_gains",
        "condition_limit",
        "damping",
        "damping_threshold",
        "posture",
        "posture_kp",
        "posture_kd",
    )
    parts = ("_reference", "models")

    def __init__(
        self,
        model: MiniModel,
        kp,
        kd,
        lam,
        reference: Reference,
        condition_limit: float = 1e6,
        damping: float = 0.0,
        damping_threshold: float = 1e-2,
        posture=None,
        posture_kp: float = 25.0,
        posture_kd: float = 10.0,
    ):
        m = model.task_dim
        self.task_dim = m
        self.models = MiniModels([model])
        self.kp = positive_vector(kp, m, "mini kp")[None]
        self.kd = positive_vector(kd, m, "mini kd")[None]
        self.lam = positive_vector(lam, m, "mini lam")[None]
        self.n_env = 1
        self.reference = reference  # checked by the property
        self.condition_limit = np.array([positive(condition_limit, "condition_limit")])
        damping = non_negative(damping, "damping")
        self.damping = np.array([damping])
        self.damping_threshold = np.array(
            [positive(damping_threshold, "damping_threshold")]
        )
        n = model.nv
        self.nv = n
        self.posture = (
            np.zeros((1, n))
            if posture is None
            else as_vector(posture, n, "posture")[None]
        )
        self.posture_kp = np.array([non_negative(posture_kp, "posture_kp")])
        self.posture_kd = np.array([non_negative(posture_kd, "posture_kd")])
        self.square = m == n and damping == 0.0
        self._gains = np.stack((self.kp, self.kd, self.lam), axis=1)  # (N, 3, m)
        self._allocate()

    def _allocate(self) -> None:
        n, m, nv = self.n_env, self.task_dim, self.nv
        self._errors = np.empty((n, 4, m))
        self._terms = self.models.terms()
        self.torque_out = np.empty((n, nv))
        self.condition = np.zeros(n)
        self._singular = np.zeros(n, dtype=bool)
        self.n_singular = 0
        error, rate, filtered, a_des = (self._errors[:, i] for i in range(4))
        self._a_des = a_des
        x_r, xd_r, xdd_r = self.reference.evaluate(0.0)
        self.task = TaskErrors(
            0.0, x_r, xd_r, xdd_r, error, rate, filtered, a_des, self._terms
        )

    @property
    def reference(self) -> Reference:
        """The task reference; a new one is checked when it is set."""
        return self._reference

    @reference.setter
    def reference(self, reference: Reference) -> None:
        self._reference = check_reference(
            reference, self.task_dim, "mini reference", self.n_env
        )
        if hasattr(self, "task"):  # the task's reference rows, until the next tick
            self.task.x_r, self.task.xd_r, self.task.xdd_r = reference.evaluate(0.0)

    def reset(self) -> None:
        """The law has no state."""

    def task_errors(self, measurement: Measurement) -> TaskErrors:
        """Reference, errors, :math:`a_{des}` and the mini's model at the readings.

        The returned :class:`~mmnn.interfaces.TaskErrors` is the law's own,
        refreshed in place at every call.
        """
        meas, task = measurement, self.task
        self.models.evaluate_readings(meas.q, meas.v, self._terms)
        t = float(meas.t[0])
        x_r, xd_r, xdd_r = self._reference.evaluate(t)
        batch_task_errors(x_r, xd_r, xdd_r, meas.x, meas.xd, self._gains, self._errors)
        task.t, task.x_r, task.xd_r, task.xdd_r = t, x_r, xd_r, xdd_r
        return task

    def torque(self, correction: np.ndarray, measurement: Measurement) -> np.ndarray:
        """Mini joint torques (eq. 17) with the decoupler's NN, (N, n) [N m].

        Uses the task errors and model terms of the last :meth:`task_errors`;
        :attr:`condition` holds each environment's Jacobian condition number
        (a singular Jacobian gives NaN torques: see :meth:`singular`).

        Raises:
            ShapeMismatch: the correction is not (N, m).
        """
        n, m = self.n_env, self.task_dim
        if correction.__class__ is not np.ndarray or correction.dtype != np.float64:
            correction = np.asarray(correction, dtype=float)
        if correction.shape != (n, m):  # the compiled law reads these entries
            raise ShapeMismatch("decoupler correction", (n, m), correction.shape)
        mass, nle, jac, jdv = self._terms
        tau = self.torque_out
        if self.square:
            self.n_singular = batch_square_task_torque(
                mass,
                nle,
                jac,
                self._a_des,
                jdv,
                correction,
                tau,
                self.condition,
                self.condition_limit,
                self._singular,
            )
            if self.n_singular:
                tau[self._singular] = np.nan
            return tau
        for e in range(n):
            task_accel = np.empty(m)
            task_acceleration(self._errors[e, 3], jdv[e], correction[e], task_accel)
            accel, self.condition[e], self._singular[e] = self._damped_least_squares(
                e, jac[e], task_accel, measurement
            )
            tau[e] = mass[e] @ accel + nle[e]
        self.n_singular = int(self._singular.sum())
        return tau

    def singular(self) -> np.ndarray:
        """Environments whose last torque met a singular Jacobian, (N,) bool.

        Undamped (or damped but not near enough to its threshold), a
        condition number beyond ``condition_limit``; their torques are NaN.
        """
        return self._singular

    def singular_error(self, e: int, measurement: Measurement) -> SingularJacobian:
        """The error that environment ``e``'s singular Jacobian raises."""
        return SingularJacobian(
            float(self.condition[e]), measurement.q[e], float(self.condition_limit[e])
        )

    def _damped_least_squares(
        self, e: int, jac: np.ndarray, task_accel: np.ndarray, meas: Measurement
    ) -> tuple[np.ndarray, float, bool]:
        m, n = jac.shape
        sigma = singular_values(jac.T)  # (m,), largest first; J^T is (n, m), n >= m
        sigma_min = float(sigma[-1])
        cond = float(sigma[0] / sigma_min) if sigma_min > 0.0 else math.inf
        mu2 = 0.0
        damping, threshold = float(self.damping[e]), float(self.damping_threshold[e])
        if damping > 0.0 and sigma_min < threshold:
            ratio = sigma_min / threshold
            mu2 = (1.0 - ratio * ratio) * damping * damping
        elif not cond <= self.condition_limit[e]:
            return np.full(n, np.nan), cond, True
        gram = jac @ jac.T + mu2 * np.eye(m)
        pinv = jac.T @ np.linalg.inv(gram)  # (n, m)
        accel = pinv @ task_accel
        if n > m:
            posture_accel = (
                self.posture_kp[e] * (self.posture[e] - meas.q_mini[e])
                - self.posture_kd[e] * meas.v_mini[e]
            )
            accel += posture_accel - pinv @ (jac @ posture_accel)
        return accel, cond, False


def assumption3_rate(kp: float, kd: float, lam: float) -> float:
    r"""Decay rate Q of Assumption 3 for one task axis [1/s].

    Without coupling, :math:`\dot e_v = -(k_d - \lambda)e_v + ((k_d-\lambda)
    \lambda - k_p)e`. Assumption 3 (:math:`\dot V \le -Q e_v^2` for all
    states) holds exactly when the second term vanishes,
    :math:`\lambda^2 - k_d\lambda + k_p = 0`, and then :math:`Q = k_d - \lambda`.
    For :math:`k_p = 400`, :math:`k_d = 40`, :math:`\lambda = 20`: Q = 20.

    Raises:
        InvalidParameter: lambda is not a root of :math:`\lambda^2 - k_d\lambda
            + k_p`, so no Q exists.
    """
    residual = lam * lam - kd * lam + kp
    if not math.isclose(residual, 0.0, abs_tol=1e-9 * max(kp, 1.0)):
        raise InvalidParameter(
            "lam",
            lam,
            f"Assumption 3 needs lam^2 - kd lam + kp = 0 (got {residual:.4g}); "
            f"roots are {np.roots([1.0, -kd, kp])}",
        )
    return kd - lam
