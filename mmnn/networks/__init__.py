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
from .inputs import NetworkInputs, available_inputs, paper_inputs
from .rbf import RBFNetwork

__all__ = [
    "INTEGRATIONS",
    "ORDERS",
    "AdaptiveDecoupler",
    "NetworkInputs",
    "RBFNetwork",
    "SigmaModificationLaw",
    "available_inputs",
    "grid_centers",
    "grid_width",
    "halton_centers",
    "nearest_neighbour_width",
    "paper_inputs",
    "trajectory_centers",
]
