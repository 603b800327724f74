"""The envelope on a path's segments and turns, batched: the ground speeds each segment can be
flown at, what it asks beyond the envelope, and the speed profile of a common arrival.

Per UAV the envelope is laid on a grid of ``G`` airspeeds from the lowest to the highest it may
command (:class:`VehicleParams`, built once per device and dtype). On a segment of horizontal
length ``h`` and slope ``s = dz / h`` under the wind ``w`` (``w_par`` along the leg, ``w_perp``
across), airspeed ``a`` gives the ground speed ``g(a)`` of eq. (V1) and the path angle through the
air ``gamma_a = asin(s g / a)``; the margin ``min(C(a) - gamma_a, D(a) + gamma_a)`` against the
steepest climb ``C`` and descent ``D``. The segment is flyable at the airspeeds of non-negative
margin; their ends (refined between grid points where the margin crosses zero) give its ground
speed range ``[g_lo, g_hi]``. A turn needs the lead ``R tan(dpsi / 2)`` on both legs, within half
the shorter. Equations and choices: ``docs/MODEL.md``, "Vehicle envelopes".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from .envelope import GRAVITY_MPS2, Envelope

__all__ = ["AIRSPEED_GRID", "FlownMargins", "Schedule", "SegmentSpeeds", "VehicleParams", "arrival_window",
           "envelope_depth", "flown_margins", "schedule", "segment_speeds", "speed_profile",
           "turn_lead_shortfall", "vehicle_params"]

#: Airspeeds per UAV the envelope is evaluated at (the range's ends included).
AIRSPEED_GRID = 17
#: Bisection steps of :func:`speed_profile` (the speed fraction to 2^-40).
PROFILE_STEPS = 40


class VehicleParams(NamedTuple):
    """The fleet's envelopes on one device and dtype, one row per UAV: ``airspeed_mps (U, G)``
    the grid of commandable airspeeds, ``climb_rad``/``descent_rad (U, G)`` the steepest path
    angles through the air there (positive), ``wind_mps (U, 2)`` (east, north), ``tan_bank (U,)``
    (``inf``: no bank limit), ``min_radius_m (U,)``, ``wind_speed_mps (U,)``."""

    airspeed_mps: Tensor
    climb_rad: Tensor
    descent_rad: Tensor
    wind_mps: Tensor
    tan_bank: Tensor
    min_radius_m: Tensor
    wind_speed_mps: Tensor

    @property
    def n_uavs(self) -> int:
        return self.airspeed_mps.shape[0]

    def to(self, device: torch.device | str, dtype: torch.dtype) -> VehicleParams:
        return VehicleParams(*(t.to(device=device, dtype=dtype) for t in self))

    def for_batch(self, uav: int | None = None, uav_dim: int = -1) -> VehicleParams:
        """The rows of UAV ``uav``, or every row with its UAV axis moved to the batch axis
        ``uav_dim`` (negative, counted within the batch dims), so that they broadcast against
        per-segment tensors ``(*batch, S)`` (with a grid axis ``(*batch, S, G)``)."""
        out = []
        for t in self:
            if uav is not None:
                t = t[uav]
            else:
                t = t.reshape(t.shape[:1] + (1,) * (-uav_dim - 1) + t.shape[1:])
            out.append(t)
        return VehicleParams(*out)


def vehicle_params(envelopes: Sequence[Envelope | None], v_min: float, v_max: float, *,
                   device: torch.device | str = "cpu", dtype: torch.dtype = torch.float64,
                   grid: int = AIRSPEED_GRID) -> VehicleParams:
    """Lay each UAV's envelope on ``grid`` airspeeds of its range ``[v_min, v_max]`` (within
    the envelope's own, :meth:`~.envelope.Envelope.airspeed_range`); None is the paper's vehicle,
    any speed of the range on any segment, in calm air."""
    rows = []
    for env in envelopes:
        env = Envelope() if env is None else env
        lo, hi = env.airspeed_range(v_min, v_max)
        a = np.linspace(lo, hi, grid)
        climb = env.climb.angle_rad(a) if env.climb is not None else np.full(grid, math.pi / 2)
        descent = env.descent.angle_rad(a) if env.descent is not None else np.full(grid, math.pi / 2)
        tan_bank = math.inf if env.max_bank_deg is None else math.tan(math.radians(env.max_bank_deg))
        rows.append((a, climb, descent, env.wind_mps, tan_bank, env.min_turn_radius_m or 0.0,
                     env.wind_speed_mps))
    cols = list(zip(*rows, strict=True))
    return VehicleParams(*(torch.tensor(np.array(c, dtype=np.float64), dtype=dtype, device=device)
                           for c in cols))


class SegmentSpeeds(NamedTuple):
    """Per segment ``(*batch, S)``: ``h_m`` horizontal length, ``g_lo``/``g_hi`` the slowest and
    fastest ground speed (horizontal, m/s) the envelope holds there, ``a_lo``/``a_hi`` their
    airspeeds, ``excess_rad`` how far the segment's path angle lies beyond the envelope at its
    best airspeed (0 where flyable; then ``g_lo = g_hi``) and ``margin_rad`` its best margin
    (the largest over the airspeeds; negative where not flyable)."""

    h_m: Tensor
    g_lo: Tensor
    g_hi: Tensor
    a_lo: Tensor
    a_hi: Tensor
    excess_rad: Tensor
    margin_rad: Tensor


def _legs(paths: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """``paths (*batch, P, 3)`` -> horizontal length ``h (*batch, S)``, slope ``dz / h`` and the
    unit horizontal direction ``(*batch, S, 2)``."""
    d = paths[..., 1:, :] - paths[..., :-1, :]
    h = torch.linalg.vector_norm(d[..., :2], dim=-1)
    tiny = torch.finfo(paths.dtype).tiny
    safe = h.clamp(min=tiny)
    return h, d[..., 2] / safe, d[..., :2] / safe.unsqueeze(-1)


def _ground_speed(a: Tensor, slope: Tensor, w_par: Tensor, w_perp: Tensor) -> tuple[Tensor, Tensor]:
    """Eq. (V1): the horizontal ground speed along a leg of slope ``s`` at airspeed ``a`` under the
    wind ``(w_par, w_perp)``, from ``a^2 = a_par^2 + w_perp^2 + (s g)^2``, ``g = a_par + w_par``;
    and whether the airspeed can hold the leg at all (a positive root, forward progress)."""
    s2 = slope * slope
    disc = (1.0 + s2) * (a * a - w_perp * w_perp) - s2 * w_par * w_par
    a_par = (torch.sqrt(disc.clamp(min=0.0)) - s2 * w_par) / (1.0 + s2)
    g = a_par + w_par
    return g, (disc >= 0) & (g > 0)


def segment_speeds(paths: Tensor, vp: VehicleParams) -> SegmentSpeeds:
    """The ground speed range of each segment of ``paths (*batch, P, 3)`` (metres) under the
    envelopes ``vp`` (already broadcasting against ``(*batch,)``: :meth:`VehicleParams.for_batch`)."""
    h, slope, u = _legs(paths)
    w = vp.wind_mps.unsqueeze(-2)  # (*b, 1, 2)
    w_par = (u * w).sum(-1)
    w_perp = (u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]).abs()
    a = vp.airspeed_mps.unsqueeze(-2)  # (*b, 1, G)
    args = (slope.unsqueeze(-1), w_par.unsqueeze(-1), w_perp.unsqueeze(-1))
    g, holds = _ground_speed(a, *args)
    gamma = torch.asin((args[0] * g / a).clamp(-1.0, 1.0))
    margin = torch.minimum(vp.climb_rad.unsqueeze(-2) - gamma, vp.descent_rad.unsqueeze(-2) + gamma)
    margin = torch.where(holds, margin, -math.pi)  # a scalar: no tensor made from host data
    a_lo, a_hi, best = _flyable_ends(a.expand_as(margin), margin)
    g_lo, _ = _ground_speed(a_lo.unsqueeze(-1), *args)
    g_hi, _ = _ground_speed(a_hi.unsqueeze(-1), *args)
    return SegmentSpeeds(h, g_lo.squeeze(-1), g_hi.squeeze(-1), a_lo, a_hi, (-best).clamp(min=0.0),
                         best)


def _flyable_ends(a: Tensor, margin: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The lowest and highest airspeed of non-negative ``margin`` over the grid axis (the zero
    crossing interpolated between grid points); where none is, both at the best margin."""
    ok = margin >= 0
    g = margin.shape[-1]
    best, j_best = margin.max(-1)
    first = ok.to(torch.uint8).argmax(-1)
    last = g - 1 - ok.flip(-1).to(torch.uint8).argmax(-1)

    def crossing(j: Tensor, step: int) -> Tensor:
        # between grid point j (flyable) and j - step (not): where the margin is 0, linearly
        j = j.unsqueeze(-1)
        k = (j - step).clamp(0, g - 1)
        aj, ak = a.gather(-1, j), a.gather(-1, k)
        mj, mk = margin.gather(-1, j), margin.gather(-1, k)
        inside = (k == j) | (mk >= 0)
        frac = mj / (mj - mk).clamp(min=torch.finfo(a.dtype).tiny)
        return torch.where(inside, aj, aj + (ak - aj) * frac).squeeze(-1)

    a_best = a.gather(-1, j_best.unsqueeze(-1)).squeeze(-1)
    any_ok = ok.any(-1)
    a_lo = torch.where(any_ok, crossing(first, 1), a_best)
    a_hi = torch.where(any_ok, crossing(last, -1), a_best)
    return a_lo, a_hi, best


