"""Controllers: the macro's closed box, and the mini's controller with its law."""

from .controller import Controller
from .decoupler import NoDecoupler
from .macro import MacroComputedTorqueController, MacroPDGravityController
from .mini import MiniTaskSpaceLaw, assumption3_rate
from .processing import (
    JointVelocityEstimator,
    LowPassDifferentiator,
    ReadingProcessing,
)
from .references import (
    ConstantReference,
    CosineBlendReference,
    ExternalReference,
    Reference,
)

__all__ = [
    "ConstantReference",
    "Controller",
    "CosineBlendReference",
    "ExternalReference",
    "JointVelocityEstimator",
    "LowPassDifferentiator",
    "MacroComputedTorqueController",
    "MacroPDGravityController",
    "MiniTaskSpaceLaw",
    "NoDecoupler",
    "ReadingProcessing",
    "Reference",
    "assumption3_rate",
]
