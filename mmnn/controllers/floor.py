r"""The sensor-limited floor: exact cancellation, non-causal, same sensors.

No causal decoupler can do better than cancelling the coupling exactly. This
controller does that with privileged information no real mini has — the
full model, the plant's true state and the torques acting on the macro
(its controller's and the disturbance) at this very step — while its
feedback still uses the measurements:

.. math::

    a_{des} = \ddot x_r + K_d(\dot x_r - \hat{\dot x}) + K_p(x_r - \hat x),
    \qquad J M^{-1}(S\tau_{mini} + \tau_{other} - h) + \dot J v = a_{des},

solved for :math:`\tau_{mini}` (S selects the mini joints). The torque is
held over the control step while the coupling keeps changing, so the
equation is solved at the step's predicted midpoint (a predictor-corrector
pass: solve at the start, advance half a step with the resulting
acceleration, solve again there), which leaves an O(dt^2) residual instead
of O(dt). The true end-point then follows the acceleration the measured
feedback asks for, and what error remains is what the sensors (noise,
latency, sample rate, velocity estimation) leave: the floor.
"""

from __future__ import annotations

import numpy as np

from ..model import MacroMiniModel
from ..sensors import Measurement
from .mini import MiniTaskSpaceController


class SensorLimitedFloorController(MiniTaskSpaceController):
    """Mini controller with exact, non-causal cancellation of the coupling.

    Args:
        plant: the full model (privileged).
        *args: as :class:`MiniTaskSpaceController` (model, gains, reference).
        dt: control period [s], for the midpoint prediction.
        **kwargs: as :class:`MiniTaskSpaceController`.

    Attributes:
        privileged: True; the simulator calls :meth:`observe_plant` before
            every :meth:`compute_torque`.
    """

    privileged = True

    def __init__(self, plant: MacroMiniModel, *args, dt: float = 1e-3, **kwargs):
        super().__init__(*args, **kwargs)
        self.plant = plant
        self.plant_dt = dt
        self._truth: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def observe_plant(
        self, q: np.ndarray, v: np.ndarray, tau_other: np.ndarray
    ) -> None:
        """True state (q, v) and every torque except the mini's, (nv,) [N m]."""
        self._truth = (q, v, tau_other)

    def _exact_torque(self, q, v, tau_other, a_des) -> np.ndarray:
        """Mini torque giving the true end-point acceleration a_des at (q, v)."""
        plant, nm = self.plant, self.plant.n_macro
        mass = plant.mass_matrix(q)
        bias = plant.nonlinear_effects(q, v)
        jac = plant.task_jacobian(q)
        jdv = plant.task_jacobian_dot_times_v(q, v)
        j_minv = np.linalg.solve(mass, jac.T).T  # J M^-1, (m, nv)
        gain = j_minv[:, nm:]  # J M^-1 S
        rhs = a_des - jdv - j_minv @ (tau_other - bias)
        return np.linalg.lstsq(gain, rhs, rcond=None)[0]

    def compute_torque(self, measurement: Measurement) -> np.ndarray:
        """Mini torque that makes the true end-point follow a_des exactly."""
        if self._truth is None:
            raise RuntimeError("SensorLimitedFloorController needs observe_plant()")
        meas = measurement
        q, v, tau_other = self._truth
        plant, nm = self.plant, self.plant.n_macro
        x_r, xd_r, xdd_r = self.reference.evaluate(meas.t)
        error = x_r - meas.x
        error_rate = xd_r - meas.xd
        a_des = xdd_r + self.kd * error_rate + self.kp * error
        tau = self._exact_torque(q, v, tau_other, a_des)
        # predictor-corrector: the same command at the step's midpoint
        full = tau_other.copy()
        full[nm:] += tau
        accel = plant.forward_dynamics(q, v, full)
        half = 0.5 * self.plant_dt
        tau = self._exact_torque(q + half * v, v + half * accel, tau_other, a_des)
        # what the standard law (eq. 17) would have needed as NN, for the log
        terms = self.model.evaluate_readings(meas.q, meas.v_mini)
        accel = np.linalg.solve(terms.mass_matrix, tau - terms.nonlinear_effects)
        self.correction = terms.jacobian @ accel + terms.jacobian_dot_times_v - a_des
        self.error = error
        self.error_rate = error_rate
        self.filtered_error = error_rate + self.lam * error
        self.condition_number = float(np.linalg.cond(terms.jacobian))
        return tau
