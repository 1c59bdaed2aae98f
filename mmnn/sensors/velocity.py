r"""Causal end-point velocity estimation from the position readings.

:class:`LowPassDifferentiator` is a second-order low-pass differentiator,

.. math::

    H(s) = \frac{\omega_c^2\, s}{s^2 + 2\zeta\omega_c s + \omega_c^2},

run as a state-variable filter on the (held, delayed) position readings and
discretised exactly for inputs held over each control step. Below the
cut-off it is a differentiator with a phase lag of

.. math::

    \varphi(\omega) = \operatorname{atan2}(2\zeta\omega_c\omega,\
        \omega_c^2 - \omega^2) + \omega\,dt/2,

the second term being the zero-order hold of the input; above it, it
attenuates the differentiated noise with :math:`\omega_c^2/\omega`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from .._validation import below_nyquist, positive


class LowPassDifferentiator:
    """Second-order low-pass differentiator, one per task axis.

    Args:
        task_dim: number of axes.
        cutoff: cut-off frequency f_c [Hz] (omega_c = 2 pi f_c).
        dt: control period [s].
        damping: damping ratio zeta (default 1/sqrt(2): Butterworth).
    """

    def __init__(
        self, task_dim: int, cutoff: float, dt: float, damping: float = 2**-0.5
    ):
        self.task_dim = int(task_dim)
        self.cutoff = positive(cutoff, "velocity cutoff")
        self.dt = positive(dt, "dt")
        below_nyquist(self.cutoff, self.dt, "velocity cutoff")
        self.damping = positive(damping, "velocity damping")
        w = 2.0 * math.pi * self.cutoff
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * self.damping * w]])
        b = np.array([0.0, w * w])
        phi = scipy.linalg.expm(a * self.dt)
        gamma = np.linalg.solve(a, (phi - np.eye(2)) @ b)
        self._phi = phi.ravel().tolist()
        self._gamma = gamma.tolist()
        self.reset()

    def phase_lag(self, frequency: float) -> float:
        """Design phase lag behind the true derivative at ``frequency`` [rad]."""
        w = 2.0 * math.pi * frequency
        wc = 2.0 * math.pi * self.cutoff
        return (
            math.atan2(2.0 * self.damping * wc * w, wc * wc - w * w) + w * self.dt / 2
        )

    def reset(self) -> None:
        """Forget the filter state (it restarts at the next reading, at rest)."""
        self._state: list[list[float]] | None = None

    def update(self, x: np.ndarray) -> np.ndarray:
        """Advance one step with the position reading ``x``; velocity estimate [m/s]."""
        p00, p01, p10, p11 = self._phi
        g0, g1 = self._gamma
        if self._state is None:
            self._state = [[xi, 0.0] for xi in x.tolist()]
        out = []
        for state, xi in zip(self._state, x.tolist(), strict=True):
            pos, vel = state
            state[0] = p00 * pos + p01 * vel + g0 * xi
            state[1] = p10 * pos + p11 * vel + g1 * xi
            out.append(vel)
        return np.array(out)
