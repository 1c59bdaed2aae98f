"""Model layer: the only part of mmnn that calls Pinocchio."""

from ._native import native_status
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
    "native_status",
    "planar_macro_mini",
]
