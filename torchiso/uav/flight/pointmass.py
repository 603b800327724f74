"""The point-mass aircraft of the flight simulation, one row per UAV, batched over ``(K, U)``.

State: position ``p``, airspeed ``v``, air heading ``psi`` (from east, counter-clockwise), path
angle through the air ``gamma`` and bank ``phi``. Air velocity ``v (cos g cos psi, cos g sin psi,
sin g)``; ground velocity = air velocity + wind. First-order responses to the commands:
``phi' = (phi_c - phi) / tau_phi`` (``|phi_c| <= phi_max``), ``psi' = g tan(phi) / v`` (at most
``v / R_min``), ``gamma' = (gamma_c - gamma) / tau_gamma``, ``v' = (v_c - v) / tau_v`` within the
energy bounds of a fixed-wing, ``-g (sin D(v) + sin gamma) <= v' <= g (sin C(v) - sin gamma)``:
``C(v)`` (full power) and ``D(v)`` (idle) are the steepest climb and descent at constant airspeed
(the envelope's limits), so a path steeper than ``D`` gains speed. A multirotor turns and changes
speed within one acceleration limit (``tan(phi_max) = a_max / g``) and may slow to a hover.
Vehicles without an envelope (the paper's) fly ``[v_min, v_max]`` with the defaults below.
Equations and choices: ``docs/MODEL.md``, "Flight simulation".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import Tensor

from ..vehicle.envelope import GRAVITY_MPS2, Envelope
from ..vehicle.segments import vehicle_params

__all__ = ["DEFAULT_BANK_DEG", "DEFAULT_PATH_ANGLE_DEG", "Airframe", "State", "airframes", "at_airspeed",
           "step"]

#: Bank limit of a fixed-wing whose envelope gives no turn limit, degrees.
DEFAULT_BANK_DEG = 30.0
#: Steepest climb and descent at constant airspeed where the envelope gives none, degrees.
DEFAULT_PATH_ANGLE_DEG = 15.0
#: Acceleration limit of a multirotor (horizontal turns and speed changes), m/s^2.
MULTIROTOR_ACCEL_MPS2 = 3.0
#: Response times, s: bank, path angle, airspeed (fixed-wing; a multirotor's bank is 4x faster).
TAU_BANK_S, TAU_GAMMA_S, TAU_SPEED_S = 0.5, 1.0, 2.0
#: Airspeeds at which the energy bounds are laid out per UAV.
GRID = 17


class Airframe(NamedTuple):
    """The fleet's aircraft on one device and dtype, one row per UAV: ``fixed_wing (U,)`` bool,
    the airspeed grid ``airspeed_mps (U, G)`` from the lowest to the highest airspeed flown and
    ``climb_rad``/``descent_rad (U, G)`` there (positive), ``tan_bank (U,)`` (the bank limit; a
    multirotor's acceleration limit over g), ``min_radius_m (U,)`` (0: none), ``accel_mps2 (U,)``
    (a multirotor's speed change limit; ``inf`` for a fixed-wing, bounded by energy instead)."""

    fixed_wing: Tensor
    airspeed_mps: Tensor
    climb_rad: Tensor
    descent_rad: Tensor
    tan_bank: Tensor
    min_radius_m: Tensor
    accel_mps2: Tensor

    @property
    def lowest_mps(self) -> Tensor:
        return self.airspeed_mps[:, 0]

    @property
    def highest_mps(self) -> Tensor:
        return self.airspeed_mps[:, -1]

    def select(self, uavs: Sequence[int] | Tensor) -> Airframe:
        """The rows of ``uavs``."""
        return Airframe(*(t[torch.as_tensor(uavs, device=t.device)] for t in self))


def airframes(envelopes: Sequence[Envelope | None], v_min: float, v_max: float, *,
              device: torch.device | str = "cpu", dtype: torch.dtype = torch.float64) -> Airframe:
    """The :class:`Airframe` of each UAV's envelope (None: the paper's vehicle, a fixed-wing
    flying ``[v_min, v_max]``). The airspeeds flown run from the envelope's lowest safe airspeed
    (else ``v_min``; 0 for a multirotor) to its maximum (else ``v_max``); a limit it does not give
    takes :data:`DEFAULT_BANK_DEG` / :data:`DEFAULT_PATH_ANGLE_DEG`."""
    rows = []
    default_angle = math.radians(DEFAULT_PATH_ANGLE_DEG)
    for env in envelopes:
        env = Envelope() if env is None else env
        fixed = env.kind == "fixed_wing"
        low = env.lowest_airspeed_mps
        low = (v_min if fixed else 0.0) if low is None else low
        high = env.max_airspeed_mps or max(v_max, low + 1.0)
        # the envelope's angles on the airspeeds flown (its own grid over [low, high])
        vp = vehicle_params([env], max(low, 1e-3), high, grid=GRID)
        climb, descent = (torch.where(t[0] >= math.pi / 2, default_angle, t[0])
                          for t in (vp.climb_rad, vp.descent_rad))
        airspeed = torch.linspace(low, high, GRID, dtype=torch.float64)
        if fixed:
            bank = env.max_bank_deg
            if bank is None:
                bank = 60.0 if env.min_turn_radius_m else DEFAULT_BANK_DEG
            tan_bank, accel = math.tan(math.radians(bank)), math.inf
        else:
            tan_bank, accel = MULTIROTOR_ACCEL_MPS2 / GRAVITY_MPS2, MULTIROTOR_ACCEL_MPS2
        rows.append((fixed, airspeed, climb, descent, tan_bank, env.min_turn_radius_m or 0.0, accel))
    cols = list(zip(*rows, strict=True))
    return Airframe(
        torch.tensor(cols[0], dtype=torch.bool, device=device),
        *(torch.stack(c).to(device=device, dtype=dtype) for c in cols[1:4]),
        *(torch.tensor(c, dtype=dtype, device=device) for c in cols[4:]))


def at_airspeed(table: Tensor, frame: Airframe, v: Tensor) -> Tensor:
    """``table (U, G)`` on the airspeed grid, linear in ``v (K, U)`` (constant beyond its ends)."""
    lo, hi = frame.lowest_mps, frame.highest_mps
    g = table.shape[-1]
    pos = ((v - lo) / (hi - lo) * (g - 1)).clamp(0.0, g - 1)
    i = pos.floor().clamp(max=g - 2).long()
    frac = pos - i
    expanded = table.expand(v.shape[0], -1, -1)
    a = expanded.gather(-1, i.unsqueeze(-1)).squeeze(-1)
    b = expanded.gather(-1, (i + 1).unsqueeze(-1)).squeeze(-1)
    return a + frac * (b - a)


class State(NamedTuple):
    """The aircraft of every draw and UAV, ``(K, U)`` (position ``(K, U, 3)``, metres)."""

    position_m: Tensor
    airspeed_mps: Tensor
    heading_rad: Tensor
    gamma_rad: Tensor
    bank_rad: Tensor

    def air_velocity(self) -> Tensor:
        """``(K, U, 3)`` m/s."""
        v, g = self.airspeed_mps, self.gamma_rad
        horizontal = v * torch.cos(g)
        return torch.stack([horizontal * torch.cos(self.heading_rad),
                            horizontal * torch.sin(self.heading_rad), v * torch.sin(g)], -1)


def step(state: State, frame: Airframe, lateral_accel_mps2: Tensor, gamma_cmd_rad: Tensor,
         airspeed_cmd_mps: Tensor, wind_mps: Tensor, dt_s: float) -> tuple[State, Tensor]:
    """One step of ``dt_s`` under the commands ``(K, U)`` and the wind ``(K, U, 3)``: the next
    state and the ground velocity flown ``(K, U, 3)``. ``gamma_cmd_rad`` is taken as given (the
    guidance keeps it within the envelope)."""
    v = state.airspeed_mps
    fixed = frame.fixed_wing
    tau_bank = torch.where(fixed, TAU_BANK_S, 0.25 * TAU_BANK_S).to(v.dtype)
    max_bank = torch.atan(frame.tan_bank)
    bank_cmd = torch.atan(lateral_accel_mps2 / GRAVITY_MPS2)
    bank_cmd = torch.maximum(torch.minimum(bank_cmd, max_bank), -max_bank)
    bank = state.bank_rad + (bank_cmd - state.bank_rad) * (dt_s / tau_bank).clamp(max=1.0)
    moving = v.clamp(min=0.5)
    # the turn rate of the bank, capped by the radius floor (v / R_min; none where R_min = 0)
    rate = GRAVITY_MPS2 * torch.tan(bank) / moving
    cap = moving / frame.min_radius_m
    rate = torch.maximum(torch.minimum(rate, cap), -cap)
    heading = state.heading_rad + rate * dt_s
    gamma = state.gamma_rad + (gamma_cmd_rad - state.gamma_rad) * min(dt_s / TAU_GAMMA_S, 1.0)
    # the speed loop within what power gives: a fixed-wing's energy bounds, a multirotor's accel
    sin_g = torch.sin(gamma)
    up = GRAVITY_MPS2 * (torch.sin(at_airspeed(frame.climb_rad, frame, v)) - sin_g)
    down = -GRAVITY_MPS2 * (torch.sin(at_airspeed(frame.descent_rad, frame, v)) + sin_g)
    up = torch.where(fixed, up, frame.accel_mps2)
    down = torch.where(fixed, down, -frame.accel_mps2)
    accel = (airspeed_cmd_mps - v) / TAU_SPEED_S
    accel = torch.maximum(torch.minimum(accel, up), down)
    airspeed = (v + accel * dt_s).clamp(min=0.0)
    new = State(state.position_m, airspeed, heading, gamma, bank)
    ground = new.air_velocity() + wind_mps
    return new._replace(position_m=state.position_m + ground * dt_s), ground
