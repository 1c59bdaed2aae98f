r"""Linear extended state observer (ESO, the core of ADRC), per task axis.

Each task axis is, under the mini's computed torque, :math:`\ddot x = u + f`
with :math:`u` the commanded task acceleration (:math:`b_0 = 1`) and
:math:`f` the total disturbance (:math:`f = -r`). The ESO extends the state
with :math:`f` and observes :math:`z = (x, \dot x, f)` from the measured
position; the decoupler cancels :math:`NN = -\hat f` (Han, IEEE Trans. Ind.
Electron. 56(3), 2009; bandwidth parameterisation: Gao, ACC 2003).

Discretisation: the current-estimator form of Miklosovic, Radke & Gao (ACC
2006). With the chain of three integrators sampled with the input held,
:math:`\Phi = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]`,
:math:`\Gamma = (dt^2/2, dt, 0)`, :math:`C = (1, 0, 0)`:

.. math::

    \bar z_k = \Phi \hat z_{k-1} + \Gamma u_{k-1-L},\qquad
    \hat z_k = \bar z_k + \ell\,(y_k - C\bar z_k),

and the gains that put every eigenvalue of the estimation error's dynamics
:math:`(I - \ell C)\Phi` at :math:`\beta = e^{-\omega_o dt}`, the discrete
image of a triple pole at :math:`-\omega_o`:

.. math::

    \ell = \left(1 - \beta^3,\ \tfrac{3}{2\,dt}(1 - \beta)^2(1 + \beta),\
           \tfrac{1}{dt^2}(1 - \beta)^3\right).

With a sensor latency of L steps the command is delayed by L too, so the
observer estimates the state (and the disturbance) L steps back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import positive
from ..errors import InvalidParameter
from ..interfaces import DecouplerContext, TaskErrors
from ..signals import Measurement
from ..stacking import Stacked
from ._signals import EndPointSignals, History


@dataclass(frozen=True)
class ESOSettings:
    r"""``[decoupler.eso]``: the linear extended state observer.

    Attributes:
        bandwidth: observer bandwidth :math:`\omega_o / 2\pi` [Hz].
        source: where the end-point is read (``"end_point"`` or ``"joints"``).
    """

    bandwidth: float = 10.0
    source: str = "end_point"


def observer_matrices(dt: float, bandwidth: float):
    r""":math:`\Phi`, :math:`\Gamma` and the gains :math:`\ell` of the discrete ESO.

    Args:
        dt: control period [s].
        bandwidth: :math:`\omega_o / 2\pi` [Hz].
    """
    beta = math.exp(-2.0 * math.pi * bandwidth * dt)
    phi = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    gamma = np.array([0.5 * dt * dt, dt, 0.0])
    gains = np.array(
        [
            1.0 - beta**3,
            1.5 / dt * (1.0 - beta) ** 2 * (1.0 + beta),
            (1.0 - beta) ** 3 / (dt * dt),
        ]
    )
    return phi, gamma, gains


class ExtendedStateObserver(Stacked):
    """One ESO per task axis; cancels the estimated total disturbance.

    Args:
        signals: where it reads the end-point.
        task_dim: task dimension m.
        dt: control period [s].
        bandwidth: observer bandwidth [Hz], below the Nyquist frequency.

    Attributes:
        weights: None (it learns no weights).
        state: the estimates, (N, 3, m): rows position, velocity,
            disturbance; None before the first reading.
    """

    weights = None
    shared = ("task_dim", "dt")
    env_fields = ("bandwidth", "_gains", "state")
    parts = ("signals", "_history")

    def __init__(
        self, signals: EndPointSignals, task_dim: int, dt: float, bandwidth: float
    ):
        self.signals = signals
        self.task_dim = int(task_dim)
        self.dt = positive(dt, "dt")
        bandwidth = positive(bandwidth, "eso bandwidth")
        if bandwidth >= 0.5 / self.dt:
            raise InvalidParameter(
                "eso bandwidth",
                bandwidth,
                f"must be below Nyquist ({0.5 / self.dt:g} Hz)",
            )
        self.bandwidth = np.array([bandwidth])
        self._phi, self._gamma, gains = observer_matrices(dt, bandwidth)
        self._gains = gains[None]
        self._history = History(self.task_dim)
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        m = self.task_dim
        self._correction = np.empty((self.n_env, m))
        self._command = np.empty((self.n_env, m))

    def reset(self) -> None:
        """Forget the estimates and the commands."""
        self._history.reset()
        self.state = None

    def update(self, y: np.ndarray, yd: np.ndarray, u_delayed: np.ndarray) -> None:
        """One predict-correct step with positions ``y`` (N, m), the delayed command.

        The first call starts the estimates at the reading (velocity from the
        source, zero disturbance).
        """
        if self.state is None:
            self.state = np.stack((y, yd, np.zeros_like(y)), axis=1)
            return
        predicted = np.matmul(self._phi, self.state) + (
            self._gamma[None, :, None] * u_delayed[:, None, :]
        )
        self.state = (
            predicted + self._gains[:, :, None] * (y - predicted[:, 0])[:, None, :]
        )

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        r""":math:`NN = -\hat f`, (N, m) [m/s^2]."""
        y, yd = self.signals.read(measurement)
        latency = self.signals.latency(measurement, self.dt)
        self._history.ensure(latency + 1)
        self.update(y, yd, self._history.ago(latency + 1))
        np.negative(self.state[:, 2], out=self._correction)
        np.add(task.desired_acceleration, self._correction, out=self._command)
        self._history.push(self._command)
        return self._correction


def build(settings: ESOSettings, context: DecouplerContext):
    """The ESO decoupler of ``settings`` for the context's arm."""
    signals = EndPointSignals(settings.source, context)
    return ExtendedStateObserver(
        signals, context.task_dim, context.dt, settings.bandwidth
    )
