"""mmnn: model-based control of macro-mini manipulators."""

from ._version import __version__
from .errors import MmnnError
from .model import (
    MacroMiniModel,
    MacroModel,
    MiniModel,
    Placement,
    assemble,
    planar_macro_mini,
)

__all__ = [
    "MacroMiniModel",
    "MacroModel",
    "MiniModel",
    "MmnnError",
    "Placement",
    "__version__",
    "assemble",
    "planar_macro_mini",
]
