"""What makes a mission fly as planned: the ground speed of every leg, the acceptance radius of
every waypoint, the take-off climb-out and the landing approach, from a path, its schedule and
the vehicle's envelope.

Speeds: maximal runs of legs flown at one commanded horizontal ground speed ``v = sum h / sum t``
(the run's planned time kept exactly), a run growing while every leg's planned speed stays within
:data:`SPEED_TOLERANCE_MPS` of it. Acceptance radius at a turn ``dpsi``: the lead ``R tan(dpsi/2)``
of the turn radius ``R`` (the envelope's, else :data:`DEFAULT_BANK_DEG` of bank) at the faster
adjacent leg's airspeed, at least :data:`ACCEPTANCE_FLOOR_M`, at most half the shorter adjacent
leg; a multirotor :data:`MULTIROTOR_ACCEPTANCE_M`. A fixed-wing climbs out at its climb limit
(else :data:`TAKEOFF_PITCH_DEG`) onto its first leg (or, where that leg climbs nearly as steeply,
climbs in a loiter over its start) and lands from a loiter down to the height of
a glide (:data:`GLIDE_SLOPE_DEG` within the descent limit) along a straight approach.
docs/MODEL.md, "Mission formats", "Flying as planned".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..vehicle import Envelope
from ..vehicle.envelope import GRAVITY_MPS2

__all__ = ["ACCEPTANCE_FLOOR_M", "DEFAULT_BANK_DEG", "GLIDE_SLOPE_DEG", "MULTIROTOR_ACCEPTANCE_M",
           "SPEED_TOLERANCE_MPS", "TAKEOFF_PITCH_DEG", "Approach", "acceptance_radii", "airspeeds",
           "approach", "climb_angle_rad", "legs", "speed_runs", "turn_radius_m"]

CMD_WAYPOINT, CMD_LAND, CMD_TAKEOFF, CMD_LOITER_TO_ALT = 16, 21, 22, 31
CMD_CHANGE_SPEED, CMD_LAND_START = 178, 189
FRAME_MISSION = 2
SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUND = 0, 1

#: A leg keeps the speed in force while its planned ground speed is within this, m/s.
SPEED_TOLERANCE_MPS = 0.05
#: The smallest acceptance radius written, metres (ArduCopter's default waypoint radius).
ACCEPTANCE_FLOOR_M = 2.0
#: A multirotor's acceptance radius, metres: it stops and turns on the spot.
MULTIROTOR_ACCEPTANCE_M = 2.0
#: The bank of a fixed-wing's turns when its envelope sets no turn limit, degrees.
DEFAULT_BANK_DEG = 30.0
#: The climb-out angle of a fixed-wing take-off (NAV_TAKEOFF's minimum pitch), degrees, without
#: a climb limit (PX4's default minimum take-off pitch).
TAKEOFF_PITCH_DEG = 10.0
#: The glide slope of the final approach, degrees, at most the descent limit (PX4's default
#: landing slope).
GLIDE_SLOPE_DEG = 5.0
#: The climb-out's height above the launch site before a climbing loiter over the start, m (where
#: a straight climb-out cannot meet the first leg).
CLIMB_OUT_HEIGHT_M = 30.0
#: The smallest landing loiter radius, metres (the floor of PX4's loiter radius).
LOITER_RADIUS_MIN_M = 25.0
#: The landing loiter's radius over the tightest turn radius: room for gusts.
LOITER_MARGIN = 1.5
#: The loiter centre's distance beyond the target, in loiter radii.
APPROACH_RADII = 4.0
#: Airspeeds between a UAV's slowest and fastest leg at which its climb and descent limits are read.
_GRID = 17


class Approach(NamedTuple):
    """A fixed-wing landing: the loiter's ``radius_m``, its centre ``beyond_m`` past the target
    along the last leg, and the glide ``slope_rad`` of the straight approach from the loiter's exit
    (``tangent_m`` from the target) down to the ground at the target; ``height_m`` the height of
    that glide's start above the landing ground."""

    radius_m: float
    beyond_m: float
    tangent_m: float
    slope_rad: float
    height_m: float


