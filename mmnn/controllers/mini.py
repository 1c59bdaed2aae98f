r"""The mini's task-space computed-torque controller (eqs. 7 and 17).

The controller holds only :class:`mmnn.MiniModel` — the mini's own model
placed on the flange — and reads only a :class:`mmnn.sensors.Measurement`.
A decoupler adds the task-space correction NN of eq. (17).
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_vector, non_negative, positive, positive_vector
from ..errors import InvalidParameter, ShapeMismatch, SingularJacobian
from ..interfaces import Decoupler, MiniCommand, TaskErrors
from ..model import MiniModel
from ..sensors import Measurement
from ._kernels import (
    singular_values,
    square_task_torque,
    task_acceleration,
    task_errors,
)
from .decoupler import NoDecoupler
from .references import Reference, check_reference


class MiniTaskSpaceController:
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
        decoupler: the NN term of eq. (17); none by default.
        condition_limit: largest admissible condition number of J when no
            damping is used; beyond it :class:`SingularJacobian` is raised.
        damping: largest damping factor mu [m/rad]; 0 disables damping.
        damping_threshold: smallest singular value below which damping
            starts [m/rad].
        posture: mini joint posture for the null-space term [rad]
            (redundant minis only); defaults to zeros.
        posture_kp: null-space stiffness [1/s^2].
        posture_kd: null-space damping [1/s].
    """

    def __init__(
        self,
        model: MiniModel,
        kp,
        kd,
        lam,
        reference: Reference,
        decoupler: Decoupler | None = None,
        condition_limit: float = 1e6,
        damping: float = 0.0,
        damping_threshold: float = 1e-2,
        posture=None,
        posture_kp: float = 25.0,
        posture_kd: float = 10.0,
    ):
        m = model.task_dim
        self.model = model
        self.task_dim = m
        self.kp = positive_vector(kp, m, "mini kp")
        self.kd = positive_vector(kd, m, "mini kd")
        self.lam = positive_vector(lam, m, "mini lam")
        self.reference = reference  # checked by the property
        self.decoupler = decoupler if decoupler is not None else NoDecoupler(m)
        if self.decoupler.task_dim != m:
            raise InvalidParameter(
                "decoupler task_dim", self.decoupler.task_dim, f"the task has {m} axes"
            )
        self.condition_limit = positive(condition_limit, "condition_limit")
        self.damping = non_negative(damping, "damping")
        self.damping_threshold = positive(damping_threshold, "damping_threshold")
        n = model.nv
        self.posture = (
            np.zeros(n) if posture is None else as_vector(posture, n, "posture")
        )
        self.posture_kp = non_negative(posture_kp, "posture_kp")
        self.posture_kd = non_negative(posture_kd, "posture_kd")
        self._square = m == n and self.damping == 0.0
        self._gains = np.stack((self.kp, self.kd, self.lam))  # for task_errors

    @property
    def reference(self) -> Reference:
        """The task reference; a new one is checked when it is set."""
        return self._reference

    @reference.setter
    def reference(self, reference: Reference) -> None:
        self._reference = check_reference(reference, self.task_dim, "mini reference")

    def reset(self) -> None:
        """Reset the decoupler (the law itself has no state)."""
        self.decoupler.reset()

    def task_errors(self, measurement: Measurement, terms=None) -> TaskErrors:
        """Reference, errors and :math:`a_{des}` from one step's readings.

        Args:
            measurement: the readings.
            terms: the mini's model at the readings, if evaluated (passed on
                to the decoupler).
        """
        meas = measurement
        x_r, xd_r, xdd_r = self.reference.evaluate(meas.t)
        errors = np.empty((4, self.task_dim))
        task_errors(x_r, xd_r, xdd_r, meas.x, meas.xd, self._gains, errors)
        error, error_rate, filtered, a_des = errors
        return TaskErrors(
            meas.t, x_r, xd_r, xdd_r, error, error_rate, filtered, a_des, terms
        )

    def compute_torque(self, measurement: Measurement) -> MiniCommand:
        """Mini joint torque (eq. 17) from one step's readings [N m].

        Raises:
            SingularJacobian: undamped and the Jacobian's condition number
                exceeds ``condition_limit``.
            ShapeMismatch: the decoupler's output is not (m,).
        """
        meas = measurement
        m = self.task_dim
        terms = self.model.evaluate_readings(meas.q, meas.v_mini)
        task = self.task_errors(meas, terms)
        correction = self.decoupler.compute_correction(meas, task)
        if np.shape(correction) != (m,):  # the compiled law below reads m entries
            raise ShapeMismatch("decoupler correction", (m,), np.shape(correction))
        if not isinstance(correction, np.ndarray) or correction.dtype != np.float64:
            correction = np.asarray(correction, dtype=float)
        if self._square:
            tau = np.empty(self.model.nv)
            cond = square_task_torque(
                terms.mass_matrix,
                terms.nonlinear_effects,
                terms.jacobian,
                task.desired_acceleration,
                terms.jacobian_dot_times_v,
                correction,
                tau,
            )
            if not cond <= self.condition_limit:
                raise SingularJacobian(cond, meas.q, self.condition_limit)
        else:
            task_accel = np.empty(m)
            task_acceleration(
                task.desired_acceleration,
                terms.jacobian_dot_times_v,
                correction,
                task_accel,
            )
            accel, cond = self._damped_least_squares(terms.jacobian, task_accel, meas)
            tau = terms.mass_matrix @ accel + terms.nonlinear_effects
        return MiniCommand(tau, correction, task.filtered_error, cond)

    def _damped_least_squares(
        self, jac: np.ndarray, task_accel: np.ndarray, meas: Measurement
    ) -> tuple[np.ndarray, float]:
        m, n = jac.shape
        sigma = singular_values(jac.T)  # (m,), largest first; J^T is (n, m), n >= m
        sigma_min = float(sigma[-1])
        cond = float(sigma[0] / sigma_min) if sigma_min > 0.0 else math.inf
        mu2 = 0.0
        if self.damping > 0.0 and sigma_min < self.damping_threshold:
            ratio = sigma_min / self.damping_threshold
            mu2 = (1.0 - ratio * ratio) * self.damping * self.damping
        elif not cond <= self.condition_limit:
            raise SingularJacobian(cond, meas.q, self.condition_limit)
        gram = jac @ jac.T + mu2 * np.eye(m)
        pinv = jac.T @ np.linalg.inv(gram)  # (n, m)
        accel = pinv @ task_accel
        if n > m:
            posture_accel = (
                self.posture_kp * (self.posture - meas.q_mini)
                - self.posture_kd * meas.v_mini
            )
            accel += posture_accel - pinv @ (jac @ posture_accel)
        return accel, cond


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
