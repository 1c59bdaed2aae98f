"""The network decouplers: the paper's RBF network and mmnn's default.

RBF layer (eqs. 18-19), adaptation law (eqs. 29-30), the paper's adaptive
decoupler, mmnn's default (the mini model's coupling terms corrected by least
squares, under a supervisor), the former prediction-error decoupler on RBF
units, and the inputs and centres they share.
"""

from .adaptation import INTEGRATIONS, SigmaModificationLaw
from .adaptive_feedforward import AdaptiveFeedforward
from .centers import (
    grid_centers,
    grid_width,
    halton_centers,
    nearest_neighbour_width,
    trajectory_centers,
)
from .decoupler import ORDERS, AdaptiveDecoupler
from .inputs import InputSpace, NetworkInputs
from .model_regressor import ModelRegressor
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
from .supervisor import Supervisor

__all__ = [
    "INTEGRATIONS",
    "ORDERS",
    "AdaptiveDecoupler",
    "AdaptiveFeedforward",
    "InputSpace",
    "ModelRegressor",
    "ModulatedRegressor",
    "NetworkInputs",
    "PredictionErrorDecoupler",
    "PredictionErrorSettings",
    "RBFLayerSettings",
    "RBFNetwork",
    "RBFSettings",
    "RecursiveLeastSquares",
    "SigmaModificationLaw",
    "Supervisor",
    "build_network",
    "build_prediction_error_decoupler",
    "build_rbf_decoupler",
    "grid_centers",
    "grid_width",
    "halton_centers",
    "nearest_neighbour_width",
    "trajectory_centers",
]
