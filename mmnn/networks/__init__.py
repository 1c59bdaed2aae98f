"""The network decouplers: the paper's RBF network and mmnn's default.

RBF layer (eqs. 18-19), adaptation law (eqs. 29-30), the paper's adaptive
decoupler, the prediction-error decoupler learned by least squares, and the
inputs and centres they share.
"""

from .adaptation import INTEGRATIONS, SigmaModificationLaw
from .centers import (
    grid_centers,
    grid_width,
    halton_centers,
    nearest_neighbour_width,
    trajectory_centers,
)
from .decoupler import ORDERS, AdaptiveDecoupler
from .inputs import InputSpace, NetworkInputs
from .prediction_error import ModulatedRegressor, PredictionErrorDecoupler
from .rbf import RBFNetwork
from .rls import RecursiveLeastSquares
from .settings import (
    PredictionErrorSettings,
    RBFLayerSettings,
    RBFSettings,
    build_network,
    build_prediction_error_decoupler,
    build_rbf_decoupler,
)

__all__ = [
    "INTEGRATIONS",
    "ORDERS",
    "AdaptiveDecoupler",
    "InputSpace",
    "ModulatedRegressor",
    "NetworkInputs",
    "PredictionErrorDecoupler",
    "PredictionErrorSettings",
    "RBFLayerSettings",
    "RBFNetwork",
    "RBFSettings",
    "RecursiveLeastSquares",
    "SigmaModificationLaw",
    "build_network",
    "build_prediction_error_decoupler",
    "build_rbf_decoupler",
    "grid_centers",
    "grid_width",
    "halton_centers",
    "nearest_neighbour_width",
    "trajectory_centers",
]
