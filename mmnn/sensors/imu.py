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

import numpy as np

from .._validation import non_negative, positive
from .._validation import seed as valid_seed
from ..errors import InvalidParameter
from ..filters import StreamingSOS, butterworth_delay, butterworth_sections
from ..signals import Channel
from ..stacking import Stacked
from .sampling import SampledChannel

#: ``motion(frame) -> (acceleration (N, 3) world [m/s^2], angular velocity
#: (N, 3) sensor axes [rad/s], rotation (N, 3, 3) sensor to world)``, one
#: row per environment: the plant truth's ``base_motion``.
BaseMotion = Callable[[str], tuple[np.ndarray, np.ndarray, np.ndarray]]

#: Standard gravity [m/s^2], for densities given in g.
STANDARD_GRAVITY = 9.80665


class BaseImu(Stacked):
    """A MEMS IMU at the mini's base (see the module docstring).

    Args:
        dt: control period [s].
        frame: the frame it is mounted on (the mini's base).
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

    shared = ("dt", "frame")
    env_fields = ("_settings", "seed", "rng", "_bias", "_walk", "_density")
    parts = ("channel", "_filter")

    def __init__(
        self,
        dt: float,
        frame: str,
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
        self.frame = str(frame)
        self.gravity = np.asarray(gravity, dtype=float)
        settings = {
            "accel_noise_density": non_negative(
                accel_noise_density, "accel_noise_density"
            ),
            "gyro_noise_density": non_negative(
                gyro_noise_density, "gyro_noise_density"
            ),
            "accel_bias_std": non_negative(accel_bias_std, "accel_bias_std"),
            "accel_bias_walk": non_negative(accel_bias_walk, "accel_bias_walk"),
            "gyro_bias_std": non_negative(gyro_bias_std, "gyro_bias_std"),
            "gyro_bias_walk": non_negative(gyro_bias_walk, "gyro_bias_walk"),
            "bandwidth_hz": positive(bandwidth, "imu bandwidth"),
        }
        if settings["bandwidth_hz"] >= 0.5 / dt:
            raise InvalidParameter(
                "imu bandwidth", bandwidth, f"must be below Nyquist ({0.5 / dt:g} Hz)"
            )
        self._settings = [settings]
        self.seed = [valid_seed(seed, "seed")]
        self.channel = SampledChannel(6, dt, period, latency)
        self._walk = np.repeat(
            (settings["accel_bias_walk"], settings["gyro_bias_walk"]), 3
        )[None]
        self._density = np.repeat(
            (settings["accel_noise_density"], settings["gyro_noise_density"]), 3
        )[None]
        self._filter = StreamingSOS(
            butterworth_sections(settings["bandwidth_hz"], dt), 6
        )
        self._white = math.sqrt(0.5 / dt)  # per-sample std of a unit density
        self.rng = [np.random.default_rng(self.seed[0])]
        self._bias = np.zeros((1, 6))
        self.n_env = 1
        self._allocate()
        self.reset()

    @property
    def period(self) -> int:
        """Control steps between samples."""
        return self.channel.period

    @property
    def latency(self) -> int:
        """Delivery delay [control steps]."""
        return self.channel.latency

    def reset(self) -> None:
        """Draw the constant biases, restart the noise, forget the filter."""
        self.rng = [np.random.default_rng(s) for s in self.seed]
        for e, (rng, settings) in enumerate(zip(self.rng, self._settings, strict=True)):
            self._bias[e] = np.concatenate(
                (
                    settings["accel_bias_std"] * rng.standard_normal(3),
                    settings["gyro_bias_std"] * rng.standard_normal(3),
                )
            )
        self.channel.reset()
        self._started = False

    def _sample(self, motion: BaseMotion) -> np.ndarray:
        """The anti-alias filter's output this step, (N, 6)."""
        acceleration, omega, rotation = motion(self.frame)
        truth = np.empty((self.n_env, 6))
        for e in range(self.n_env):
            truth[e, :3] = rotation[e].T @ (acceleration[e] - self.gravity)
        truth[:, 3:] = omega
        step = np.stack([rng.standard_normal(6) for rng in self.rng])
        self._bias = self._bias + self._walk * math.sqrt(self.dt) * step
        white = np.stack([rng.standard_normal(6) for rng in self.rng])
        raw = truth + self._bias + self._density * self._white * white
        if not self._started:
            self._filter.reset(truth + self._bias)
            self._started = True
        return self._filter.step(raw)

    def measure(self, step: int, out: Channel, motion: BaseMotion) -> None:
        """Sample at control step ``step``; deliver into ``out`` (accel, gyro).

        ``motion`` is the true motion of the frames (the plant truth's
        ``base_motion``: the sensor is part of the simulated world).
        """
        # the anti-alias filter runs at the control rate; the IMU samples it
        filtered = self._sample(motion)
        slot = self.channel.sampling(step)
        if slot is not None:
            slot[:] = filtered
        self.channel.deliver(step, out)

    @property
    def age(self) -> float:
        r"""How late a reading is [s]: latency, half the hold, the filter.

        The anti-alias filter's delay is its low-frequency group delay
        (:func:`mmnn.filters.butterworth_delay`).
        """
        bandwidth = self._settings[0]["bandwidth_hz"]
        return self.channel.age * self.dt + butterworth_delay(bandwidth, self.dt)

    def describe(self, e: int = 0) -> dict:
        """Environment ``e``'s IMU as used (for the results' sensor record)."""
        return {
            **self._settings[e],
            "rate_hz": 1.0 / (self.period * self.dt),
            "latency_s": self.latency * self.dt,
        }