def legs(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``path (P, 3)`` -> horizontal length ``h (S,)``, slope ``dz / h`` and unit direction
    ``(S, 2)`` of each leg (a vertical leg: slope 0 and direction 0)."""
    d = np.diff(path, axis=0)
    h = np.hypot(d[:, 0], d[:, 1])
    safe = np.where(h > 0, h, 1.0)
    return h, np.where(h > 0, d[:, 2] / safe, 0.0), d[:, :2] / safe[:, None] * (h > 0)[:, None]


def speed_runs(h_m: np.ndarray, ground_mps: np.ndarray,
               tolerance_mps: float = SPEED_TOLERANCE_MPS) -> np.ndarray:
    """The commanded ground speed of each leg ``(S,)``: maximal runs of legs at one speed, each
    run's speed its length over its planned time, every leg of a run within ``tolerance_mps``."""
    n = len(h_m)
    out = np.empty(n)
    i = 0
    while i < n:
        j, speed = i + 1, float(ground_mps[i])
        while j < n:
            length, time = h_m[i:j + 1].sum(), (h_m[i:j + 1] / ground_mps[i:j + 1]).sum()
            cand = float(length / time) if time > 0 else float(ground_mps[i])
            if np.abs(ground_mps[i:j + 1] - cand).max() > tolerance_mps:
                break
            j, speed = j + 1, cand
        out[i:j] = speed
        i = j
    return out


def run_airspeeds(h_m: np.ndarray, commanded_mps: np.ndarray, airspeed_mps: np.ndarray) -> np.ndarray:
    """The airspeed commanded on each leg ``(S,)``: over each run of legs at one ground speed,
    the time-weighted mean of its legs' airspeeds (a fixed-wing's autopilot holds an airspeed)."""
    out = np.empty(len(h_m))
    i = 0
    while i < len(h_m):
        j = i + 1
        while j < len(h_m) and commanded_mps[j] == commanded_mps[i]:
            j += 1
        t = h_m[i:j] / commanded_mps[i:j]
        out[i:j] = float((airspeed_mps[i:j] * t).sum() / t.sum()) if t.sum() > 0 else airspeed_mps[i]
        i = j
    return out


def airspeeds(h_m: np.ndarray, slope: np.ndarray, direction: np.ndarray, ground_mps: np.ndarray,
              wind_mps: tuple[float, float]) -> np.ndarray:
    """The airspeed ``(S,)`` that flies each leg at its horizontal ground speed under the wind
    (east, north): ``|g u - w|`` horizontally with the climb ``s g``."""
    w = np.asarray(wind_mps, dtype=np.float64)
    horizontal = ground_mps[:, None] * direction - w
    return np.sqrt((horizontal ** 2).sum(-1) + (slope * ground_mps) ** 2)


def turn_radius_m(airspeed_mps: np.ndarray, envelope: Envelope | None) -> np.ndarray:
    """The tightest turn over the ground at each airspeed: the envelope's, or
    :data:`DEFAULT_BANK_DEG` of bank where it sets no turn limit (the wind behind, as the envelope
    reckons it)."""
    a = np.asarray(airspeed_mps, dtype=np.float64)
    if envelope is not None and (envelope.max_bank_deg is not None or envelope.min_turn_radius_m):
        return np.array([envelope.turn_radius_m(float(v)) for v in a.reshape(-1)]).reshape(a.shape)
    v = a + (envelope.wind_speed_mps if envelope is not None else 0.0)
    return v * v / (GRAVITY_MPS2 * math.tan(math.radians(DEFAULT_BANK_DEG)))


def acceptance_radii(h_m: np.ndarray, direction: np.ndarray, airspeed_mps: np.ndarray,
                     kind: str, envelope: Envelope | None) -> np.ndarray:
    """The acceptance radius of path points ``1 .. P-1`` ``(S,)``, metres: at an interior point
    the turn's lead (fixed-wing) or :data:`MULTIROTOR_ACCEPTANCE_M`, at the target the floor;
    within ``[ACCEPTANCE_FLOOR_M, half the shorter adjacent leg]`` (the half wins on a short leg)."""
    n = len(h_m)
    want = np.full(n, MULTIROTOR_ACCEPTANCE_M if kind == "multirotor" else ACCEPTANCE_FLOOR_M)
    room = 0.5 * h_m.copy()
    if n > 1:
        room[:-1] = 0.5 * np.minimum(h_m[:-1], h_m[1:])
        if kind == "fixed_wing":
            u0, u1 = direction[:-1], direction[1:]
            turn = np.abs(np.arctan2(u0[:, 0] * u1[:, 1] - u0[:, 1] * u1[:, 0], (u0 * u1).sum(-1)))
            radius = turn_radius_m(np.maximum(airspeed_mps[:-1], airspeed_mps[1:]), envelope)
            want[:-1] = np.maximum(radius * np.tan(0.5 * turn), ACCEPTANCE_FLOOR_M)
    return np.minimum(want, room)


def _limit_rad(envelope: Envelope | None, name: str, airspeed_mps: np.ndarray) -> float | None:
    """The envelope's ``climb``/``descent`` limit at the strictest of the airspeeds (None: none)."""
    limit = getattr(envelope, name, None) if envelope is not None else None
    if limit is None:
        return None
    a = np.linspace(float(airspeed_mps.min()), float(airspeed_mps.max()), _GRID)
    return float(limit.angle_rad(a).min())


def climb_angle_rad(envelope: Envelope | None, airspeed_mps: np.ndarray) -> float:
    """The take-off climb-out angle: the climb limit at the strictest airspeed flown, else
    :data:`TAKEOFF_PITCH_DEG`."""
    limit = _limit_rad(envelope, "climb", airspeed_mps)
    return math.radians(TAKEOFF_PITCH_DEG) if limit is None else limit


def loiter_radius_m(envelope: Envelope | None, airspeed_mps: np.ndarray) -> float:
    """A loiter's radius: :data:`LOITER_MARGIN` times the tightest turn at the fastest airspeed
    flown, at least :data:`LOITER_RADIUS_MIN_M`."""
    return max(LOITER_MARGIN * float(turn_radius_m(np.array([airspeed_mps.max()]), envelope)[0]),
               LOITER_RADIUS_MIN_M)


def approach(envelope: Envelope | None, airspeed_mps: np.ndarray, height_m: float) -> Approach:
    """The landing of a fixed-wing arriving ``height_m`` above its landing ground at the airspeeds
    it flew: a loiter of :data:`LOITER_MARGIN` times its tightest turn (at least
    :data:`LOITER_RADIUS_MIN_M`) whose exit tangent leads :data:`APPROACH_RADII` radii back to the
    target down a glide of :data:`GLIDE_SLOPE_DEG` within the descent limit; it starts no higher
    than the arrival."""
    radius = loiter_radius_m(envelope, airspeed_mps)
    beyond = APPROACH_RADII * radius
    tangent = math.sqrt(beyond * beyond - radius * radius)
    slope = math.radians(GLIDE_SLOPE_DEG)
    limit = _limit_rad(envelope, "descent", airspeed_mps)
    slope = slope if limit is None else min(slope, limit)
    return Approach(radius, beyond, tangent, slope, min(tangent * math.tan(slope), height_m))
