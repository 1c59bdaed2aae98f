"""Sample and delay: how a reading reaches the controller.

Every data path in a cell is sampled at its own rate and delivered some
time later. Times are whole control steps; rates and latencies given in
hertz and seconds are converted by :func:`period_steps` and
:func:`latency_steps`, which refuse what the control loop cannot represent.
:class:`SampledChannel` is the one delivery rule of every path.
"""

from __future__ import annotations

import numpy as np

from .._validation import non_negative, positive
from ..errors import InvalidParameter
from ..signals import Channel
from ..stacking import Stacked
from ._kernels import deliver_due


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


class SampledChannel(Stacked):
    """A vector signal sampled every ``period`` steps, delivered ``latency`` later.

    The delivery rule of every data path: the sample taken at step ``s``
    (a multiple of ``period``) arrives at step ``s + latency``. The first
    sample of a run arrives at once, stamped ``latency`` steps before the
    start: the path was running before the run, the arm at its initial
    state. Between arrivals nothing new is delivered (the receiver holds
    what it has).

    Args:
        width: entries of one sample.
        dt: control period [s] (for the samples' times).
        period: control steps between samples (1: every step).
        latency: delivery delay [control steps].
        n_env: number of environments.

    Attributes:
        ring: the samples in flight, (N, depth, width): the sample taken at
            step s in slot ``(s // period) % depth``.
        delivered: (1,) the step of the newest delivered sample (-1: none).
    """

    shared = ("width", "period", "latency", "dt")
    env_fields = ("ring",)

    def __init__(
        self, width: int, dt: float, period: int = 1, latency: int = 0, n_env: int = 1
    ):
        if int(period) != period or period < 1:
            raise InvalidParameter("period", period, "whole control steps >= 1")
        if int(latency) != latency or latency < 0:
            raise InvalidParameter("latency", latency, "whole control steps >= 0")
        self.width = int(width)
        self.dt = float(dt)
        self.period = int(period)
        self.latency = int(latency)
        self.depth = self.latency // self.period + 2  # samples in flight, at most
        self.n_env = int(n_env)
        self.ring = np.zeros((self.n_env, self.depth, self.width))
        self.reset()

    def reset(self) -> None:
        """Forget every sample in flight."""
        # the step of the newest delivered sample (-1: none), shared by the
        # environments (they sample alike)
        self.delivered = np.full(1, -1, dtype=np.int64)

    @property
    def age(self) -> float:
        """Mean age of the newest delivered sample [control steps].

        The latency, plus half the hold between arrivals.
        """
        return self.latency + 0.5 * (self.period - 1)

    def sampling(self, step: int) -> np.ndarray | None:
        """Where this step's sample goes, (N, width), or None if the path takes none."""
        if step % self.period:
            return None
        return self.ring[:, (step // self.period) % self.depth]

    def deliver(self, step: int, channel: Channel) -> bool:
        """Put the sample arriving at ``step`` into ``channel``; whether one arrived.

        ``channel.value``, ``t`` and ``fresh`` are written for every
        environment; where nothing arrives, the channel is left as it was
        (its ``fresh`` flags are cleared by whoever reads it). The rule is
        :func:`~._kernels.deliver_due`'s, which the paths' compiled steps
        call too.
        """
        return deliver_due(
            self.ring,
            self.period,
            self.latency,
            self.dt,
            self.delivered,
            step,
            channel.value,
            channel.t,
            channel.fresh,
        )
