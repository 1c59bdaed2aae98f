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
    "cell",
    "paper",
    "planar_macro_mini",
    "run",
    "study",
    "study_report",
    "sweep_frequency",
    "tune",
    "view",
]

#: The workflows of the ``mmnn`` command (:mod:`mmnn.workflows`), and the study.
_LAZY = {"cell", "paper", "run", "study_report", "sweep_frequency", "tune", "view"}


def __getattr__(name: str):
    """The workflows and ``mmnn.study``, imported on first use.

    They bring in plotting, pyarrow and Dask, which the core does not need.
    """
    if name == "study":
        from .studies import study

        return study
    if name in _LAZY:
        from . import workflows

        return getattr(workflows, name)
    raise AttributeError(f"module 'mmnn' has no attribute {name!r}")
