"""Controllers: the macro's closed box, the mini's task-space law, decouplers."""

from .decoupler import Decoupler, NoDecoupler
from .macro import MacroComputedTorqueController, MacroPDGravityController
from .mini import MiniTaskSpaceController, assumption3_rate
from .oracle import OracleDecoupler
from .references import ConstantReference, CosineBlendReference, Reference

__all__ = [
    "ConstantReference",
    "CosineBlendReference",
    "Decoupler",
    "MacroComputedTorqueController",
    "MacroPDGravityController",
    "MiniTaskSpaceController",
    "NoDecoupler",
    "OracleDecoupler",
    "Reference",
    "assumption3_rate",
]
