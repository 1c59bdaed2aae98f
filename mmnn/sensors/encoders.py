"""Joint encoders: quantised positions, and the velocity the drives report."""

from __future__ import annotations

import math

import numpy as np

from .._validation import non_negative, positive


class JointEncoders:
    """Quantised joint positions; velocity exact or from the quantised positions.

    Args:
        resolution: position quantum [rad] (0: no quantisation).
        velocity_cutoff: if given, the velocity is the backward difference
            of the quantised positions through a first-order low-pass at this
            cut-off [Hz], as a drive computes it; if None, the true velocity
            is reported (the drives' own estimate, taken as exact).
        dt: control period [s] (needed with ``velocity_cutoff``).
    """

    def __init__(
        self,
        resolution: float = 0.0,
        velocity_cutoff: float | None = None,
        dt: float | None = None,
    ):
        self.resolution = non_negative(resolution, "encoder resolution")
        self.velocity_cutoff = (
            None
            if velocity_cutoff is None
            else positive(velocity_cutoff, "velocity_cutoff")
        )
        if self.velocity_cutoff is not None:
            self.dt = positive(dt, "dt")
            # exact discretisation of a first-order low-pass for a held input
            self._alpha = 1.0 - math.exp(
                -2.0 * math.pi * self.velocity_cutoff * self.dt
            )
        self.reset()

    def reset(self) -> None:
        """Forget the previous reading."""
        self._q_prev: np.ndarray | None = None
        self._v_filtered: np.ndarray | None = None

    def read(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position [rad] and velocity [rad/s] readings for the true (q, v)."""
        if self.resolution > 0.0:
            q_read = np.round(q / self.resolution) * self.resolution
        else:
            q_read = q
        if self.velocity_cutoff is None:
            return q_read, v
        if self._q_prev is None:
            self._q_prev = q_read
            self._v_filtered = np.array(v, dtype=float)
        raw = (q_read - self._q_prev) / self.dt
        self._v_filtered = self._v_filtered + self._alpha * (raw - self._v_filtered)
        self._q_prev = q_read
        return q_read, self._v_filtered
