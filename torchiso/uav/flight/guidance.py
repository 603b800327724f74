"""The autopilot of the flight simulation: leg tracking, altitude and speed laws, batched.

Lateral: ArduPilot's L1 law. With ``L1 = zeta T V / pi`` (period ``T``, damping ``zeta``, ground
speed ``V``), the angle ``eta = asin(e / L1) + chi`` from the ground velocity to the L1 point
(cross-track ``e`` and track angle error ``chi``, left positive), the lateral acceleration
``a = -4 zeta^2 V^2 sin(eta) / L1`` (``|eta| <= 1.5 rad``), flown as the bank ``atan(a / g)``.
The next leg starts ahead of the corner, ``R tan(dpsi / 2)`` before it, ``R = V^2 / (g tan
phi_max)`` (at least the radius floor). Vertical: the climb rate ``s V_par + k_h (z_ref - z)``
(leg slope ``s``, ``z_ref`` the leg's altitude abeam) as the path angle through the air, within
``[-D(v), C(v)]`` where the airspeed is at its limit and a pitch limit away from it (a dive that
gains speed, a zoom that loses it). Speed: the plan's horizontal ground speed of the leg through
the steady wind (the triangle of eq. V1) plus a PI term on the ground speed error, airspeed in
``[v_low, v_high]``; a multirotor slows before a corner to what its acceleration turns.
``docs/MODEL.md``, "Flight simulation".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor

from ..vehicle.envelope import GRAVITY_MPS2
from .pointmass import Airframe, State, at_airspeed

__all__ = ["DEFAULT_GAINS", "Gains", "LegView", "commands", "leg_table", "view"]


class Gains(NamedTuple):
    """Autopilot settings: L1 period (s) and damping, altitude gain ``k_h`` (1/s), ground speed
    gains ``k_g`` and ``k_i`` (1/s; its integral within a limit, m/s), pitch limits (degrees)
    away from the airspeed limits and the airspeed margin (m/s) over which they give way to the
    envelope's."""

    l1_period_s: float = 17.0
    l1_damping: float = 0.75
    altitude_gain: float = 0.2
    speed_gain: float = 0.5
    speed_integral_gain: float = 0.05
    speed_integral_limit_mps: float = 5.0
    dive_deg: float = 25.0
    zoom_deg: float = 20.0
    speed_margin_mps: float = 1.0


#: The settings the simulation flies with unless told otherwise.
DEFAULT_GAINS = Gains()

#: Columns of :func:`leg_table`.
_A, _B, _U, _H, _SLOPE, _SPEED, _TAN_HALF, _COS_TURN = slice(0, 3), slice(3, 6), slice(6, 8), 8, 9, 10, 11, 12


def leg_table(paths: Tensor, ground_speed_mps: Tensor) -> Tensor:
    """Per UAV and leg ``(U, S, 13)``: the leg's ends ``A``, ``B`` (3 each), unit horizontal
    direction (2), horizontal length, slope, commanded ground speed, ``tan`` of half the turn at
    ``B`` and its cosine (0 and 1 on the last leg)."""
    a, b = paths[:, :-1], paths[:, 1:]
    d = b - a
    h = torch.linalg.vector_norm(d[..., :2], dim=-1)
    safe = h.clamp(min=torch.finfo(paths.dtype).tiny)
    u = d[..., :2] / safe.unsqueeze(-1)
    cross = u[:, :-1, 0] * u[:, 1:, 1] - u[:, :-1, 1] * u[:, 1:, 0]
    dot = (u[:, :-1] * u[:, 1:]).sum(-1)
    turn = torch.atan2(cross, dot).abs()
    turn = torch.cat([turn, turn.new_zeros(turn.shape[0], 1)], -1)
    return torch.cat([a, b, u, h.unsqueeze(-1), (d[..., 2] / safe).unsqueeze(-1),
                      ground_speed_mps.unsqueeze(-1), torch.tan(0.5 * turn).unsqueeze(-1),
                      torch.cos(turn).unsqueeze(-1)], -1)


