"""The ideal sensor: reports the plant's state exactly, without delay."""

from __future__ import annotations

import numpy as np

from .measurement import Measurement


class IdealSensor:
    """Exact, instantaneous joint encoders and end-point sensor.

    Args:
        n_macro: number of macro joints (the first entries of the state).
        dt: control period [s] (for the record of the rates), if known.

    Attributes:
        exact: True: the readings are the true state (the simulator does
            not log them twice).
    """

    exact = True

    def __init__(self, n_macro: int, dt: float | None = None):
        self.n_macro = int(n_macro)
        self.dt = dt

    def measure(
        self, t: float, q: np.ndarray, v: np.ndarray, x: np.ndarray, xd: np.ndarray
    ) -> Measurement:
        """Readings at time ``t`` [s] of the true state (q, v) and end-point (x, xd).

        The simulator hands over fresh arrays every step, so they are passed
        on without copying.
        """
        return Measurement.from_arrays(t, q, v, x, xd, self.n_macro)

    def reset(self) -> None:
        """Forget any internal state (none for the ideal sensor)."""

    def describe(self) -> dict:
        """Exact joints and end-point, every step, no IMU."""
        rate = None if self.dt is None else 1.0 / self.dt
        exact = {
            "rate_hz": rate,
            "latency_s": 0.0,
            "counts_per_rev": 0,
            "velocity_source": "exact",
            "velocity_cutoff_hz": None,
        }
        return {
            "macro_joints": exact,
            "mini_joints": dict(exact),
            "end_point": {
                "noise_m": 0.0,
                "latency_s": 0.0,
                "rate_hz": rate,
                "velocity": "exact",
                "velocity_cutoff_hz": None,
            },
            "imu": None,
        }
