"""Log-axis ticks as written by hand: ``0.5, 1, 2``, not ``5×10⁻¹, 10⁰, 2×10⁰``.

matplotlib labels a log axis in powers of ten, and one that spans less than
a decade at its minor ticks in scientific notation; :func:`plain_log_axis`
gives such an axis plain numbers.
"""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import Formatter


def plain_number(value: float) -> str:
    """A tick's number as written by hand: ``0.5``, ``2``, ``1000``, ``1e+06``."""
    if value == 0 or not 1e-4 <= abs(value) < 1e5:
        return f"{value:g}"
    return np.format_float_positional(value, precision=6, trim="-")


class PlainLogFormatter(Formatter):
    """Log-axis ticks as plain numbers (``0.5``, ``2``; not ``5×10⁻¹``).

    Decades are always labelled; on an axis spanning less than two decades
    the minor ticks at 2 and 5 times a decade are labelled too, so that a
    0.5-2 Hz axis reads 0.5, 1, 2.

    Args:
        minor: True for the minor ticks' formatter.
    """

    def __init__(self, minor: bool = False):
        self.minor = minor

    def __call__(self, x, pos=None) -> str:
        """The label of the tick at ``x`` ("" for an unlabelled minor tick)."""
        if not (np.isfinite(x) and x > 0):
            return ""
        if self.minor:
            low, high = sorted(self.axis.get_view_interval())
            if not (low > 0 and np.log10(high / low) < 2.0):
                return ""
            mantissa = x / 10.0 ** np.floor(np.log10(x) + 1e-9)
            if not any(abs(mantissa - m) < 1e-6 for m in (2.0, 5.0)):
                return ""
        return plain_number(x)


def plain_log_axis(axis) -> None:
    """Give a log-scaled axis (``ax.xaxis``) :class:`PlainLogFormatter` ticks."""
    axis.set_major_formatter(PlainLogFormatter())
    axis.set_minor_formatter(PlainLogFormatter(minor=True))
