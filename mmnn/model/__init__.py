"""Model layer: the only part of mmnn that calls Pinocchio."""

from .compose import (
    Composition,
    Placement,
    append_with_pinocchio,
    assemble,
    compose_urdf,
)
from .macro import MacroModel
from .macro_mini import TASKS, CouplingResidual, MacroMiniModel, lock_joints
from .mini import MiniModel, MiniModels, MiniTerms
from .planar import planar_macro_mini

__all__ = [
    "TASKS",
    "Composition",
    "CouplingResidual",
    "MacroMiniModel",
    "MacroModel",
    "MiniModel",
    "MiniModels",
    "MiniTerms",
    "Placement",
    "append_with_pinocchio",
    "assemble",
    "compose_urdf",
    "lock_joints",
    "planar_macro_mini",
]
