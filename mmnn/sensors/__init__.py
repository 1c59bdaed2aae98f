"""Sensor models: what the controllers are allowed to read."""

from .end_point import EndPointSensor
from .ideal import IdealSensor
from .imu import BaseImu, ImuReading
from .joints import VELOCITY_SOURCES, JointReadings
from .measurement import Measurement
from .sampling import SampledChannel, latency_steps, period_steps
from .suite import SensorSuite
from .velocity import LowPassDifferentiator

__all__ = [
    "VELOCITY_SOURCES",
    "BaseImu",
    "EndPointSensor",
    "IdealSensor",
    "ImuReading",
    "JointReadings",
    "LowPassDifferentiator",
    "Measurement",
    "SampledChannel",
    "SensorSuite",
    "latency_steps",
    "period_steps",
]
