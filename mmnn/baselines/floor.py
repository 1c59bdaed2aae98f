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

It runs the mini's own :class:`mmnn.Controller` for its processing of the
readings and its task errors.
"""

from __future__ import annotations

import numpy as np

from ..controllers import Controller
from ..controllers._kernels import (
    batch_condition_number,
    exact_torques,
    law_correction,
)
from ..errors import ConfigurationError
from ..interfaces import PlantSnapshot, PlantTruth
from ..signals import Readings
from .reference import PrivilegedReference


class SensorLimitedFloor(PrivilegedReference):
    """Mini torques with exact, non-causal cancellation of the coupling.

    Args:
        controller: the mini's controller (its law's model, gains and
            reference; its decoupler is not used).
        dt: control period [s], for the midpoint prediction.
    """

    def __init__(self, controller: Controller, dt: float = 1e-3):
        super().__init__(controller, dt)
        self._truth: PlantSnapshot | None = None
        self._terms = None

    def _allocate(self) -> None:
        super()._allocate()
        n, nv = self.n_env, self.controller.torque.shape[1]
        self.torque = np.zeros((n, nv))
        self._condition = np.zeros(n)
        self._singular = np.zeros(n, dtype=bool)

    @property
    def condition(self) -> np.ndarray:
        """The mini's task Jacobian's condition number this tick, (N,)."""
        return self._condition

    def singular(self) -> np.ndarray:
        """No environment: the floor solves with the true plant (all False)."""
        return self._singular

    def reset(self) -> None:
        """Forget the last observation."""
        super().reset()
        self._truth = None

    def observe_plant(self, truth: PlantTruth, snapshot: PlantSnapshot) -> None:
        """The true plant's truth and its state at the start of this step."""
        self._plant = truth
        self._truth = snapshot

    def _exact_torque(self, q, v, tau_other, a_des, out) -> None:
        """Mini torques giving the true end-point acceleration a_des at (q, v).

        All in the plant's full coordinates (a flexible macro's passive
        joints included), (n, ...) rows of this reference's environments;
        the least-squares (minimum-norm) torques when the mini has more
        joints than task axes. Written into ``out`` (n, n_mini) [N m].
        """
        plant, terms = self._plant, self._terms
        plant.dynamics_rows(q, v, self._rows, terms)
        exact_torques(*terms, tau_other, a_des, plant.mini_indices, out)

    def tick(self, t: float, readings: Readings, strict: bool = True) -> np.ndarray:
        """Mini torques that make the true end-point follow a_des exactly.

        Raises:
            ConfigurationError: the simulator did not hand over the plant.
        """
        if self._truth is None:
            raise ConfigurationError(
                "SensorLimitedFloor needs the true plant: the Simulator hands it "
                "over (observe_plant) before every step"
            )
        controller = self.controller
        meas = controller.measurement
        controller.processing.process(t, readings, meas)
        task = controller.law.task_errors(meas)
        plant, truth = self._plant, self._truth
        self._rows = truth.rows
        q, v = plant.full_states(truth.q, truth.v, truth.rows)
        n = q.shape[0]
        if self._terms is None or self._terms[0].shape[0] != n:
            nv, m = v.shape[1], self.task_dim
            self._terms = (
                np.empty((n, nv, nv)),
                np.empty((n, nv)),
                np.empty((n, m, nv)),
                np.empty((n, m)),
            )
        tau_other = np.zeros(v.shape)
        tau_other[:, plant.actuated_indices] = truth.tau_other
        a_des = task.desired_acceleration
        tau = self.torque
        self._exact_torque(q, v, tau_other, a_des, tau)
        # predictor-corrector: the same command at the step's midpoint
        full = tau_other.copy()
        full[:, plant.mini_indices] += tau
        accel = np.empty(v.shape)
        plant.forward_dynamics_rows(q, v, full, truth.rows, accel)
        half = 0.5 * self.dt
        self._exact_torque(q + half * v, v + half * accel, tau_other, a_des, tau)
        # what the standard law (eq. 17) would have needed as NN, for the log
        terms = task.model_terms
        law_correction(
            terms.mass_matrix,
            terms.nonlinear_effects,
            terms.jacobian,
            terms.jacobian_dot_times_v,
            tau,
            a_des,
            self.correction,
        )
        batch_condition_number(terms.jacobian, self._condition)
        return tau
