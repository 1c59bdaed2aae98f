"""Post-run analysis: the true coupling along a run, the Lyapunov bounds."""

from .coupling import coupling_series
from .lyapunov import LyapunovCheck, lyapunov_check

__all__ = ["LyapunovCheck", "coupling_series", "lyapunov_check"]
