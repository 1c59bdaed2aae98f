"""Disturbance torques applied to the plant's joints."""

from .base import Disturbance, NoDisturbance, SumDisturbance
from .noise import FilteredNoiseDisturbance
from .sinusoid import SinusoidalDisturbance
from .step import StepDisturbance

__all__ = [
    "Disturbance",
    "FilteredNoiseDisturbance",
    "NoDisturbance",
    "SinusoidalDisturbance",
    "StepDisturbance",
    "SumDisturbance",
]
