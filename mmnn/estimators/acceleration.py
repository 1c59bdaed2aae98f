r"""The macro's motion now, from readings that are old.

The velocity readings arrive late (the data path's latency and hold, the
velocity filter's delay), and the coupling they predict acts over the
coming control step. :class:`AccelerationPredictor` fits a polynomial of
low order to the last N readings (least squares, equally spaced) and
returns its derivative at the time the command will act:

.. math::

    \hat v(\tau) = \sum_{j \le p} c_j \tau^j \ \text{fitted to}\
    (\tau_i, v_{k-i}),\ \tau_i = -i\,dt,\qquad
    \hat a = \hat v'(\tau^*),\quad \tau^* = \text{lead},

with the lead the readings' age plus half a step. The fit is linear in the
readings, so :math:`\hat a = \sum_i g_i v_{k-i}` with fixed weights g (a
finite-impulse-response differentiator and predictor, a Savitzky-Golay
filter evaluated ahead of its window). A longer window averages the
readings' noise (quantisation, differencing) at the price of bias on fast
motion; the order sets how much curvature it follows. With
``derivative = 0`` the same fit predicts the signal itself (an IMU's
acceleration, late by its latency and anti-alias filter).
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import non_negative, positive
from ..errors import InvalidParameter


def predictor_weights(
    window: int, order: int, lead: float, dt: float, derivative: int = 1
) -> np.ndarray:
    """Weights g of the value or derivative at ``lead`` of the LS polynomial fit.

    Args:
        window: number of readings N (newest first), > order.
        order: polynomial order p >= 1.
        lead: where it is evaluated, ahead of the newest reading [s].
        dt: reading interval [s].
        derivative: 1 for the derivative, 0 for the value.

    Returns:
        (N,) weights, newest reading first ([1/s] for the derivative).
    """
    if int(order) != order or order < 1:
        raise InvalidParameter("order", order, "must be an integer >= 1")
    if int(window) != window or window <= order:
        raise InvalidParameter(
            "window", window, f"must be an integer > order ({order})"
        )
    tau = -np.arange(window) * dt  # the readings' times, newest at 0
    vander = np.vander(tau, order + 1, increasing=True)  # (N, p+1)
    fit = np.linalg.pinv(vander)  # coefficients c = fit @ v
    powers = np.arange(order + 1)
    if derivative == 1:
        basis = np.where(powers > 0, powers * lead ** np.maximum(powers - 1, 0), 0.0)
    elif derivative == 0:
        basis = lead**powers
    else:
        raise InvalidParameter("derivative", derivative, "must be 0 or 1")
    return basis @ fit


class AccelerationPredictor:
    """A signal's derivative (or value) at the coming step, from a window of samples.

    The readings come through a data path that samples every ``period``
    control steps and delivers ``latency`` steps later, holding the last
    sample in between (:class:`~mmnn.sensors.sampling.SampledChannel`). The
    fit is over the last ``window`` distinct samples, ``period * dt`` apart,
    and is evaluated ahead of the newest by its age at this step: a held
    reading gets one step older at every step of the hold. (A fit over every
    control step of a held staircase would see two or three distinct values
    and extrapolate the steps.)

    Args:
        size: number of channels.
        dt: control period [s].
        lead: how far ahead of the newest reading the estimate is wanted,
            averaged over a hold [s] (the readings' mean age plus half a
            step).
        window: samples in the fit.
        order: polynomial order.
        derivative: 1 (an acceleration from velocities) or 0 (a value).
        period: control steps between samples of the data path.
        latency: the data path's delivery delay [control steps]; with
            ``period`` it says at which steps a new sample arrives.
    """

    def __init__(
        self,
        size: int,
        dt: float,
        lead: float,
        window: int = 16,
        order: int = 2,
        derivative: int = 1,
        period: int = 1,
        latency: int = 0,
    ):
        self.size = int(size)
        self.dt = positive(dt, "dt")
        self.lead = non_negative(lead, "lead")
        self.window, self.order = int(window), int(order)
        if int(period) != period or period < 1:
            raise InvalidParameter("period", period, "whole control steps >= 1")
        if int(latency) != latency or latency < 0:
            raise InvalidParameter("latency", latency, "whole control steps >= 0")
        self.period, self.latency = int(period), int(latency)
        # the newest sample is j steps old (j = 0 .. period - 1) within a hold
        first = self.lead - 0.5 * (self.period - 1) * self.dt
        self._weights = np.array(
            [
                predictor_weights(
                    self.window,
                    self.order,
                    max(first + j * self.dt, 0.0),
                    self.period * self.dt,
                    derivative,
                )
                for j in range(self.period)
            ]
        )
        self.reset()

    @property
    def noise_gain(self) -> float:
        r"""RMS of the estimate per unit RMS of white sample noise, :math:`\|g\|`.

        Averaged over the steps of a hold.
        """
        return float(math.sqrt(np.mean(np.sum(self._weights**2, axis=1))))

    def reset(self) -> None:
        """Forget the samples (the window refills from the next reading)."""
        self._history: np.ndarray | None = None
        self._step = 0
        self._since = 0

    def update(self, v: np.ndarray) -> np.ndarray:
        """Take this step's reading; the predicted derivative (or value).

        Returns:
            (size,) [rad/s^2 for velocity readings].
        """
        k = self._step
        self._step = k + 1
        if self._history is None:  # at rest before the first reading
            self._history = np.repeat(np.asarray(v, float)[None, :], self.window, 0)
            self._since = 0
        elif k >= self.period + self.latency and (k - self.latency) % self.period == 0:
            self._history[1:] = self._history[:-1]  # in place, newest first
            self._history[0] = v
            self._since = 0
        else:
            self._since = min(self._since + 1, self.period - 1)
        return self._weights[self._since] @ self._history
