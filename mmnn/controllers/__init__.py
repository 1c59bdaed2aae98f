"""Controllers: the macro's closed box, the mini's task-space law, decouplers."""

from .decoupler import Decoupler, NoDecoupler
from .floor import SensorLimitedFloorController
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
    "SensorLimitedFloorController",
    "assumption3_rate",
]
