"""The external end-point sensor: noisy, late, and slower than the loop.

A vision system or laser tracker samples the end-point every
``sample_period`` control steps, adds white Gaussian noise, and delivers the
sample ``latency`` control steps after it was taken
(:class:`~.sampling.SampledChannel`). It measures positions only; an ideal
sensor (no noise, on time, every step) may report the true velocity too.
"""

from __future__ import annotations

import numpy as np

from .._validation import non_negative
from .._validation import seed as valid_seed
from ..signals import Channel
from ..stacking import Stacked
from ._kernels import end_point_step
from .sampling import SampledChannel

#: Noise samples drawn ahead per environment (numpy's generators give the
#: same numbers drawn in blocks as one sample at a time).
NOISE_BLOCK = 1024


class EndPointSensor(Stacked):
    """Sampled, delayed, noisy position readings of the end-point.

    Args:
        task_dim: number of task axes m.
        noise_std: standard deviation of the noise per axis [m].
        latency: delivery delay [control steps] (>= 0).
        sample_period: steps between samples (1: every control step).
        seed: seed of the noise generator.
        dt: control period [s] (for the samples' times).
        exact_velocity: also report the true velocity (an exact sensor only).

    Attributes:
        rng: each environment's noise generator.
    """

    shared = ("task_dim", "exact_velocity")
    env_fields = ("noise_std", "seed", "rng", "_noise")
    parts = ("channel",)

    def __init__(
        self,
        task_dim: int,
        noise_std: float = 0.0,
        latency: int = 0,
        sample_period: int = 1,
        seed: int = 0,
        dt: float = 1.0,
        exact_velocity: bool = False,
    ):
        self.task_dim = int(task_dim)
        std = non_negative(noise_std, "noise_std")
        self.noise_std = np.array([[std]])
        self.channel = SampledChannel(2 * self.task_dim, dt, sample_period, latency)
        self.seed = [valid_seed(seed, "seed")]
        self.exact_velocity = bool(exact_velocity)
        self.rng = [np.random.default_rng(self.seed[0])]
        self._noise = np.empty((1, NOISE_BLOCK, self.task_dim))
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        # environments without noise in a batch with noise add 0 x noise = 0
        self.noisy = bool(np.any(self.noise_std > 0.0))
        self._no_velocity = np.zeros((self.n_env, self.task_dim))

    @property
    def latency(self) -> int:
        """Delivery delay [control steps]."""
        return self.channel.latency

    @property
    def sample_period(self) -> int:
        """Control steps between samples."""
        return self.channel.period

    @property
    def exact(self) -> bool:
        """Whether the readings are the true position, on time, every step."""
        return not self.noisy and self.latency == 0 and self.sample_period == 1

    def reset(self) -> None:
        """Restart the noise sequences and forget the samples in flight."""
        self.rng = [np.random.default_rng(s) for s in self.seed]
        self._used = NOISE_BLOCK  # the first sample draws a block
        self.channel.reset()

    def _draw(self) -> np.ndarray:
        """Every environment's next noise sample, (N, m)."""
        if self._used == NOISE_BLOCK:
            for e, rng in enumerate(self.rng):
                self._noise[e] = rng.standard_normal((NOISE_BLOCK, self.task_dim))
            self._used = 0
        noise = self._noise[:, self._used]
        self._used += 1
        return noise

    def measure(self, step: int, x: np.ndarray, xd: np.ndarray, out: Channel) -> None:
        """Sample the true end-point (x (N, m) [m], xd [m/s]) at ``step``; deliver."""
        channel = self.channel
        noise = self._no_velocity  # zeros: no draw on a step without a sample
        if self.noisy and step % channel.period == 0:
            noise = self._draw()
        end_point_step(
            step,
            x,
            xd if self.exact_velocity else self._no_velocity,
            self.noisy,
            self.noise_std,
            noise,
            channel.ring,
            channel.period,
            channel.latency,
            channel.dt,
            channel.delivered,
            out.value,
            out.t,
            out.fresh,
        )

    def describe(self, e: int = 0) -> dict:
        """Environment ``e``'s sensor: noise, latency, rate (not the velocity)."""
        dt = self.channel.dt
        return {
            "noise_m": float(self.noise_std[e, 0]),
            "latency_s": self.latency * dt,
            "rate_hz": 1.0 / (self.sample_period * dt),
        }
