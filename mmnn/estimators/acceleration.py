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

from .._jit import kernel
from .._validation import non_negative, positive
from ..errors import ConfigurationError, InvalidParameter
from ..signals import PATH_INDEX, Measurement
from ..stacking import Stacked


def predictor_weights(
    window: int, order: int, lead: float, dt: float, derivative: int = 1
) -> np.ndarray:
    """Weights g of the value or derivative at ``lead`` of the LS polynomial fit.

    Args:
        window: number of readings N (newest first), > order.
        order: polynomial order p >= 1.
        lead: where it is evaluated, ahead of the newest reading [s].
        dt: reading interval [s].
        derivative: 0 for the value, 1 for the derivative, 2 for the second
            derivative.

    Returns:
        (N,) weights, newest reading first ([1/s] for the derivative,
        [1/s^2] for the second).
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
    elif derivative == 2:
        basis = np.where(
            powers > 1,
            powers * (powers - 1) * lead ** np.maximum(powers - 2, 0),
            0.0,
        )
    else:
        raise InvalidParameter("derivative", derivative, "must be 0, 1 or 2")
    return basis @ fit


class AccelerationPredictor(Stacked):
    """A signal's derivative (or value) at the coming step, from a window of samples.

    The samples come through a data path that samples every ``period``
    control steps and delivers them some time later; the controller holds
    the last one in between. The fit is over the last ``window`` distinct
    samples, ``period * dt`` apart, and is evaluated ahead of the newest by
    its age at this tick plus ``delay`` (how much further the signal lags
    its sample: a velocity filter's group delay) plus half a step (the
    command it shapes acts over the coming step). The age is the path's
    delivery latency, measured from the samples' time stamps, and the steps
    since the last delivery: a held sample gets one step older at every
    step of the hold. (A fit over every control step of a held staircase
    would see two or three distinct values and extrapolate the steps.)

    Args:
        size: number of channels.
        dt: control period [s].
        delay: the signal's lag beyond its sample's age [s].
        window: samples in the fit.
        order: polynomial order.
        derivative: 1 (an acceleration from velocities), 2 (its rate: the
            jerk) or 0 (a value).
        period: control steps between the path's samples.
        path: the data path the samples come through (one of
            :data:`mmnn.signals.PATHS`).
        smooth_window: samples in the fit of the smoother estimate an
            environment can be switched to (:meth:`smooth`); None for none.
    """

    shared = (
        "size",
        "dt",
        "window",
        "order",
        "derivative",
        "period",
        "path",
        "smooth_window",
    )
    env_fields = ("delay", "_history", "_smooth")

    def __init__(
        self,
        size: int,
        dt: float,
        delay: float = 0.0,
        window: int = 16,
        order: int = 2,
        derivative: int = 1,
        period: int = 1,
        path: str = "macro_joints",
        smooth_window: int | None = None,
    ):
        self.size = int(size)
        self.dt = positive(dt, "dt")
        self.delay = np.array([non_negative(delay, "delay")])
        self.window, self.order = int(window), int(order)
        self.derivative = int(derivative)
        if int(period) != period or period < 1:
            raise InvalidParameter("period", period, "whole control steps >= 1")
        self.period = int(period)
        self.path = path
        predictor_weights(self.window, self.order, 0.0, self.dt, self.derivative)
        self.smooth_window = None if smooth_window is None else int(smooth_window)
        if self.smooth_window is not None:
            predictor_weights(self.smooth_window, self.order, 0.0, dt, derivative)
        #: samples kept: the longer of the two fits
        self.depth = max(self.window, self.smooth_window or 0)
        self._smooth = np.zeros(1, dtype=bool)
        self._path = PATH_INDEX[path]
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        self._out = np.empty((self.n_env, self.size))
        self._tables: dict[int, np.ndarray] = {}
        self._windows()

    def _windows(self) -> None:
        """Each environment's fit length, as the tick's kernel reads it."""
        if self.smooth_window is None:
            self._used = np.full(self.n_env, self.window, dtype=np.int64)
        else:
            self._used = np.where(self._smooth, self.smooth_window, self.window)

    def lead(self, latency: int) -> np.ndarray:
        """How far ahead of the newest sample the estimate is wanted [s], (N,).

        Averaged over a hold, for a path of ``latency`` control steps: the
        sample's mean age, the signal's delay and half a step.
        """
        age = (latency + 0.5 * (self.period - 1)) * self.dt
        return (age + self.delay) + 0.5 * self.dt

    def weights(self, latency: int) -> np.ndarray:
        """The fit's weights for each step of a hold, (N, period, depth).

        Row j is for a newest sample j steps old beyond the latency; an
        environment on the shorter fit has zeros beyond its window.
        """
        return self._table(latency)[:, :, 0].transpose(1, 0, 2)

    def _table(self, latency: int) -> np.ndarray:
        """:meth:`weights` as the tick reads it: (period, N, 1, depth)."""
        table = self._tables.get(latency)
        if table is None:
            table = np.zeros((self.period, self.n_env, 1, self.depth))
            firsts = self.lead(latency) - 0.5 * (self.period - 1) * self.dt
            for e, first in enumerate(firsts):
                window = self.smooth_window if self._smooth[e] else self.window
                for j in range(self.period):
                    table[j, e, 0, :window] = predictor_weights(
                        window,
                        self.order,
                        max(first + j * self.dt, 0.0),
                        self.period * self.dt,
                        self.derivative,
                    )
            self._tables[latency] = table
        return table

    def smooth(self, rows: np.ndarray) -> None:
        """Switch environments ``rows`` to the smoother fit (``smooth_window``).

        Its samples are already kept: the estimate changes from the next tick.

        Raises:
            ConfigurationError: the predictor has no smoother fit.
        """
        if self.smooth_window is None:
            raise ConfigurationError("this predictor has no smoother fit to switch to")
        self._smooth[rows] = True
        self._windows()
        self._tables.clear()

    def noise_gain(self, latency: int = 0) -> float:
        r"""RMS of the estimate per unit RMS of white sample noise, :math:`\|g\|`.

        Averaged over the steps of a hold (first environment).
        """
        weights = self.weights(latency)[0]
        return float(math.sqrt(np.mean(np.sum(weights**2, axis=1))))

    def reset(self) -> None:
        """Forget the samples (the window refills from the next reading), usual fit."""
        self._history = None
        self._since = 0
        if self._smooth.any():
            self._smooth[:] = False
            self._windows()
            self._tables.clear()

    def update(self, v: np.ndarray, measurement: Measurement) -> np.ndarray:
        """Take this tick's held samples (N, size); the predicted derivative (or value).

        The measurement says whether a new sample arrived on the path and
        how late its samples arrive.

        Returns:
            (N, size) [rad/s^2 for velocity readings]; a buffer of the
            predictor's, refreshed every tick.
        """
        return fit_ahead(*self.arguments(v, measurement))

    def arguments(self, v: np.ndarray, measurement: Measurement) -> tuple:
        """:func:`fit_ahead`'s arguments for this tick: :meth:`update` without the call.

        For a kernel that runs the fit inside its own (``fit_ahead(*arguments)``
        returns the estimate).
        """
        fresh = bool(measurement.fresh[0, self._path])
        if self._history is None:  # at rest before the first reading
            self._history = np.repeat(np.asarray(v, float)[:, None, :], self.depth, 1)
            self._since, fresh = 0, False
        elif fresh:
            self._since = 0
        else:
            self._since = min(self._since + 1, self.period - 1)
        # the path's delivery latency (Measurement.latency_steps, inlined)
        latency = int(measurement.latency[0, self._path])
        table = self._tables.get(latency)
        if table is None:
            table = self._table(latency)
        return self._history, v, fresh, table[self._since], self._used, self._out


@kernel
def fit_ahead(history, v, fresh, weights, used, out):  # pragma: no cover - compiled
    r"""A new sample first (when ``fresh``), then the fit's estimate, in place.

    :math:`\hat a = \sum_i g_i v_{k-i}` per environment and channel, summed
    newest first over the environment's own fit (``used`` samples): the
    same sum, in the same order, on every processor.

    Args:
        history: (N, depth, size) samples, newest first.
        v: (N, size) this tick's held samples.
        fresh: whether ``v`` is a new sample (pushed first).
        weights: (N, 1, depth) the fit's weights g for this step of the hold.
        used: (N,) samples in each environment's fit.
        out: (N, size) the estimates, written and returned.
    """
    if fresh:
        push_newest(history, v)
    for e in range(history.shape[0]):
        for j in range(history.shape[2]):
            total = 0.0
            for i in range(used[e]):
                total += weights[e, 0, i] * history[e, i, j]
            out[e, j] = total
    return out


@kernel
def push_newest(history, v):  # pragma: no cover - compiled
    """Shift each window one sample older and put ``v`` first, in place.

    Args:
        history: (N, window, size) samples, newest first.
        v: (N, size) the new samples.
    """
    for e in range(history.shape[0]):
        for i in range(history.shape[1] - 1, 0, -1):
            for j in range(history.shape[2]):
                history[e, i, j] = history[e, i - 1, j]
        for j in range(history.shape[2]):
            history[e, 0, j] = v[e, j]
