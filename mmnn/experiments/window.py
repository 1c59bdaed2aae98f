"""Whether a run's metrics window can measure its sinusoidal disturbance.

An RMS over a window shorter than a few periods of the disturbance depends
on where the window falls in the period: a 1 s window of a 0.5 Hz sine
holds half a period, and its reduction factor means little. mmnn warns
(one line, through :mod:`logging`, before any run) when the window is
shorter than :data:`PERIODS` periods of the lowest frequency; it never
refuses.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from .scenario import Scenario

logger = logging.getLogger(__name__)

#: Fewest periods of a sinusoidal disturbance a metrics window should hold.
PERIODS = 3


def short_window(
    window: tuple[float, float], frequencies: Iterable[float]
) -> str | None:
    """The warning for a window shorter than :data:`PERIODS` periods, or None.

    Args:
        window: the metrics window ``(start, stop)`` [s].
        frequencies: the sinusoids' frequencies [Hz] (the lowest decides).
    """
    frequencies = [float(f) for f in frequencies if f and f > 0]
    if not frequencies:
        return None
    lowest = min(frequencies)
    period = 1.0 / lowest
    length = float(window[1]) - float(window[0])
    if length >= PERIODS * period * (1.0 - 1e-9):
        return None
    return (
        f"the metrics window {window[0]:g}-{window[1]:g} s ({length:g} s) is shorter "
        f"than {PERIODS} periods of the {lowest:g} Hz disturbance (period "
        f"{period:g} s): its RMS and reduction depend on the window's phase; "
        f"measure over at least {PERIODS * period:g} s"
    )


def sinusoid_frequencies(scenario: Scenario) -> list[float]:
    """The frequencies [Hz] of the scenario's sinusoidal disturbances."""
    return [d.frequency for d in scenario.disturbance if d.type == "sinusoid"]


def warn_short_window(scenario: Scenario, frequencies=None) -> str | None:
    """Log :func:`short_window`'s warning for a scenario, once; return it.

    Args:
        scenario: the run (its metrics window, its sinusoids).
        frequencies: the frequencies to judge instead of the scenario's
            (a sweep's).
    """
    if frequencies is None:
        frequencies = sinusoid_frequencies(scenario)
    text = short_window(scenario.metrics_window, frequencies)
    if text is not None:
        logger.warning("%s", text)
    return text