def turn_lead_shortfall(paths: Tensor, speeds: SegmentSpeeds, vp: VehicleParams) -> Tensor:
    """At each interior point ``(*batch, P - 2)``: how far (metres) the lead of the tightest
    turn at the faster adjacent leg's top airspeed, ``R tan(dpsi / 2)`` with ``R`` from
    :meth:`~.envelope.Envelope.turn_radius_m`, exceeds half the shorter adjacent leg (0 if it fits)."""
    _, _, u = _legs(paths)
    cross = u[..., :-1, 0] * u[..., 1:, 1] - u[..., :-1, 1] * u[..., 1:, 0]
    dot = (u[..., :-1, :] * u[..., 1:, :]).sum(-1)
    turn = torch.atan2(cross, dot).abs()
    v = torch.maximum(speeds.a_hi[..., :-1], speeds.a_hi[..., 1:]) + vp.wind_speed_mps.unsqueeze(-1)
    radius = torch.maximum(v * v / (GRAVITY_MPS2 * vp.tan_bank.unsqueeze(-1)),
                           vp.min_radius_m.unsqueeze(-1))
    room = 0.5 * torch.minimum(speeds.h_m[..., :-1], speeds.h_m[..., 1:])
    return (radius * torch.tan(0.5 * turn) - room).clamp(min=0.0)


