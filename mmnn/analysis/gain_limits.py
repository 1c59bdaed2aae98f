r"""Gain limits of the paper's adaptation loop under sensor lag.

Lag-limited gain (:func:`lag_limited_gain`). The adaptation closes a loop
around :math:`1/(s + Q)` through the sensor lag :math:`\tau` (latency plus the
differentiator's group delay, :func:`sensor_lag`):
:math:`L(s) = k\,e^{-s\tau}/(s(s+Q))`. At its crossover :math:`\omega_c`,
:math:`k = \omega_c\sqrt{\omega_c^2 + Q^2}` and the phase margin is

.. math::

    \varphi_m = \frac{\pi}{2} - \arctan\frac{\omega_c}{Q} - \omega_c\tau,

so the largest gain with margin :math:`\varphi_m` follows from the root of
that equation; :math:`\varphi_m = 0` is the stability limit.
"""

from __future__ import annotations

import math

from .._validation import non_negative, positive
from ..errors import InvalidParameter
from .integral_loop import IntegralLoop


def sensor_lag(
    dt: float,
    latency: int = 0,
    velocity_cutoff: float | None = None,
    velocity_damping: float = 2.0**-0.5,
) -> float:
    r"""Lag :math:`\tau` the sensor adds to the adaptation loop [s].

    .. math::

        \tau = L\,dt + \frac{2\zeta}{\omega_c} + \frac{dt}{2}

    the latency, and the low-frequency group delay of the low-pass
    differentiator :math:`\omega_c^2 s/(s^2 + 2\zeta\omega_c s + \omega_c^2)`
    with the half step of its held input (0 for an exact velocity). The
    plant's own zero-order hold (half a step) is not counted: update-then-use
    feeds this step's increment back at once, which leads the integral by the
    same half step.

    Args:
        dt: control period [s].
        latency: sensor latency [control steps].
        velocity_cutoff: differentiator cut-off [Hz], None for exact velocity.
        velocity_damping: its damping ratio.
    """
    tau = non_negative(latency, "latency") * positive(dt, "dt")
    if velocity_cutoff is not None:
        wc = 2.0 * math.pi * positive(velocity_cutoff, "velocity_cutoff")
        tau += 2.0 * positive(velocity_damping, "velocity_damping") / wc + 0.5 * dt
    return tau


def lag_limited_gain(
    q_rate: float, lag: float, phase_margin: float = 0.0
) -> tuple[float, float]:
    r"""Largest integral gain with a given phase margin, and its crossover.

    Solves :math:`\pi/2 - \arctan(\omega_c/Q) - \omega_c\tau = \varphi_m` for
    :math:`\omega_c` (bisection: the left side falls monotonically) and
    returns :math:`k = \omega_c\sqrt{\omega_c^2 + Q^2}`.

    Args:
        q_rate: Q [1/s].
        lag: sensor lag tau [s] (:func:`sensor_lag`); > 0.
        phase_margin: required margin [rad], in [0, pi/2).

    Returns:
        ``(k, omega_c)`` [1/s^2], [rad/s].
    """
    q = positive(q_rate, "q_rate")
    tau = positive(lag, "lag")
    margin = non_negative(phase_margin, "phase_margin")
    if not margin < 0.5 * math.pi:
        raise InvalidParameter("phase_margin", phase_margin, "must be < pi/2")

    def excess(w: float) -> float:
        return 0.5 * math.pi - math.atan(w / q) - w * tau - margin

    low, high = 0.0, (0.5 * math.pi - margin) / tau  # excess(high) < 0
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if excess(mid) > 0.0 else (low, mid)
    w_c = 0.5 * (low + high)
    return w_c * math.sqrt(w_c * w_c + q * q), w_c


def phase_margin(gain: float, q_rate: float, lag: float) -> tuple[float, float]:
    r"""Phase margin of :math:`k\,e^{-s\tau}/(s(s+Q))` and its crossover.

    The crossover solves :math:`k = \omega_c\sqrt{\omega_c^2 + Q^2}`:
    :math:`\omega_c^2 = (\sqrt{Q^4 + 4k^2} - Q^2)/2`.

    Args:
        gain: integral gain k [1/s^2].
        q_rate: Q [1/s].
        lag: sensor lag tau [s].

    Returns:
        ``(phase_margin, omega_c)`` [rad], [rad/s]; a negative margin is an
        unstable loop.
    """
    k = positive(gain, "gain")
    q = positive(q_rate, "q_rate")
    tau = non_negative(lag, "lag")
    w_c = math.sqrt(0.5 * (math.sqrt(q**4 + 4.0 * k * k) - q * q))
    return 0.5 * math.pi - math.atan(w_c / q) - w_c * tau, w_c


def stable_gain_limit(
    loop: IntegralLoop, high: float = 1.0e8, rtol: float = 1.0e-4
) -> float:
    """Largest integral gain k for which ``loop`` stays stable [1/s^2].

    Geometric bisection on the spectral radius between a tiny gain (stable)
    and ``high`` (which must be unstable).

    Args:
        loop: the loop (its own gain is ignored).
        high: an unstable gain [1/s^2].
        rtol: relative width of the final bracket.

    Raises:
        InvalidParameter: ``high`` is stable.
    """
    if loop.with_gain(high).spectral_radius() < 1.0:
        raise InvalidParameter("high", high, "is stable; give an unstable gain")
    low = 1e-6 * high
    if not loop.with_gain(low).spectral_radius() < 1.0:
        raise InvalidParameter("loop", loop, f"is unstable even at gain {low:g}")
    while high / low > 1.0 + rtol:
        mid = math.sqrt(low * high)
        if loop.with_gain(mid).spectral_radius() < 1.0:
            low = mid
        else:
            high = mid
    return low
