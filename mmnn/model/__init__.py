"""Model layer: the only part of mmnn that calls Pinocchio."""

from .macro import MacroModel
from .macro_mini import TASKS, CouplingResidual, MacroMiniModel, lock_joints
from .mini import MiniModel, MiniTerms
from .planar import planar_macro_mini

__all__ = [
    "TASKS",
    "CouplingResidual",
    "MacroMiniModel",
    "MacroModel",
    "MiniModel",
    "MiniTerms",
    "lock_joints",
    "planar_macro_mini",
]