class LegView(NamedTuple):
    """Each aircraft's current leg ``(K, U, 13)`` (the columns of :func:`leg_table`)."""

    leg: Tensor

    def along_cross(self, position_m: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Along-track distance from ``A``, cross-track error (left positive) and the altitude
        error ``z - z_ref`` of positions ``(K, U, 3)``, metres."""
        leg = self.leg
        r = position_m[..., :2] - leg[..., 0:2]
        u = leg[..., _U]
        along = (r * u).sum(-1)
        cross = u[..., 0] * r[..., 1] - u[..., 1] * r[..., 0]
        h = leg[..., _H]
        z_ref = leg[..., 2] + leg[..., _SLOPE] * torch.minimum(along.clamp(min=0.0), h)
        return along, cross, position_m[..., 2] - z_ref

    def offset_m(self, position_m: Tensor, beyond: bool = False) -> Tensor:
        """The horizontal distance ``(K, U)`` of positions ``(K, U, 3)`` from the leg (the
        segment, or with ``beyond`` the segment extended past its end), metres."""
        leg = self.leg
        r = position_m[..., :2] - leg[..., 0:2]
        u = leg[..., _U]
        along = (r * u).sum(-1).clamp(min=0.0)
        if not beyond:
            along = torch.minimum(along, leg[..., _H])
        return torch.linalg.vector_norm(r - along.unsqueeze(-1) * u, dim=-1)

    @property
    def length_m(self) -> Tensor:
        return self.leg[..., _H]

    def turn_lead_m(self, ground_speed_mps: Tensor, frame: Airframe) -> Tensor:
        """How far before the corner the next leg starts ``(K, U)``, metres."""
        radius = torch.maximum(ground_speed_mps ** 2 / (GRAVITY_MPS2 * frame.tan_bank), frame.min_radius_m)
        return torch.minimum(radius * self.leg[..., _TAN_HALF], 0.5 * self.length_m)


def view(table: Tensor, leg: Tensor) -> LegView:
    """The current leg of every aircraft: ``table (U, S, C)`` at ``leg (K, U)``."""
    uav = torch.arange(table.shape[0], device=table.device)
    return LegView(table[uav, leg])


def commands(v: LegView, state: State, ground_mps: Tensor, wind_mps: Tensor, steady_mps: Tensor,
             frame: Airframe, gains: Gains, speed_integral: Tensor,
             dt_s: float) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """The autopilot's commands ``(K, U)``: lateral acceleration (m/s^2, left positive), path
    angle through the air (rad), airspeed (m/s); the along-track distance left on the leg
    (metres) and the ground speed error's integral ``speed_integral`` one step on (m/s).
    ``ground_mps``, ``wind_mps (K, U, 3)`` the ground velocity and the wind, ``steady_mps
    (K, U, 2)`` the wind the autopilot knows (its estimate: the steady part)."""
    leg = v.leg
    along, cross, z_err = v.along_cross(state.position_m)
    u = leg[..., _U]
    g_h = ground_mps[..., :2]
    speed = torch.linalg.vector_norm(g_h, dim=-1).clamp(min=0.5)
    # L1 lateral law
    l1 = gains.l1_damping * gains.l1_period_s * speed / math.pi
    chi = torch.atan2(u[..., 0] * g_h[..., 1] - u[..., 1] * g_h[..., 0], (u * g_h).sum(-1))
    eta = (torch.asin((cross / l1).clamp(-1.0, 1.0)) + chi).clamp(-1.5, 1.5)
    lateral = -4.0 * gains.l1_damping ** 2 * speed ** 2 * torch.sin(eta) / l1
    # speed: the plan's ground speed, a multirotor slowing before its corner
    remaining = v.length_m - along
    g_cmd = leg[..., _SPEED]
    corner = (g_cmd * (0.5 + 0.5 * leg[..., _COS_TURN])).clamp(min=1.0)
    braking = torch.sqrt(corner ** 2 + 2.0 * frame.accel_mps2.clamp(max=1e6) * remaining.clamp(min=0.0))
    g_cmd = torch.where(frame.fixed_wing, g_cmd, torch.minimum(g_cmd, braking))
    along_speed = (g_h * u).sum(-1)
    slope = leg[..., _SLOPE]
    w_par = (steady_mps * u).sum(-1)
    w_perp = u[..., 0] * steady_mps[..., 1] - u[..., 1] * steady_mps[..., 0]
    feed = torch.sqrt((g_cmd - w_par) ** 2 + w_perp ** 2 + (slope * g_cmd) ** 2)
    error = g_cmd - speed
    va = state.airspeed_mps.clamp(min=0.5)
    climb = at_airspeed(frame.climb_rad, frame, va)
    descent = at_airspeed(frame.descent_rad, frame, va)
    limit = gains.speed_integral_limit_mps
    unclipped = feed + gains.speed_gain * error + speed_integral
    # the integral holds while the speed cannot follow (as an autopilot's throttle integrator
    # stops at saturation): at idle in a dive steeper than the glide, at full power in a climb
    # steeper than power holds, or with the command at an airspeed limit. Winding on, it would
    # fly the aircraft slow after a dive to make up the time gained, which an autopilot does not
    idle = frame.fixed_wing & (state.gamma_rad < -descent)
    full = frame.fixed_wing & (state.gamma_rad > climb)
    hold = (((error < 0) & (idle | (unclipped <= frame.lowest_mps)))
            | ((error > 0) & (full | (unclipped >= frame.highest_mps))))
    speed_integral = torch.where(
        hold, speed_integral,
        (speed_integral + gains.speed_integral_gain * error * dt_s).clamp(-limit, limit))
    airspeed_cmd = feed + gains.speed_gain * error + speed_integral
    airspeed_cmd = torch.minimum(torch.maximum(airspeed_cmd, frame.lowest_mps), frame.highest_mps)
    # altitude: the leg's climb rate plus the altitude error's, as a path angle through the air
    climb_rate = slope * along_speed - gains.altitude_gain * z_err - wind_mps[..., 2]
    gamma_cmd = torch.asin((climb_rate / va).clamp(-1.0, 1.0))
    margin = gains.speed_margin_mps
    # away from the airspeed limits a fixed-wing trades speed for height; at them it cannot
    below_top = ((frame.highest_mps - va) / margin).clamp(0.0, 1.0)
    above_low = ((va - frame.lowest_mps) / margin).clamp(0.0, 1.0)
    dive = torch.maximum(descent, descent.new_tensor(math.radians(gains.dive_deg)))
    zoom = torch.maximum(climb, climb.new_tensor(math.radians(gains.zoom_deg)))
    low = torch.where(frame.fixed_wing, descent + (dive - descent) * below_top, descent)
    high = torch.where(frame.fixed_wing, climb + (zoom - climb) * above_low, climb)
    gamma_cmd = torch.maximum(torch.minimum(gamma_cmd, high), -low)
    return lateral, gamma_cmd, airspeed_cmd, remaining, speed_integral
