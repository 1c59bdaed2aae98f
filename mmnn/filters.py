"""Discrete filters run sample by sample inside the control loop.

Design is scipy's (:func:`scipy.signal.butter`, :func:`scipy.signal.bilinear`,
:func:`scipy.signal.tf2sos`), and so is filtering a whole signal at once
(:func:`scipy.signal.sosfilt`). What scipy has no form for is one sample of a
vector of channels at a time, with no Python loop per channel: that is what
:class:`StreamingFilter` (order <= 2) and :class:`StreamingSOS` (any order,
second-order sections) do, with one compiled kernel per step.
"""

from __future__ import annotations

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from ._jit import kernel
from .errors import InvalidParameter


class StreamingFilter:
    """A discrete filter of order <= 2 run sample by sample on vectors.

    Direct form II transposed, one state pair per channel.

    Args:
        b: numerator in powers of z^-1 (length <= 3).
        a: denominator, ``a[0] = 1`` (length <= 3).
        channels: number of parallel channels.
    """

    def __init__(self, b, a, channels: int):
        b = np.zeros(3) + np.pad(np.asarray(b, float), (0, 3 - len(b)))
        a = np.zeros(3) + np.pad(np.asarray(a, float), (0, 3 - len(a)))
        if not np.isclose(a[0], 1.0):
            raise InvalidParameter("a[0]", a[0], "must be 1")
        self._coefficients = np.array([b[0], b[1], b[2], a[1], a[2]])
        self.channels = int(channels)
        self.reset()

    def reset(self) -> None:
        """Zero the state."""
        self._s1 = np.zeros(self.channels)
        self._s2 = np.zeros(self.channels)

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample per channel; returns a new (channels,) array."""
        y = np.empty(self.channels)
        _biquad_step(self._coefficients, self._s1, self._s2, x, y)
        return y


class StreamingSOS:
    """A discrete filter of any order, as second-order sections, run sample by sample.

    The sections are those of :func:`scipy.signal.tf2sos` (or any
    ``(n_sections, 6)`` array in :func:`scipy.signal.sosfilt`'s layout);
    each section is a direct-form-II-transposed biquad per channel.

    Args:
        sos: ``(n_sections, 6)`` rows ``[b0, b1, b2, 1, a1, a2]``.
        channels: number of parallel channels.
    """

    def __init__(self, sos, channels: int):
        sos = np.atleast_2d(np.asarray(sos, dtype=float))
        if sos.ndim != 2 or sos.shape[1] != 6 or not np.allclose(sos[:, 3], 1.0):
            raise InvalidParameter(
                "sos", sos.shape, "needs rows [b0, b1, b2, 1, a1, a2]"
            )
        self.sos = sos
        self._coefficients = np.ascontiguousarray(sos[:, [0, 1, 2, 4, 5]])
        self.channels = int(channels)
        self._states = np.zeros((sos.shape[0], 2, self.channels))

    @classmethod
    def from_transfer(cls, b, a, channels: int) -> StreamingSOS:
        """From a transfer function in powers of z^-1 (``a[0] = 1``)."""
        return cls(scipy.signal.tf2sos(b, a), channels)

    def reset(self, x0=None) -> None:
        """Zero the state, or set it to the steady state of a constant input ``x0``."""
        if x0 is None:
            self._states[:] = 0.0
            return
        x0 = np.broadcast_to(np.asarray(x0, dtype=float), (self.channels,))
        zi = scipy.signal.sosfilt_zi(self.sos)  # (n_sections, 2), for a unit step
        # sosfilt_zi's states are those of a unit input through the cascade
        self._states[:] = zi[:, :, None] * x0[None, None, :]

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample per channel; returns a new (channels,) array."""
        y = np.empty(self.channels)
        _sos_step(self._coefficients, self._states, x, y)
        return y


@kernel
def _sos_step(coefficients, states, x, y):  # pragma: no cover - compiled
    """One sample through a cascade of biquads, per channel, in place.

    ``coefficients`` (n, 5) rows (b0, b1, b2, a1, a2); ``states`` (n, 2, c).
    """
    for i in range(x.size):
        y[i] = x[i]
    for k in range(coefficients.shape[0]):
        _biquad_step(coefficients[k], states[k, 0], states[k, 1], y, y)


@kernel
def _biquad_step(coefficients, s1, s2, x, y):  # pragma: no cover - compiled
    """One sample of a direct-form-II-transposed biquad per channel, in place.

    ``coefficients`` = (b0, b1, b2, a1, a2); the states s1, s2 are updated.
    """
    b0, b1, b2, a1, a2 = (
        coefficients[0],
        coefficients[1],
        coefficients[2],
        coefficients[3],
        coefficients[4],
    )
    for i in range(x.size):
        out = b0 * x[i] + s1[i]
        s1[i] = b1 * x[i] - a1 * out + s2[i]
        s2[i] = b2 * x[i] - a2 * out
        y[i] = out


@kernel
def batch_sos_step(coefficients, states, x, y):  # pragma: no cover - compiled
    """:func:`_sos_step` for each environment of a batch, in place.

    ``coefficients`` (N, n, 5), ``states`` (N, n, 2, c), ``x`` and ``y``
    (N, c): environment e runs exactly the single filter's step.
    """
    for e in range(x.shape[0]):
        _sos_step(coefficients[e], states[e], x[e], y[e])


@kernel
def batch_biquad_step(coefficients, s1, s2, x, y):  # pragma: no cover - compiled
    """:func:`_biquad_step` for each environment of a batch, in place.

    ``coefficients`` (N, 5), ``s1``, ``s2``, ``x`` and ``y`` (N, c).
    """
    for e in range(x.shape[0]):
        _biquad_step(coefficients[e], s1[e], s2[e], x[e], y[e])
