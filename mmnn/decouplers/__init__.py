"""Decouplers by name: the registry, the settings, and how to build them.

``DECOUPLERS`` maps each type name a scenario may give (``none``, ``rbf``,
``prediction_error``, ``oracle``, ``floor``, ...) to its settings class and
builder; :func:`build_decoupler` builds any of them for a custom model in
one call.
"""

from ..interfaces import DecouplerContext
from .registry import (
    DECOUPLERS,
    DEFAULT_DECOUPLER,
    DEFAULT_INPUTS,
    LEAGUE,
    DecouplerType,
    NoSettings,
    build_decoupler,
    decoupler_context,
    recorded_inputs,
)
from .settings import DecouplerSettings

__all__ = [
    "DECOUPLERS",
    "DEFAULT_DECOUPLER",
    "DEFAULT_INPUTS",
    "LEAGUE",
    "DecouplerContext",
    "DecouplerSettings",
    "DecouplerType",
    "NoSettings",
    "build_decoupler",
    "decoupler_context",
    "recorded_inputs",
]
