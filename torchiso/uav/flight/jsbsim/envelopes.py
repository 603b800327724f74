"""The flight envelopes of the JSBSim aircraft as torchiso :class:`~torchiso.uav.vehicle.Envelope`
constants, measured in JSBSim by ``experiments/flight/measure_envelope.py`` (wings level, calm
air, 400-900 m above sea level, dt 1/120 s): the steepest climb at full throttle and the steepest
descent at idle holding each airspeed, and the airspeed at which level flight at idle is lost.

The limits keep a control margin of :data:`MARGIN_DEG` inside what was measured (the descent 1°
shallower than the idle glide, the climb 1° below the full-power climb), so that the autopilot
keeps throttle authority to hold the speed on the steepest leg a plan may ask. The lowest airspeed
is the autopilot's airspeed floor (``AIRCRAFT[name].min_airspeed_mps``), so that the batched
simulation and the JSBSim autopilot hold the same floor in a tailwind; the bank limit is the
autopilot's. ``docs/MODEL.md``, "Flying a mission in JSBSim".
"""

from __future__ import annotations

import math

from ...vehicle import Envelope, Limit
from .aircraft import AIRCRAFT

__all__ = ["ENVELOPES", "MARGIN_DEG", "MEASURED", "measured_envelope"]

#: Degrees kept inside the measured climb and descent.
MARGIN_DEG = 1.0
SOURCE = ("measured in JSBSim 1.3.3 by experiments/flight/measure_envelope.py, 2026-12-24 "
          f"(limits {MARGIN_DEG:g} deg inside the measured climb and idle descent)")

#: What the script printed: airspeeds (m/s), full-power climb and idle descent (degrees, both
#: positive), the stall speed (m/s, wings level, idle, 600 m).
MEASURED: dict[str, dict[str, tuple[float, ...] | float]] = {
    "etrainer25": {"speeds_mps": (12.0, 14.0, 16.0, 18.0, 20.0),
                   "climb_deg": (18.46, 17.09, 15.39, 13.46, 11.35),
                   "descent_deg": (5.91, 5.99, 6.49, 7.35, 8.45), "stall_mps": 10.04},
    "c172x": {"speeds_mps": (40.0, 45.0, 50.0, 55.0, 60.0),
              "climb_deg": (6.97, 6.62, 5.57, 4.35, 2.78),
              "descent_deg": (4.89, 5.95, 6.93, 8.02, 9.22), "stall_mps": 22.48},
}


def measured_envelope(name: str, margin_deg: float = MARGIN_DEG) -> Envelope:
    """The envelope of ``name`` with the limits ``margin_deg`` inside the measured ones (0: the
    aircraft's own climb and glide, what the simulation's energy bounds should be)."""
    m = MEASURED[name]
    speeds = tuple(m["speeds_mps"])  # type: ignore[arg-type]
    inside = lambda angles: tuple(round(a - margin_deg, 2) for a in angles)  # noqa: E731
    return Envelope(
        kind="fixed_wing", stall_speed_mps=float(m["stall_mps"]),  # type: ignore[arg-type]
        min_airspeed_mps=AIRCRAFT[name].min_airspeed_mps, max_airspeed_mps=speeds[-1],
        climb=Limit(angle_deg=inside(m["climb_deg"]), speeds_mps=speeds),
        descent=Limit(angle_deg=inside(m["descent_deg"]), speeds_mps=speeds),
        max_bank_deg=round(math.degrees(AIRCRAFT[name].gains.bank_limit_rad), 2),
        source=SOURCE.replace(f"limits {MARGIN_DEG:g} deg", f"limits {margin_deg:g} deg"))


#: The envelope of each aircraft of :data:`~torchiso.uav.flight.jsbsim.aircraft.AIRCRAFT`.
ENVELOPES: dict[str, Envelope] = {name: measured_envelope(name) for name in MEASURED}
