"""The external end-point sensor: noisy, late, and slower than the loop.

A vision system or laser tracker samples the end-point every
``sample_period`` control steps, adds white Gaussian noise, and delivers the
sample ``latency`` control steps after it was taken; between deliveries the
last delivered sample is held. All times are whole control steps.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .._validation import non_negative
from ..errors import InvalidParameter


class EndPointSensor:
    """Sampled, delayed, noisy position readings of the end-point.

    Args:
        task_dim: number of task axes m.
        noise_std: standard deviation of the noise per axis [m].
        latency: delivery delay [control steps] (>= 0).
        sample_period: steps between samples (1: every control step).
        seed: seed of the noise generator.

    Attributes:
        rng: the noise generator (``numpy.random.Generator``).
    """

    def __init__(
        self,
        task_dim: int,
        noise_std: float = 0.0,
        latency: int = 0,
        sample_period: int = 1,
        seed: int = 0,
    ):
        self.task_dim = int(task_dim)
        self.noise_std = non_negative(noise_std, "noise_std")
        if int(latency) != latency or latency < 0:
            raise InvalidParameter("latency", latency, "whole control steps >= 0")
        if int(sample_period) != sample_period or sample_period < 1:
            raise InvalidParameter("sample_period", sample_period, "whole steps >= 1")
        self.latency = int(latency)
        self.sample_period = int(sample_period)
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        """Restart the noise sequence and empty the delivery queue."""
        self.rng = np.random.default_rng(self.seed)
        self._queue: deque[tuple[int, np.ndarray]] = deque()
        self._held: np.ndarray | None = None

    def read(self, step: int, x: np.ndarray) -> np.ndarray:
        """Reading at control step ``step`` given the true position ``x`` [m].

        Before the first sample is delivered the sensor reports its first
        sample (as a real system would be initialised before the run).
        """
        if step % self.sample_period == 0:
            sample = x + self.noise_std * self.rng.standard_normal(self.task_dim)
            self._queue.append((step + self.latency, sample))
            if self._held is None:
                self._held = sample
        while self._queue and self._queue[0][0] <= step:
            self._held = self._queue.popleft()[1]
        return self._held
