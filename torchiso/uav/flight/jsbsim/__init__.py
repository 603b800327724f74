"""Fly exported missions in JSBSim, the flight dynamics model behind ArduPilot's and PX4's
simulators, with torchiso's own autopilot: the reference the point-mass flight simulation is
checked against (``pip install "torchiso[sim]"``).

:func:`fly_mission` flies local waypoints at per-leg ground speeds and returns a
:class:`FlightResult`; :func:`legs_from_waypoints` reads a ``QGC WPL 110`` file with pymavlink.
Aircraft: :data:`AIRCRAFT` (``etrainer25``, torchiso's small electric fixed-wing; ``c172x``, the
wheel's Cessna 172). The model: docs/MODEL.md, "Flying a mission in JSBSim".
"""

from .aircraft import AIRCRAFT, Aircraft, Gains
from .errors import FlightError
from .runner import FlightResult, fly_mission
from .waypoints import MissionLegs, legs_from_waypoints

__all__ = ["AIRCRAFT", "Aircraft", "FlightError", "FlightResult", "Gains", "MissionLegs", "fly_mission",
           "legs_from_waypoints"]
