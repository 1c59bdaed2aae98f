"""Sample, delay and hold: how a reading reaches the controller.

Every data path in a cell is sampled at its own rate, delivered some time
later, and held until the next delivery. Times are whole control steps;
rates and latencies given in hertz and seconds are converted by
:func:`period_steps` and :func:`latency_steps`, which refuse what the
control loop cannot represent.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .._validation import non_negative, positive
from ..errors import InvalidParameter


def period_steps(rate_hz: float | None, dt: float, name: str) -> int:
    """Control steps between samples of a path sampled at ``rate_hz``.

    Args:
        rate_hz: sample rate [Hz]; None for the control rate.
        dt: control period [s].
        name: the setting, for messages.

    Raises:
        InvalidParameter: not positive, above the control rate, or not the
            control rate divided by a whole number.
    """
    if rate_hz is None:
        return 1
    rate = positive(rate_hz, name)
    control = 1.0 / dt
    ratio = control / rate
    period = round(ratio)
    if period < 1 or abs(ratio - period) > 1e-6 * ratio:
        raise InvalidParameter(
            name,
            rate_hz,
            f"must be the control rate {control:g} Hz divided by a whole number",
        )
    return period


def latency_steps(latency_s: float, dt: float, name: str) -> int:
    """Control steps of a latency given in seconds.

    Raises:
        InvalidParameter: negative, or not a whole multiple of dt.
    """
    latency = non_negative(latency_s, name)
    steps = round(latency / dt)
    if abs(steps * dt - latency) > 1e-9 * max(dt, latency):
        raise InvalidParameter(
            name, latency_s, f"must be a whole multiple of the control step {dt:g} s"
        )
    return steps


class SampledChannel:
    """A vector signal sampled every ``period`` steps, delivered ``latency`` later.

    Between deliveries the last delivered sample is held. Before the first
    delivery the first sample is reported (as a running system would be
    initialised before the run).

    Args:
        period: control steps between samples (1: every step).
        latency: delivery delay [control steps].
    """

    def __init__(self, period: int = 1, latency: int = 0):
        if int(period) != period or period < 1:
            raise InvalidParameter("period", period, "whole control steps >= 1")
        if int(latency) != latency or latency < 0:
            raise InvalidParameter("latency", latency, "whole control steps >= 0")
        self.period = int(period)
        self.latency = int(latency)
        self.reset()

    def reset(self) -> None:
        """Empty the delivery queue."""
        self._queue: deque[tuple[int, int, np.ndarray]] = deque()
        self._held: np.ndarray | None = None
        self._held_step = -1
        self.fresh = False

    def read(self, step: int, sample) -> np.ndarray:
        """The delivered value at ``step``; ``sample()`` is called when one is taken.

        After the call, :attr:`fresh` is True when this step delivered a
        sample taken later than the one held before.
        """
        if step % self.period == 0:
            value = sample()
            self._queue.append((step + self.latency, step, value))
            if self._held is None:
                self._held, self._held_step = value, step
                self.fresh = True
                return value
        self.fresh = False
        while self._queue and self._queue[0][0] <= step:
            _, taken, value = self._queue.popleft()
            if taken > self._held_step:
                self._held, self._held_step = value, taken
                self.fresh = True
        return self._held

    @property
    def age(self) -> float:
        """Mean age of the held value [control steps]: latency plus half a hold."""
        return self.latency + 0.5 * (self.period - 1)
