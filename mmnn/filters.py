"""Discrete filters run sample by sample inside the control loop.

Design is scipy's (:func:`scipy.signal.butter`, :func:`scipy.signal.bilinear`,
:func:`scipy.signal.tf2sos`), and so is filtering a whole signal at once
(:func:`scipy.signal.sosfilt`). What scipy has no form for is one sample of a
vector of channels at a time, for every environment stepped together, with
no Python loop per channel: that is what :class:`StreamingFilter` (order
<= 2) and :class:`StreamingSOS` (any order, second-order sections) do, with
one compiled kernel per step.
"""

from __future__ import annotations

import math

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from ._jit import kernel
from .errors import InvalidParameter
from .stacking import Stacked


def butterworth_sections(cutoff: float, dt: float) -> np.ndarray:
    """A 2nd-order Butterworth low-pass at the control rate, as (1, 6) sections.

    The velocity filters of the joint paths (the reporting controller's and
    the receiver's estimate) and the IMU's anti-alias filter.

    Args:
        cutoff: cut-off [Hz], below the Nyquist frequency.
        dt: control period [s].
    """
    return scipy.signal.butter(2, cutoff, fs=1.0 / dt, output="sos")


def butterworth_delay(cutoff: float, dt: float) -> float:
    r"""Low-frequency group delay of :func:`butterworth_sections` [s].

    :math:`\sqrt{2}/\omega_a`, with the analog prototype's pre-warped
    cut-off :math:`\omega_a = (2/dt)\tan(\pi f_c\,dt)` of the digital filter.
    """
    warped = 2.0 / dt * math.tan(math.pi * cutoff * dt)
    return math.sqrt(2.0) / warped


class StreamingFilter(Stacked):
    """A discrete filter of order <= 2 run sample by sample on vectors.

    Direct form II transposed, one state pair per channel and environment;
    each channel may have coefficients of its own, and environments filters
    of their own (stacked).

    Args:
        b: numerator in powers of z^-1 (length <= 3), or one per channel
            (channels, <= 3).
        a: denominator, ``a[0] = 1`` (length <= 3), or one per channel.
        channels: number of parallel channels.
    """

    shared = ("channels",)
    env_fields = ("_coefficients", "_s1", "_s2")

    def __init__(self, b, a, channels: int):
        self.channels = int(channels)
        b, a = np.asarray(b, dtype=float), np.asarray(a, dtype=float)
        b = np.tile(b, (self.channels, 1)) if b.ndim == 1 else b
        a = np.tile(a, (self.channels, 1)) if a.ndim == 1 else a
        rows = []
        for bi, ai in zip(b, a, strict=True):
            bi = np.zeros(3) + np.pad(bi, (0, 3 - len(bi)))
            ai = np.zeros(3) + np.pad(ai, (0, 3 - len(ai)))
            if not np.isclose(ai[0], 1.0):
                raise InvalidParameter("a[0]", ai[0], "must be 1")
            rows.append([bi[0], bi[1], bi[2], ai[1], ai[2]])
        self._coefficients = np.array([rows])  # (1, channels, 5)
        self._s1 = np.zeros((1, self.channels))
        self._s2 = np.zeros((1, self.channels))
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self.out = np.empty((self.n_env, self.channels))

    def reset(self) -> None:
        """Zero the state."""
        self._s1[:] = 0.0
        self._s2[:] = 0.0

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample per channel, (N, channels); into :attr:`out`."""
        batch_biquad_step(*self.step_arrays, x, self.out)
        return self.out

    @property
    def step_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(coefficients, s1, s2)``: :func:`batch_biquad_step`'s first arguments.

        For a kernel that runs this filter's step inside its own loop (the
        states are updated in place, as by :meth:`step`).
        """
        return self._coefficients, self._s1, self._s2


class StreamingSOS(Stacked):
    """A discrete filter of any order, as second-order sections, run sample by sample.

    The sections are those of :func:`scipy.signal.tf2sos` (or any
    ``(n_sections, 6)`` array in :func:`scipy.signal.sosfilt`'s layout);
    each section is a direct-form-II-transposed biquad per channel and
    environment; environments may have filters of their own (stacked).

    Args:
        sos: ``(n_sections, 6)`` rows ``[b0, b1, b2, 1, a1, a2]``.
        channels: number of parallel channels.
    """

    shared = ("channels", "sections")
    env_fields = ("_coefficients", "_zi", "_states")

    def __init__(self, sos, channels: int):
        sos = np.atleast_2d(np.asarray(sos, dtype=float))
        if sos.ndim != 2 or sos.shape[1] != 6 or not np.allclose(sos[:, 3], 1.0):
            raise InvalidParameter(
                "sos", sos.shape, "needs rows [b0, b1, b2, 1, a1, a2]"
            )
        self.sections = sos.shape[0]
        self._coefficients = np.ascontiguousarray(sos[:, [0, 1, 2, 4, 5]])[None]
        # sosfilt_zi's states are those of a unit input through the cascade
        self._zi = scipy.signal.sosfilt_zi(sos)[None]  # (1, n_sections, 2)
        self.channels = int(channels)
        self._states = np.zeros((1, self.sections, 2, self.channels))
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self.out = np.empty((self.n_env, self.channels))

    @classmethod
    def from_transfer(cls, b, a, channels: int) -> StreamingSOS:
        """From a transfer function in powers of z^-1 (``a[0] = 1``)."""
        return cls(scipy.signal.tf2sos(b, a), channels)

    def reset(self, x0=None) -> None:
        """Zero the state, or the steady state of a constant input ``x0`` (N, c)."""
        if x0 is None:
            self._states[:] = 0.0
            return
        x0 = np.asarray(x0, dtype=float)
        self._states[:] = self._zi[:, :, :, None] * x0[:, None, None, :]

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample per channel, (N, channels); into :attr:`out`."""
        batch_sos_step(self._coefficients, self._states, x, self.out)
        return self.out

    @property
    def step_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(coefficients, states)``: :func:`batch_sos_step`'s first arguments.

        For a kernel that runs this filter's step inside its own (the
        states are updated in place, as by :meth:`step`).
        """
        return self._coefficients, self._states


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
    """:func:`_biquad_step` per environment and channel, in place.

    ``coefficients`` (N, c, 5), one biquad per channel; ``s1``, ``s2``,
    ``x`` and ``y`` (N, c). Channel i of environment e computes what
    :func:`_biquad_step` computes with its coefficients.
    """
    for e in range(x.shape[0]):
        for i in range(x.shape[1]):
            b0 = coefficients[e, i, 0]
            b1 = coefficients[e, i, 1]
            b2 = coefficients[e, i, 2]
            a1 = coefficients[e, i, 3]
            a2 = coefficients[e, i, 4]
            xi = x[e, i]
            out = b0 * xi + s1[e, i]
            s1[e, i] = b1 * xi - a1 * out + s2[e, i]
            s2[e, i] = b2 * xi - a2 * out
            y[e, i] = out


@kernel
def batch_biquad_into(coefficients, s1, s2, x, y, ring, slot):  # pragma: no cover
    """:func:`batch_biquad_step`, its output also written to ``ring[:, slot]``.

    For a filtered signal that goes straight into a delay line
    (:meth:`mmnn.estimators._signals.History.push_filtered`): ``ring``
    (N, depth, c).
    """
    batch_biquad_step(coefficients, s1, s2, x, y)
    for e in range(y.shape[0]):
        for i in range(y.shape[1]):
            ring[e, slot, i] = y[e, i]
