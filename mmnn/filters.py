r"""Small discrete-time filters shared by the disturbances, sensors and networks.

Butterworth low-pass design (for the random disturbance), filtering by
second-order sections, the bilinear transform of a rational transfer
function, and a streaming first/second-order section for per-step use.

Butterworth design:

The analog prototype of order N has poles
:math:`p_k = \omega_c e^{i\pi(2k + N - 1)/(2N)}`, :math:`k = 1..N`, with the
cut-off pre-warped, :math:`\omega_c = 2 f_s \tan(\pi f_c / f_s)`, so that the
digital filter's -3 dB point is exactly :math:`f_c`. The bilinear transform
:math:`z = (2f_s + s)/(2f_s - s)` maps each pole; all zeros go to
:math:`z = -1`. The result is returned as second-order sections, each with
unit gain at DC.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from ._jit import kernel
from ._validation import positive
from .errors import InvalidParameter


def butterworth_lowpass_sos(
    order: int, cutoff: float, sample_rate: float
) -> np.ndarray:
    """Second-order sections of a digital Butterworth low-pass filter.

    Args:
        order: filter order N >= 1.
        cutoff: -3 dB frequency f_c [Hz], below the Nyquist frequency.
        sample_rate: f_s [Hz].

    Returns:
        ``(n_sections, 6)`` array of rows ``[b0, b1, b2, 1, a1, a2]``, the
        layout of ``scipy.signal.sosfilt``.
    """
    if int(order) != order or order < 1:
        raise InvalidParameter("order", order, "must be an integer >= 1")
    fs = positive(sample_rate, "sample_rate")
    fc = positive(cutoff, "cutoff")
    if fc >= fs / 2.0:
        raise InvalidParameter("cutoff", fc, f"must be below Nyquist ({fs / 2} Hz)")
    n = int(order)
    warped = 2.0 * fs * math.tan(math.pi * fc / fs)
    poles = [
        warped * complex(math.cos(theta), math.sin(theta))
        for theta in (math.pi * (2 * k + n - 1) / (2 * n) for k in range(1, n + 1))
    ]
    z_poles = [(2.0 * fs + p) / (2.0 * fs - p) for p in poles]
    sections = []
    upper = [z for z in z_poles if z.imag > 1e-14]
    real = [z.real for z in z_poles if abs(z.imag) <= 1e-14]
    for z in upper:
        a1, a2 = -2.0 * z.real, abs(z) ** 2
        gain = (1.0 + a1 + a2) / 4.0
        sections.append([gain, 2.0 * gain, gain, 1.0, a1, a2])
    for z in real:
        gain = (1.0 - z) / 2.0
        sections.append([gain, gain, 0.0, 1.0, -z, 0.0])
    return np.array(sections)


def sosfilt(sos: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """Filter a 1-D signal through second-order sections (zero initial state).

    Direct form II transposed, section after section.
    """
    y = np.asarray(signal, dtype=float).copy()
    for b0, b1, b2, _, a1, a2 in np.asarray(sos, dtype=float):
        s1 = s2 = 0.0
        out = np.empty_like(y)
        for i, x in enumerate(y.tolist()):
            yi = b0 * x + s1
            s1 = b1 * x - a1 * yi + s2
            s2 = b2 * x - a2 * yi
            out[i] = yi
        y = out
    return y


def bilinear(num, den, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear (Tustin) transform of H(s) = num(s) / den(s).

    Args:
        num: numerator coefficients, highest power first (degree <= den's).
        den: denominator coefficients, highest power first.
        dt: sample period [s].

    Returns:
        ``(b, a)``: z-domain coefficients in powers of z^-1, ``a[0] = 1``.
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    n = len(den) - 1
    if len(num) - 1 > n:
        raise InvalidParameter("num", num.tolist(), "must not exceed den in degree")
    num = np.concatenate([np.zeros(n + 1 - len(num)), num])
    k = 2.0 / positive(dt, "dt")
    # s = k (1 - z^-1) / (1 + z^-1); multiply through by (1 + z^-1)^n
    plus = np.poly1d([1.0, 1.0])  # (1 + w), w = z^-1
    minus = np.poly1d([-1.0, 1.0])  # (1 - w)
    b = np.poly1d([0.0])
    a = np.poly1d([0.0])
    for i in range(n + 1):
        power = n - i  # coefficient of s^power
        term = (k**power) * (minus**power) * (plus ** (n - power))
        b = b + num[i] * term
        a = a + den[i] * term
    # poly1d holds highest power of w first; we want ascending powers of w
    b_w = np.concatenate([np.zeros(n + 1 - len(b.coeffs)), b.coeffs])[::-1]
    a_w = np.concatenate([np.zeros(n + 1 - len(a.coeffs)), a.coeffs])[::-1]
    return b_w / a_w[0], a_w / a_w[0]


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