def envelope_depth(paths: Tensor, vp: VehicleParams) -> tuple[Tensor, SegmentSpeeds]:
    """The envelope penalty's depth ``(*batch,)``, metres: the height each segment climbs or
    descends beyond its limit (``h * excess``) plus each turn's lead shortfall; and the
    segments' speeds."""
    speeds = segment_speeds(paths, vp)
    depth = (speeds.h_m * speeds.excess_rad).sum(-1)
    if paths.shape[-2] > 2:
        depth = depth + turn_lead_shortfall(paths, speeds, vp).sum(-1)
    return depth, speeds


def arrival_window(speeds: SegmentSpeeds) -> tuple[Tensor, Tensor]:
    """The earliest and latest arrival ``(*batch,)``, seconds: every segment at its fastest and
    at its slowest ground speed (eq. 11 with a speed per segment)."""
    return ((speeds.h_m / speeds.g_hi).sum(-1), (speeds.h_m / speeds.g_lo).sum(-1))


def speed_profile(speeds: SegmentSpeeds, arrival_s: Tensor) -> Tensor:
    """The ground speed of each segment ``(*batch, S)`` that arrives at ``arrival_s (*batch,)``:
    every segment at the same fraction ``f`` of its range, ``g_lo + f (g_hi - g_lo)``, ``f`` found
    by bisection (clamped to [0, 1] outside the window)."""
    lo = torch.zeros_like(arrival_s)
    hi = torch.ones_like(arrival_s)
    span = speeds.g_hi - speeds.g_lo
    for _ in range(PROFILE_STEPS):
        mid = 0.5 * (lo + hi)
        t = (speeds.h_m / (speeds.g_lo + mid.unsqueeze(-1) * span)).sum(-1)
        late = t > arrival_s  # too slow: go faster
        lo, hi = torch.where(late, mid, lo), torch.where(late, hi, mid)
    f = 0.5 * (lo + hi)
    return speeds.g_lo + f.unsqueeze(-1) * span


