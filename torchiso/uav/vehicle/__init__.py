"""Vehicle envelopes: what each aircraft can fly (:mod:`.envelope`) and what that means for a
path's segments and turns, batched (:mod:`.segments`). ``docs/MODEL.md``, "Vehicle envelopes"."""

from .envelope import KINDS, STALL_MARGIN, Envelope, Limit, VehicleError
from .segments import (
    FlownMargins,
    Schedule,
    SegmentSpeeds,
    VehicleParams,
    arrival_window,
    envelope_depth,
    flown_margins,
    schedule,
    segment_speeds,
    speed_profile,
    turn_lead_shortfall,
    vehicle_params,
)

__all__ = ["KINDS", "STALL_MARGIN", "Envelope", "FlownMargins", "Limit", "Schedule", "SegmentSpeeds",
           "VehicleError", "VehicleParams", "arrival_window", "envelope_depth", "flown_margins", "schedule",
           "segment_speeds", "speed_profile", "turn_lead_shortfall", "vehicle_params"]
