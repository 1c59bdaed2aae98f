"""Fixed-step closed-loop simulation on Pinocchio's ABA."""

from .integrators import INTEGRATORS, RK4Integrator, SemiImplicitEulerIntegrator
from .log import COLUMNS, SimulationLog
from .simulator import Simulator

__all__ = [
    "COLUMNS",
    "INTEGRATORS",
    "RK4Integrator",
    "SemiImplicitEulerIntegrator",
    "SimulationLog",
    "Simulator",
]
