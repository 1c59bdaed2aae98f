r"""Time-delay estimation (TDE, time-delay control) in task space.

With the nominal task dynamics :math:`\ddot x = u + d` under the mini's
computed torque (see :mod:`.dob`), the lumped unknown dynamics of the last
step are what the measured acceleration shows beyond the command applied
then; time-delay estimation takes them as this step's compensation
(Youcef-Toumi & Ito, J. Dyn. Sys. Meas. Control 112(1), 1990; Hsia & Gao,
ICRA 1990):

.. math:: \hat d_k = \hat a_k - u_{k-1-L},\qquad NN_k = -g\,F[\hat d]_k,

with :math:`g \in (0, 1]` a gain and :math:`F` an optional first-order
low-pass (cut-off ``cutoff``; 0 for none). The measured acceleration
:math:`\hat a` depends on the source:

- ``"joints"``: the backward difference of the end-point velocity computed
  from the joint readings, :math:`(\dot y_k - \dot y_{k-1})/dt`. For the
  sampled double integrator with the command held, this is exactly the mean
  acceleration of step :math:`k-1-L`, :math:`u_{k-1-L} + d_{k-1-L}`: with
  exact readings a constant disturbance is cancelled from the first step on.
- ``"end_point"``: the second difference of the sensor's positions,
  :math:`(y_k - 2y_{k-1} + y_{k-2})/dt^2`, the mean over the two steps
  :math:`k-2-L, k-1-L`; compared with the mean of their two commands (the
  sensor's velocity estimate lags by its filter and is not used).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import non_negative, positive
from ..errors import InvalidParameter
from ..interfaces import DecouplerContext, TaskErrors
from ..signals import Measurement
from ..stacking import Stacked
from ._signals import EndPointSignals, History


@dataclass(frozen=True)
class TDESettings:
    """``[decoupler.tde]``: time-delay estimation.

    Attributes:
        gain: fraction g of the estimate that is cancelled, in (0, 1].
        cutoff: first-order low-pass on the estimate [Hz]; 0 for none.
        source: where the end-point is read (``"end_point"`` or
            ``"joints"``, see :mod:`mmnn.estimators.tde`).
    """

    gain: float = 1.0
    cutoff: float = 0.0
    source: str = "end_point"


class TimeDelayEstimator(Stacked):
    """Cancels the last step's lumped disturbance (see the module docstring).

    Args:
        signals: where it reads the end-point.
        task_dim: task dimension m.
        dt: control period [s].
        gain: fraction of the estimate cancelled, in (0, 1].
        cutoff: low-pass on the estimate [Hz]; 0 for none.

    Attributes:
        weights: None (it learns no weights).
    """

    weights = None
    shared = ("task_dim", "dt", "_by_velocity")
    env_fields = ("gain", "cutoff", "_alpha", "_filtered", "_previous")
    parts = ("signals", "_history")

    def __init__(
        self,
        signals: EndPointSignals,
        task_dim: int,
        dt: float,
        gain: float = 1.0,
        cutoff: float = 0.0,
    ):
        self.signals = signals
        self.task_dim = int(task_dim)
        self.dt = positive(dt, "dt")
        gain = positive(gain, "tde gain")
        if gain > 1.0:
            raise InvalidParameter("tde gain", gain, "must be in (0, 1]")
        cutoff = non_negative(cutoff, "tde cutoff")
        if cutoff >= 0.5 / self.dt:
            raise InvalidParameter(
                "tde cutoff", cutoff, f"must be below Nyquist ({0.5 / self.dt:g} Hz)"
            )
        self.gain = np.array([[gain]])
        self.cutoff = np.array([cutoff])
        # exact discretisation of 1/(tau s + 1) for a held input
        self._alpha = np.array(
            [
                [
                    1.0 - math.exp(-2.0 * math.pi * cutoff * self.dt)
                    if cutoff > 0.0
                    else 1.0
                ]
            ]
        )
        self._by_velocity = signals.source == "joints"
        self._history = History(self.task_dim)
        # the last two positions (or the last velocity), newest first
        self._previous = np.zeros((1, 2, self.task_dim))
        self._filtered = np.zeros((1, self.task_dim))
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        m = self.task_dim
        self._accel = np.empty((self.n_env, m))
        self._correction = np.empty((self.n_env, m))
        self._command = np.empty((self.n_env, m))

    def reset(self) -> None:
        """Forget the past readings, commands and the filter."""
        self._history.reset()
        self._seen = 0  # past readings held in _previous
        self._previous[:] = 0.0
        self._filtered[:] = 0.0

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        r""":math:`NN_k = -g F[\hat d]_k`, (N, m) [m/s^2]."""
        y, yd = self.signals.read(measurement)
        dt, past, history = self.dt, self._previous, self._history
        latency = self.signals.latency(measurement, dt)
        history.ensure(latency + 2)
        d_hat = None
        if self._by_velocity:
            if self._seen:
                accel = (yd - past[:, 0]) / dt
                d_hat = accel - history.ago(latency + 1)
            past[:, 0] = yd
            self._seen = 1
        else:
            if self._seen == 2:
                accel = (y - 2.0 * past[:, 0] + past[:, 1]) / (dt * dt)
                mean_u = 0.5 * (history.ago(latency + 1) + history.ago(latency + 2))
                d_hat = accel - mean_u
            past[:, 1] = past[:, 0]
            past[:, 0] = y
            self._seen = min(self._seen + 1, 2)
        if d_hat is not None:
            self._filtered = self._filtered + self._alpha * (d_hat - self._filtered)
        np.multiply(-self.gain, self._filtered, out=self._correction)
        np.add(task.desired_acceleration, self._correction, out=self._command)
        history.push(self._command)
        return self._correction


def build(settings: TDESettings, context: DecouplerContext):
    """The TDE decoupler of ``settings`` for the context's arm."""
    signals = EndPointSignals(settings.source, context)
    return TimeDelayEstimator(
        signals, context.task_dim, context.dt, settings.gain, settings.cutoff
    )
