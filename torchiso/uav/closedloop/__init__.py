"""Closed-loop missions: the fleet flies its plan, meets events its plan did not know and re-plans
in time (:class:`Mission`; ``torchiso mission``). Guide: ``README.md`` in this folder;
docs/MODEL.md, "Closed-loop missions"."""

from .events import EVENT_KINDS, Event, EventError, Events, default_end_s, events_from_dict, read_events
from .mission import POLICIES, FlownPlan, Mission
from .replan import Replan, replan
from .state import FleetState
from .world import World

__all__ = ["EVENT_KINDS", "POLICIES", "Event", "EventError", "Events", "FleetState", "FlownPlan",
           "Mission", "Replan", "World", "default_end_s", "events_from_dict", "read_events", "replan"]
