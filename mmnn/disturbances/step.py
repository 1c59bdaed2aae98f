"""Step disturbance torque."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._validation import finite
from .base import Disturbance


class StepDisturbance(Disturbance):
    """Torque that jumps from 0 to ``amplitude`` at ``t_start``.

    Args:
        arm: the arm, or the torque vector size (see :class:`Disturbance`).
        joints: joints it acts on, names or indices.
        amplitude: step height per joint [N m] (scalar broadcasts).
        t_start: time of the step [s].
    """

    def __init__(
        self,
        arm,
        joints: Sequence[int | str] | None,
        amplitude,
        t_start: float = 0.0,
    ):
        super().__init__(arm, joints)
        self.amplitude = self._per_joint(amplitude, "amplitude")
        self.t_start = finite(t_start, "t_start")
        self._zero = np.zeros(self.joints.size)

    def signal(self, t: float) -> np.ndarray:
        """Torque on the selected joints at ``t`` [N m]."""
        return self.amplitude if t >= self.t_start else self._zero

    def signals(self, times: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`signal`, (len(times), len(joints)) [N m]."""
        on = np.asarray(times, dtype=float)[:, None] >= self.t_start
        return on * self.amplitude
