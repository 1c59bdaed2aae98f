"""Controllers: the macro's closed box and the mini's task-space law."""

from .decoupler import NoDecoupler
from .macro import MacroComputedTorqueController, MacroPDGravityController
from .mini import MiniTaskSpaceController, assumption3_rate
from .references import (
    ConstantReference,
    CosineBlendReference,
    ExternalReference,
    Reference,
)

__all__ = [
    "ConstantReference",
    "CosineBlendReference",
    "ExternalReference",
    "MacroComputedTorqueController",
    "MacroPDGravityController",
    "MiniTaskSpaceController",
    "NoDecoupler",
    "Reference",
    "assumption3_rate",
]
