"""The ideal sensor: reports the plant's state exactly, without delay."""

from __future__ import annotations

import numpy as np

from .measurement import Measurement


class IdealSensor:
    """Exact, instantaneous joint encoders and end-point sensor.

    Args:
        n_macro: number of macro joints (the first entries of the state).

    Attributes:
        exact: True: the readings are the true state (the simulator does
            not log them twice).
    """

    exact = True

    def __init__(self, n_macro: int):
        self.n_macro = int(n_macro)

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
