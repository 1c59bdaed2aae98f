"""Sensor models: what the controllers are allowed to read."""

from .encoders import JointEncoders
from .end_point import EndPointSensor
from .ideal import IdealSensor
from .measurement import Measurement
from .suite import SensorSuite
from .velocity import LowPassDifferentiator

__all__ = [
    "EndPointSensor",
    "IdealSensor",
    "JointEncoders",
    "LowPassDifferentiator",
    "Measurement",
    "SensorSuite",
]
