"""Sinusoidal disturbance torque (the paper's experiment A)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._validation import finite, non_negative, positive
from .base import Disturbance


class SinusoidalDisturbance(Disturbance):
    r"""Torque :math:`\tau_d = A \sin(2\pi f t + \varphi)`.

    Experiment A: :math:`A = 20` N m, :math:`f = 1` Hz on the macro joint.

    Args:
        arm: the arm, or the torque vector size (see :class:`Disturbance`).
        joints: joints it acts on, names or indices.
        amplitude: A per joint [N m] (scalar broadcasts).
        frequency: f [Hz].
        phase: phase per joint [rad] (scalar broadcasts).
    """

    def __init__(
        self,
        arm,
        joints: Sequence[int | str] | None,
        amplitude,
        frequency: float,
        phase=0.0,
    ):
        super().__init__(arm, joints)
        self.amplitude = self._per_joint(amplitude, "amplitude")
        for a in self.amplitude:
            non_negative(a, "amplitude")
        self.frequency = positive(frequency, "frequency")
        self.bandwidth_hz = self.frequency
        self.phase = self._per_joint(phase, "phase")
        for p in self.phase:
            finite(p, "phase")
        self._omega = 2.0 * math.pi * self.frequency

    def signal(self, t: float) -> np.ndarray:
        """Torque on the selected joints at ``t`` [N m]."""
        return self.amplitude * np.sin(self._omega * t + self.phase)

    def signals(self, times: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`signal`, (len(times), len(joints)) [N m]."""
        times = np.asarray(times, dtype=float)[:, None]
        return self.amplitude * np.sin(self._omega * times + self.phase)
