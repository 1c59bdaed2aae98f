"""Post-run analysis: the true coupling, the Lyapunov bounds, the integral loop."""

from .coupling import coupling_series
from .gain_limits import lag_limited_gain, phase_margin, sensor_lag, stable_gain_limit
from .integral_loop import IntegralLoop, effective_gain, integral_attenuation
from .lyapunov import LyapunovCheck, lyapunov_check

__all__ = [
    "IntegralLoop",
    "LyapunovCheck",
    "coupling_series",
    "effective_gain",
    "integral_attenuation",
    "lag_limited_gain",
    "lyapunov_check",
    "phase_margin",
    "sensor_lag",
    "stable_gain_limit",
]
