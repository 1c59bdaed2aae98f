"""A complete sensor set: joint encoders, end-point sensor, velocity estimate."""

from __future__ import annotations

import numpy as np

from .._validation import positive
from .encoders import JointEncoders
from .end_point import EndPointSensor
from .measurement import Measurement
from .velocity import LowPassDifferentiator


class SensorSuite:
    """What a real macro-mini cell measures, composed from its parts.

    Joint readings come from the encoders (the macro's through its real-time
    interface, the mini's from its own drives) without delay; the end-point
    position from the external sensor (noisy, late, held between samples);
    the end-point velocity from ``velocity_estimator`` applied to that
    position, or exactly when no estimator is given and the sensor is ideal.

    Args:
        n_macro: number of macro joints.
        dt: control period [s].
        encoders: joint encoders (exact by default).
        end_point: end-point position sensor.
        velocity_estimator: causal velocity estimate from the position
            readings; None reports the true end-point velocity (only
            meaningful with an ideal end-point sensor).

    Attributes:
        exact: True only when every part is exact.
    """

    def __init__(
        self,
        n_macro: int,
        dt: float,
        end_point: EndPointSensor,
        encoders: JointEncoders | None = None,
        velocity_estimator: LowPassDifferentiator | None = None,
    ):
        self.n_macro = int(n_macro)
        self.dt = positive(dt, "dt")
        self.end_point = end_point
        self.encoders = encoders or JointEncoders()
        self.velocity_estimator = velocity_estimator
        self.exact = (
            end_point.noise_std == 0.0
            and end_point.latency == 0
            and end_point.sample_period == 1
            and self.encoders.resolution == 0.0
            and self.encoders.velocity_cutoff is None
            and velocity_estimator is None
        )

    def reset(self) -> None:
        """Reset every part (noise restarts from its seed)."""
        self.end_point.reset()
        self.encoders.reset()
        if self.velocity_estimator is not None:
            self.velocity_estimator.reset()

    def measure(
        self, t: float, q: np.ndarray, v: np.ndarray, x: np.ndarray, xd: np.ndarray
    ) -> Measurement:
        """Readings at time ``t`` [s] of the true state and end-point."""
        step = round(t / self.dt)
        q_read, v_read = self.encoders.read(q, v)
        x_read = self.end_point.read(step, x)
        if self.velocity_estimator is None:
            xd_read = xd
        else:
            xd_read = self.velocity_estimator.update(x_read)
        return Measurement.from_arrays(t, q_read, v_read, x_read, xd_read, self.n_macro)
