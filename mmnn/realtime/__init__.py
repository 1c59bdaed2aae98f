"""The real loop: a served robot and the deployed controller, in wall-clock time.

- :mod:`.serve`: a scenario's cell (plant, macro controller, disturbance,
  sensor hardware) played in wall-clock time (``mmnn serve``);
- :mod:`.control`: the scenario's :class:`mmnn.Controller` against it, in
  its own process (``mmnn control``);
- :mod:`.rtde`, :mod:`.rtde_server`: UR's RTDE, for the macro's joints;
- :mod:`.udp`: mmnn's own protocol for the rest; :mod:`.remote`: the
  robot's end of it and the drives' watchdog;
- :mod:`.timing`: the clock, waits and percentiles.

``docs/real-loop.md`` documents the protocols, the timing and the watchdog.
"""

from .control import ControllerLoop
from .remote import WATCHDOG_STEPS, DriveWatchdog
from .rtde_server import RtdeServer
from .serve import ServedRobot

__all__ = [
    "WATCHDOG_STEPS",
    "ControllerLoop",
    "DriveWatchdog",
    "RtdeServer",
    "ServedRobot",
]
