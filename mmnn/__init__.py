"""mmnn: model-based control of macro-mini manipulators."""

from ._version import __version__
from .controllers import Controller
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
    "Controller",
    "MacroMiniModel",
    "MacroModel",
    "MiniModel",
    "MmnnError",
    "Placement",
    "__version__",
    "assemble",
    "planar_macro_mini",
    "study",
]


def __getattr__(name: str):
    """``mmnn.study``, imported on first use (it brings in pyarrow and Dask)."""
    if name == "study":
        from .studies import study

        return study
    raise AttributeError(f"module 'mmnn' has no attribute {name!r}")
