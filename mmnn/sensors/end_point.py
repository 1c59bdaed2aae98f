"""The external end-point sensor: noisy, late, and slower than the loop.

A vision system or laser tracker samples the end-point every
``sample_period`` control steps, adds white Gaussian noise, and delivers the
sample ``latency`` control steps after it was taken; between deliveries the
last delivered sample is held.
"""

from __future__ import annotations

import numpy as np

from .._validation import non_negative
from .._validation import seed as valid_seed
from .sampling import SampledChannel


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
        self._channel = SampledChannel(sample_period, latency)
        self.latency = self._channel.latency
        self.sample_period = self._channel.period
        self.seed = valid_seed(seed, "seed")
        self.reset()

    @property
    def exact(self) -> bool:
        """Whether the readings are the true position, on time, every step."""
        return self.noise_std == 0.0 and self.latency == 0 and self.sample_period == 1

    def reset(self) -> None:
        """Restart the noise sequence and empty the delivery queue."""
        self.rng = np.random.default_rng(self.seed)
        self._channel.reset()

    def read(self, step: int, x: np.ndarray) -> np.ndarray:
        """Reading at control step ``step`` given the true position ``x`` [m]."""
        return self._channel.read(
            step,
            lambda: x + self.noise_std * self.rng.standard_normal(self.task_dim),
        )
