r"""The sensor-limited floor: exact, non-causal cancellation, same sensors.

A reference, not a bound: it cancels the coupling exactly with privileged
information no real mini has — the true plant, its true state and the
torques acting on the macro (its controller's and the disturbance) at this
very step — while its feedback still uses the measurements:

.. math::

    a_{des} = \ddot x_r + K_d(\dot x_r - \hat{\dot x}) + K_p(x_r - \hat x),
    \qquad J M^{-1}(S\tau_{mini} + \tau_{other} - h) + \dot J v = a_{des},

solved for :math:`\tau_{mini}` (S selects the mini joints). The torque is
held over the control step while the coupling keeps changing, so the
equation is solved at the step's predicted midpoint (a predictor-corrector
pass: solve at the start, advance half a step with the resulting
acceleration, solve again there), which leaves an O(dt^2) residual instead
of O(dt). The true end-point then follows the acceleration the measured
feedback asks for; what error remains is mostly what the sensors (noise,
latency, sample rate, velocity estimation) leave. A causal decoupler can
still come out ahead of it: the floor feeds the same noisy feedback back
at full gain, and a decoupler that also filters may leave less.
"""

from __future__ import annotations

import numpy as np

from ..controllers._kernels import condition_number
from ..controllers.decoupler import NoDecoupler
from ..controllers.mini import MiniTaskSpaceController
from ..errors import ConfigurationError
from ..interfaces import MiniCommand, Plant, PlantSnapshot
from ..sensors import Measurement


class SensorLimitedFloor:
    """Mini controller with exact, non-causal cancellation of the coupling.

    Args:
        law: the mini's own task-space law (its model, gains and reference;
            its decoupler is not used).
        dt: control period [s], for the midpoint prediction.

    Attributes:
        task_dim: task dimension m.
        reference: the task reference (the law's).
        decoupler: a :class:`~mmnn.controllers.NoDecoupler` (the floor
            cancels by itself).
    """

    def __init__(self, law: MiniTaskSpaceController, dt: float = 1e-3):
        self.law = law
        self.task_dim = law.task_dim
        self.reference = law.reference
        self.decoupler = NoDecoupler(law.task_dim)
        self.dt = dt
        self._plant: Plant | None = None
        self._truth: PlantSnapshot | None = None

    def reset(self) -> None:
        """Forget the last observation."""
        self._truth = None

    def observe_plant(self, plant: Plant, snapshot: PlantSnapshot) -> None:
        """The true plant and its state at the start of this step."""
        self._plant = plant
        self._truth = snapshot

    def _exact_torque(self, q, v, tau_other, a_des) -> np.ndarray:
        """Mini torque giving the true end-point acceleration a_des at (q, v).

        All in the plant's full coordinates (a flexible macro's passive
        joints included).
        """
        terms = self._plant.dynamics(q, v)
        j_minv = np.linalg.solve(terms.mass, terms.jacobian.T).T  # J M^-1
        gain = j_minv[:, self._plant.mini_indices]  # J M^-1 S
        rhs = a_des - terms.jacobian_dot_times_v - j_minv @ (tau_other - terms.bias)
        return np.linalg.lstsq(gain, rhs, rcond=None)[0]

    def compute_torque(self, measurement: Measurement) -> MiniCommand:
        """Mini torque that makes the true end-point follow a_des exactly.

        Raises:
            ConfigurationError: the simulator did not hand over the plant.
        """
        if self._truth is None:
            raise ConfigurationError(
                "SensorLimitedFloor needs the true plant: pass it to the Simulator "
                "as one of its observers"
            )
        meas = measurement
        plant, truth = self._plant, self._truth
        q, v = plant.full_state(truth.q, truth.v)
        tau_other = np.zeros(v.size)
        tau_other[plant.actuated_indices] = truth.tau_other
        task = self.law.task_errors(meas)
        a_des = task.desired_acceleration
        tau = self._exact_torque(q, v, tau_other, a_des)
        # predictor-corrector: the same command at the step's midpoint
        full = tau_other.copy()
        full[plant.mini_indices] += tau
        accel = plant.forward_dynamics(q, v, full)
        half = 0.5 * self.dt
        tau = self._exact_torque(q + half * v, v + half * accel, tau_other, a_des)
        # what the standard law (eq. 17) would have needed as NN, for the log
        terms = self.law.model.evaluate_readings(meas.q, meas.v_mini)
        accel = np.linalg.solve(terms.mass_matrix, tau - terms.nonlinear_effects)
        correction = terms.jacobian @ accel + terms.jacobian_dot_times_v - a_des
        cond = float(condition_number(terms.jacobian))
        return MiniCommand(tau, correction, task.filtered_error, cond)
