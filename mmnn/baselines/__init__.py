"""Privileged references: what knowing the true plant would give.

No real mini has what these use — the full model, the true state, the
torques acting on the macro. They are references to read the decouplers'
results against, not bounds: each runs the mini's own controller and is
handed the true plant through the simulator's one
:class:`~mmnn.interfaces.PlantObserver` hook.
"""

from .floor import SensorLimitedFloor
from .oracle import OracleDecoupler
from .reference import PrivilegedReference

__all__ = ["OracleDecoupler", "PrivilegedReference", "SensorLimitedFloor"]
