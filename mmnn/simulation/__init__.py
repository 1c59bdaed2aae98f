"""Fixed-step closed-loop simulation on Pinocchio's ABA."""

from .integrators import INTEGRATORS, RK4Integrator, SemiImplicitEulerIntegrator
from .log import COLUMNS, SimulationLog
from .plant import ArmPlant
from .simulator import Simulator

__all__ = [
    "COLUMNS",
    "INTEGRATORS",
    "ArmPlant",
    "RK4Integrator",
    "SemiImplicitEulerIntegrator",
    "SimulationLog",
    "Simulator",
]
