"""The aircraft the JSBSim runner flies and the autopilot gains of each.

``etrainer25`` is torchiso's own small electric fixed-wing (its XML, engine and propeller under
``aircraft/etrainer25/``, the sources of its numbers in the README there); ``c172x`` is the Cessna
172 that ships with the ``jsbsim`` wheel. Each entry gives the JSBSim root holding the aircraft,
the speeds the airframe flies, and the gains of the one control law of
:mod:`~torchiso.uav.flight.jsbsim.autopilot` (docs/MODEL.md, "Flying a mission in JSBSim").
Gains are per unit of JSBSim's normalised commands (``fcs/*-cmd-norm`` in [-1, 1], throttle in
[0, 1]) per radian, radian per second or metre per second of error.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

__all__ = ["AIRCRAFT", "Aircraft", "Gains", "aircraft_root"]


@dataclass(frozen=True)
class Gains:
    """The autopilot's gains and limits for one airframe."""

    l1_period_s: float = 17.0
    l1_damping: float = 0.75
    bank_limit_rad: float = 0.5236  # 30 degrees
    bank_kp: float = 1.5            # aileron per rad of bank error
    bank_ki: float = 0.1
    roll_rate_kd: float = 0.05      # aileron per rad/s of roll rate
    aileron_sign: float = 1.0       # +1 when a positive aileron command rolls right
    yaw_beta_k: float = 0.0         # rudder per rad of sideslip (turn coordination)
    height_gain_per_s: float = 0.25  # flight-path angle per (altitude error / speed)
    gamma_limit_rad: float = 0.26   # 15 degrees
    gamma_ki: float = 0.3           # pitch offset per rad s of flight-path angle error
    pitch_kp: float = 1.5           # elevator per rad of pitch error
    pitch_ki: float = 0.5
    pitch_rate_kd: float = 0.2      # elevator per rad/s of pitch rate
    speed_kp: float = 0.15          # throttle per m/s of ground speed error
    speed_ki: float = 0.03
    throttle_trim: float = 0.4      # throttle before the integrator has settled


@dataclass(frozen=True)
class Aircraft:
    """A JSBSim model and its flying figures: ``stall_mps`` (clean, sea level, for the airspeed
    floor at ``floor_factor`` times it) and the speeds it is meant to fly."""

    name: str
    root: str  # "package": aircraft/ beside this module; "wheel": the jsbsim wheel's own
    stall_mps: float
    speed_range_mps: tuple[float, float]
    gains: Gains
    floor_factor: float = 1.25
    run_in_s: float = 30.0

    @property
    def min_airspeed_mps(self) -> float:
        return self.floor_factor * self.stall_mps


AIRCRAFT: dict[str, Aircraft] = {
    "etrainer25": Aircraft(
        "etrainer25", "package", stall_mps=9.2, speed_range_mps=(12.0, 18.0),
        gains=Gains(bank_kp=2.0),
    ),
    # the C172's clean stall is 48 kt (24.7 m/s, Cessna 172P information manual)
    "c172x": Aircraft(
        "c172x", "wheel", stall_mps=24.7, speed_range_mps=(40.0, 60.0),
        gains=Gains(l1_period_s=20.0, bank_kp=1.2, bank_ki=0.05, roll_rate_kd=0.1, pitch_kp=4.0,
                    pitch_ki=1.0, pitch_rate_kd=1.5, speed_kp=0.1, speed_ki=0.02, throttle_trim=0.6,
                    height_gain_per_s=0.3, gamma_limit_rad=0.14),
    ),
}


def aircraft_root(aircraft: Aircraft) -> Path:
    """The JSBSim root directory (holding ``aircraft/<name>/``) of ``aircraft``."""
    if aircraft.root == "package":
        return Path(str(resources.files(__package__)))
    import jsbsim

    return Path(jsbsim.get_default_root_dir())
