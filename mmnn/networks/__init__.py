"""The adaptive RBF decoupler: network, adaptation law, inputs, centres."""

from .adaptation import INTEGRATIONS, SigmaModificationLaw
from .centers import (
    grid_centers,
    grid_width,
    halton_centers,
    nearest_neighbour_width,
    trajectory_centers,
)
from .decoupler import ORDERS, AdaptiveDecoupler
from .inputs import NetworkInputs, available_inputs, input_values, paper_inputs
from .prediction_error import ModulatedRegressor, PredictionErrorDecoupler
from .rbf import RBFNetwork
from .rls import RecursiveLeastSquares
from .settings import (
    PredictionErrorSettings,
    RBFSettings,
    build_prediction_error_decoupler,
    build_rbf_decoupler,
)

__all__ = [
    "INTEGRATIONS",
    "ORDERS",
    "AdaptiveDecoupler",
    "ModulatedRegressor",
    "NetworkInputs",
    "PredictionErrorDecoupler",
    "PredictionErrorSettings",
    "RBFNetwork",
    "RBFSettings",
    "RecursiveLeastSquares",
    "SigmaModificationLaw",
    "available_inputs",
    "build_prediction_error_decoupler",
    "build_rbf_decoupler",
    "grid_centers",
    "grid_width",
    "halton_centers",
    "input_values",
    "nearest_neighbour_width",
    "paper_inputs",
    "trajectory_centers",
]
