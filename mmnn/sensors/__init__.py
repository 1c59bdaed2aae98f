"""Sensor models: what the controllers are allowed to read."""

from .ideal import IdealSensor
from .measurement import Measurement

__all__ = ["IdealSensor", "Measurement"]
