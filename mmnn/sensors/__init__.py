"""Sensor hardware: what the cell's data paths deliver to the mini's controller.

Noise, quantisation, rates, latency and the velocity the macro's own
controller reports; what the mini makes of the samples is the
controller's (:class:`mmnn.Controller`).
"""

from .end_point import EndPointSensor
from .imu import BaseImu
from .joints import VELOCITY_SOURCES, JointPath
from .sampling import SampledChannel, latency_steps, period_steps
from .suite import SensorSuite

__all__ = [
    "VELOCITY_SOURCES",
    "BaseImu",
    "EndPointSensor",
    "JointPath",
    "SampledChannel",
    "SensorSuite",
    "latency_steps",
    "period_steps",
]