class Schedule(NamedTuple):
    """How a fleet flies its paths to one common arrival: per UAV and segment ``(U, S)`` the
    commanded ``ground_speed_mps`` (horizontal) and ``leg_time_s``; per UAV ``(U,)`` the window
    ``t_early_s``/``t_late_s``; ``arrival_s`` the common arrival (the middle of the windows'
    intersection, or its late end where they do not meet) and whether they meet, ``common``."""

    ground_speed_mps: Tensor
    leg_time_s: Tensor
    t_early_s: Tensor
    t_late_s: Tensor
    arrival_s: float
    common: bool


def schedule(paths: Tensor, vp: VehicleParams, arrival_s: float | None = None) -> Schedule:
    """The :class:`Schedule` of a fleet's paths ``(U, P, 3)`` (metres) under ``vp``: the speed
    profile of :func:`speed_profile` to ``arrival_s`` (default: the middle of the intersection of
    the arrival windows). Without limits (calm air, the paper's vehicle) every UAV flies one 3-D
    speed, ``L_u / arrival``, whose horizontal part is each segment's ground speed."""
    speeds = segment_speeds(paths, vp.for_batch())
    early, late = arrival_window(speeds)
    t_lo, t_hi = float(early.max()), float(late.min())
    common = t_lo <= t_hi
    if arrival_s is None:
        arrival_s = 0.5 * (t_lo + t_hi) if common else t_lo
    g = speed_profile(speeds, torch.full_like(early, float(arrival_s)))
    return Schedule(g, speeds.h_m / g, early, late, float(arrival_s), common)


class FlownMargins(NamedTuple):
    """One UAV's envelope at the speeds it flies: per segment ``(S,)`` the ``airspeed_mps``, the
    path angle through the air ``gamma_rad`` and its margin ``angle_margin_rad`` against the
    steepest climb and descent there (negative: beyond); per interior point ``(P - 2,)``
    ``turn_margin_m``, half the shorter adjacent leg less the turn's lead ``R tan(dpsi / 2)``."""

    airspeed_mps: Tensor
    gamma_rad: Tensor
    angle_margin_rad: Tensor
    turn_margin_m: Tensor


def flown_margins(path: Tensor, env: Envelope | None, ground_speed_mps: Tensor) -> FlownMargins:
    """The :class:`FlownMargins` of ``path (P, 3)`` (metres) flown at the horizontal ground speeds
    ``ground_speed_mps (S,)`` under ``env`` (None: no limit, calm air): the airspeed of eq. (V1)
    solved for ``a``, ``a^2 = (g - w_par)^2 + w_perp^2 + (s g)^2``, and the limits read from the
    envelope's own tables at it (not the grid of :class:`VehicleParams`). On the CPU, in float64:
    the dense check's, one UAV at a time."""
    env = Envelope() if env is None else env
    path = path.to(torch.float64)
    h, slope, u = _legs(path)
    g = ground_speed_mps.to(path)
    w = path.new_tensor(env.wind_mps)
    w_par = (u * w).sum(-1)
    w_perp = u[:, 0] * w[1] - u[:, 1] * w[0]
    a = torch.sqrt((g - w_par) ** 2 + w_perp ** 2 + (slope * g) ** 2)
    gamma = torch.asin((slope * g / a).clamp(-1.0, 1.0))
    grid = a.numpy()
    margin = torch.full_like(a, math.inf)
    if env.climb is not None:
        margin = torch.minimum(margin, torch.from_numpy(env.climb.angle_rad(grid)) - gamma)
    if env.descent is not None:
        margin = torch.minimum(margin, torch.from_numpy(env.descent.angle_rad(grid)) + gamma)
    turns = torch.full((max(path.shape[0] - 2, 0),), math.inf, dtype=torch.float64)
    if path.shape[0] > 2 and (env.max_bank_deg is not None or env.min_turn_radius_m is not None):
        cross = u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0]
        dpsi = torch.atan2(cross, (u[:-1] * u[1:]).sum(-1)).abs()
        fast = torch.maximum(a[:-1], a[1:])
        radius = torch.tensor([env.turn_radius_m(float(v)) for v in fast], dtype=torch.float64)
        turns = 0.5 * torch.minimum(h[:-1], h[1:]) - radius * torch.tan(0.5 * dpsi)
    return FlownMargins(a, gamma, margin, turns)
