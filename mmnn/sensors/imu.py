r"""An accelerometer and gyroscope rigidly mounted at the mini's base.

It measures the macro's motion where it matters, at the flange:

- the accelerometer, the specific force in its own axes,
  :math:`f = R^T(\ddot p - g)` — at rest it reads :math:`-R^T g`, 9.81 m/s^2
  upwards, as a real one does;
- the gyroscope, the angular velocity in its own axes.

Each channel adds a constant bias (drawn once per run from a zero-mean
Gaussian), a bias random walk and white noise of the given density, passes
a 2nd-order Butterworth anti-alias filter, and is sampled at the IMU's rate
and delivered after its latency. The white noise is generated at the
control rate, so its per-sample standard deviation is
:math:`N\sqrt{f_s/2}` for a density N and the control rate :math:`f_s`;
the anti-alias filter then leaves about :math:`N\sqrt{1.11 f_c}`.

The physical signal sampled at step k is the base's motion at :math:`t_k`
under the torques held over the previous step (what the sensor sees just
before the new command); the arm is at rest before the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._validation import non_negative, positive
from .._validation import seed as valid_seed
from ..errors import InvalidParameter
from ..filters import StreamingSOS
from .sampling import SampledChannel

#: ``motion() -> (acceleration (3,) world [m/s^2], angular velocity (3,)
#: sensor axes [rad/s], rotation (3, 3) sensor to world)``.
BaseMotion = Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]

#: Standard gravity [m/s^2], for densities given in g.
STANDARD_GRAVITY = 9.80665


class ImuReading(NamedTuple):
    """One IMU reading, in the sensor's axes.

    Attributes:
        accel: specific force, (3,) [m/s^2].
        gyro: angular velocity, (3,) [rad/s].
    """

    accel: np.ndarray
    gyro: np.ndarray


class BaseImu:
    """A MEMS IMU at the mini's base (see the module docstring).

    Args:
        dt: control period [s].
        motion: the true base motion now (a privileged view of the plant:
            the sensor is part of the simulated world).
        gravity: world gravity, (3,) [m/s^2].
        accel_noise_density: [m/s^2/sqrt(Hz)].
        gyro_noise_density: [rad/s/sqrt(Hz)].
        accel_bias_std: standard deviation of the constant bias [m/s^2].
        accel_bias_walk: bias random walk [m/s^2/sqrt(s)].
        gyro_bias_std: [rad/s].
        gyro_bias_walk: [rad/s/sqrt(s)].
        bandwidth: anti-alias cut-off [Hz].
        period: control steps between samples.
        latency: delivery delay [control steps].
        seed: seed of the noise and bias draws.
    """

    def __init__(
        self,
        dt: float,
        motion: BaseMotion,
        gravity: np.ndarray,
        accel_noise_density: float,
        gyro_noise_density: float,
        accel_bias_std: float,
        accel_bias_walk: float,
        gyro_bias_std: float,
        gyro_bias_walk: float,
        bandwidth: float,
        period: int = 1,
        latency: int = 1,
        seed: int = 0,
    ):
        self.dt = positive(dt, "dt")
        self.motion = motion
        self.gravity = np.asarray(gravity, dtype=float)
        self.accel_noise_density = non_negative(
            accel_noise_density, "accel_noise_density"
        )
        self.gyro_noise_density = non_negative(gyro_noise_density, "gyro_noise_density")
        self.accel_bias_std = non_negative(accel_bias_std, "accel_bias_std")
        self.accel_bias_walk = non_negative(accel_bias_walk, "accel_bias_walk")
        self.gyro_bias_std = non_negative(gyro_bias_std, "gyro_bias_std")
        self.gyro_bias_walk = non_negative(gyro_bias_walk, "gyro_bias_walk")
        self.bandwidth = positive(bandwidth, "imu bandwidth")
        if self.bandwidth >= 0.5 / dt:
            raise InvalidParameter(
                "imu bandwidth", bandwidth, f"must be below Nyquist ({0.5 / dt:g} Hz)"
            )
        self.seed = valid_seed(seed, "seed")
        self._channel = SampledChannel(period, latency)
        self.period, self.latency = self._channel.period, self._channel.latency
        sos = scipy.signal.butter(2, self.bandwidth, fs=1.0 / dt, output="sos")
        self._filter = StreamingSOS(sos, 6)
        self._white = math.sqrt(0.5 / dt)  # per-sample std of a unit density
        self.reset()

    def reset(self) -> None:
        """Draw the constant biases, restart the noise, forget the filter."""
        self.rng = np.random.default_rng(self.seed)
        self._bias = np.concatenate(
            (
                self.accel_bias_std * self.rng.standard_normal(3),
                self.gyro_bias_std * self.rng.standard_normal(3),
            )
        )
        self._channel.reset()
        self._started = False

    def _sample(self) -> np.ndarray:
        acceleration, omega, rotation = self.motion()
        truth = np.concatenate((rotation.T @ (acceleration - self.gravity), omega))
        walk = np.repeat((self.accel_bias_walk, self.gyro_bias_walk), 3)
        self._bias = self._bias + walk * math.sqrt(self.dt) * self.rng.standard_normal(
            6
        )
        density = np.repeat((self.accel_noise_density, self.gyro_noise_density), 3)
        raw = truth + self._bias + density * self._white * self.rng.standard_normal(6)
        if not self._started:
            self._filter.reset(truth + self._bias)
            self._started = True
        return self._filter.step(raw)

    def read(self, step: int) -> ImuReading:
        """The reading delivered at control step ``step``."""
        # the anti-alias filter runs at the control rate; the IMU samples it
        filtered = self._sample()
        held = self._channel.read(step, lambda: filtered)
        return ImuReading(held[:3], held[3:])

    @property
    def age(self) -> float:
        r"""How late a reading is [s]: latency, half the hold, the filter.

        The 2nd-order Butterworth's low-frequency group delay is
        :math:`\sqrt{2}/\omega_a` with its pre-warped cut-off
        :math:`\omega_a = (2/dt)\tan(\pi f_c dt)`.
        """
        warped = 2.0 / self.dt * math.tan(math.pi * self.bandwidth * self.dt)
        return self._channel.age * self.dt + math.sqrt(2.0) / warped

    def describe(self) -> dict:
        """The IMU as used (for the results' sensor record)."""
        return {
            "accel_noise_density": self.accel_noise_density,
            "gyro_noise_density": self.gyro_noise_density,
            "accel_bias_std": self.accel_bias_std,
            "accel_bias_walk": self.accel_bias_walk,
            "gyro_bias_std": self.gyro_bias_std,
            "gyro_bias_walk": self.gyro_bias_walk,
            "bandwidth_hz": self.bandwidth,
            "rate_hz": 1.0 / (self.period * self.dt),
            "latency_s": self.latency * self.dt,
        }
