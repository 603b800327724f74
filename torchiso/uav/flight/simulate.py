"""The batched flight simulation: every UAV of a plan and ``K`` wind draws as one tensor
``(K, U, ...)``, integrated with a fixed step (explicit Euler on :mod:`.pointmass` under
:mod:`.guidance`, in the wind of :mod:`.wind`), on any device and in float32 or float64.

A UAV has arrived when it crosses the line through its last waypoint square to the last leg (the
arrival interpolated within the step). Until then each step updates, per draw and UAV, the largest
cross-track error (distance from the planned path: the nearer of the current leg, extended past
its end, and the one before) and altitude error (against the current leg), the lowest clearance
over the scenario's ground (``Surface.height``), the deepest entry into a no-fly zone
(:meth:`~torchiso.uav.zones.ZoneSet.penetration`) and the lowest and highest airspeed. The loop
ends when every aircraft has arrived (read every ``check_every`` steps, one host sync each) or at
``max_time_s``. The fleet's arrival spread is ``max - min`` over the UAVs of a draw; its
distribution over the draws is the summary's. A flight may start from a :class:`Start` (the
aircraft where another flight left them, :attr:`FlightResult.end`) and run for a set time: how a
mission flies one stretch after another. ``docs/MODEL.md``, "Flight simulation".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch
from torch import Tensor

from ..ground.protocol import Surface
from ..vehicle.envelope import Envelope
from ..vehicle.segments import schedule, vehicle_params
from ..zones import ZoneSet
from .guidance import DEFAULT_GAINS, Gains, commands, leg_table, view
from .pointmass import Airframe, State, airframes, step
from .wind import Gusts

__all__ = ["DT_RANGE_S", "FlightResult", "Start", "fly_plan", "format_flight", "simulate"]

#: The steps allowed, s (100 Hz to 10 Hz).
DT_RANGE_S = (0.01, 0.1)


class Start(NamedTuple):
    """Where a flight begins ``(K, U)``: the aircraft's ``state``, the ``leg`` each flies and its
    ground speed integral ``integral_mps``."""

    state: State
    leg: Tensor
    integral_mps: Tensor


@dataclass(frozen=True)
class FlightResult:
    """What ``K`` draws of a fleet's flight gave, per draw and UAV ``(K, U)``: ``arrival_s``
    (NaN where it did not arrive), ``max_cross_track_m``, ``max_altitude_error_m``,
    ``min_clearance_m`` (above the ground), ``zone_depth_m`` (deepest no-fly zone entry, 0
    outside), ``min_airspeed_mps``, ``max_airspeed_mps``; ``planned_arrival_s`` the plan's common
    arrival; ``times_s (T,)`` and ``track_m (T, R, U, 3)`` the positions of the first ``R`` draws
    where recorded (else None); ``dt_s``, ``steps`` flown; ``end`` the aircraft after the last step."""

    arrival_s: Tensor
    max_cross_track_m: Tensor
    max_altitude_error_m: Tensor
    min_clearance_m: Tensor
    zone_depth_m: Tensor
    min_airspeed_mps: Tensor
    max_airspeed_mps: Tensor
    planned_arrival_s: float
    dt_s: float
    steps: int
    times_s: Tensor | None = None
    track_m: Tensor | None = None
    end: Start | None = None

    @property
    def arrived(self) -> Tensor:
        return ~torch.isnan(self.arrival_s)

    @property
    def zone_entered(self) -> Tensor:
        return self.zone_depth_m > 0

    @property
    def spread_s(self) -> Tensor:
        """``(K,)`` the spread of arrivals over the UAVs of each draw (NaN if one did not arrive)."""
        return self.arrival_s.amax(-1) - self.arrival_s.amin(-1)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: per UAV over the draws, and the fleet's spread distribution."""
        f = {k: getattr(self, k).detach().double().cpu() for k in (
            "arrival_s", "max_cross_track_m", "max_altitude_error_m", "min_clearance_m",
            "zone_depth_m", "min_airspeed_mps", "max_airspeed_mps")}
        k, u = f["arrival_s"].shape

        def stats(x: Tensor) -> dict[str, float | None]:
            x = x[~torch.isnan(x)]
            if not x.numel():
                return {"median": None, "p95": None, "min": None, "max": None}
            q = torch.quantile(x, x.new_tensor([0.5, 0.95])).tolist()
            return {"median": q[0], "p95": q[1], "min": x.min().item(), "max": x.max().item()}

        uavs = []
        for i in range(u):
            arr = f["arrival_s"][:, i]
            uavs.append({
                "id": i + 1,
                "arrived": int((~torch.isnan(arr)).sum()),
                "arrival_s": stats(arr),
                "arrival_error_s": stats(arr - self.planned_arrival_s),
                "max_cross_track_m": f["max_cross_track_m"][:, i].max().item(),
                "max_altitude_error_m": f["max_altitude_error_m"][:, i].max().item(),
                "min_clearance_m": f["min_clearance_m"][:, i].min().item(),
                "zone_entries": int((f["zone_depth_m"][:, i] > 0).sum()),
                "max_zone_depth_m": f["zone_depth_m"][:, i].max().item(),
                "min_airspeed_mps": f["min_airspeed_mps"][:, i].min().item(),
                "max_airspeed_mps": f["max_airspeed_mps"][:, i].max().item(),
            })
        spread = f["arrival_s"].amax(-1) - f["arrival_s"].amin(-1)
        return {
            "draws": k, "dt_s": self.dt_s, "steps": self.steps,
            "planned_arrival_s": self.planned_arrival_s,
            "uavs": uavs,
            "fleet": {"all_arrived": bool(not torch.isnan(f["arrival_s"]).any()),
                      "arrival_spread_s": stats(spread),
                      "zone_entries": int((f["zone_depth_m"] > 0).sum())},
        }


def _check(dt_s: float, draws: int, gust_mps: float, check_every: int) -> None:
    if not DT_RANGE_S[0] <= dt_s <= DT_RANGE_S[1]:
        raise ValueError(f"dt_s: must be in [{DT_RANGE_S[0]}, {DT_RANGE_S[1]}] s (100 to 10 Hz), "
                         f"got {dt_s!r}")
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ValueError(f"draws: must be an integer >= 1, got {draws!r}")
    if not (math.isfinite(gust_mps) and gust_mps >= 0):
        raise ValueError(f"gust_mps: must be a finite number >= 0, got {gust_mps!r}")
    if isinstance(check_every, bool) or not isinstance(check_every, int) or check_every < 1:
        raise ValueError(f"check_every: must be an integer >= 1, got {check_every!r}")


def simulate(paths: Tensor, frame: Airframe, ground_speed_mps: Tensor, *, draws: int = 1,
             wind_mps: Tensor | Sequence[float] = (0.0, 0.0), gust_mps: float = 0.0, seed: int = 0,
             dt_s: float = 0.1, max_time_s: float | None = None, planned_arrival_s: float | None = None,
             surface: Surface | None = None, zones: ZoneSet | None = None, gains: Gains = DEFAULT_GAINS,
             record_every_s: float | None = None, record_draws: int = 1,
             check_every: int = 50, start: Start | None = None) -> FlightResult:
    """Fly ``paths (U, P, 3)`` (metres, on the device and dtype of the simulation) at the
    horizontal ground speeds ``(U, S)`` of each leg, ``draws`` times, in the steady wind
    ``wind_mps`` (``(east, north)`` m/s, broadcastable to ``(K, U, 2)``) plus gusts of intensity
    ``gust_mps`` (seeded by ``seed``). ``surface`` and ``zones`` (no-fly) give the clearance and
    zone metrics (0 without). ``record_every_s`` keeps the positions of the first
    ``record_draws`` draws at that period. Default ``max_time_s``: 1.5 x the plan's arrival + 120 s.
    ``start``: the aircraft to fly from (default on the first waypoint, along the first leg)."""
    _check(dt_s, draws, gust_mps, check_every)
    device, dtype = paths.device, paths.dtype
    u_n, p_n = paths.shape[:2]
    table = leg_table(paths, ground_speed_mps.to(device, dtype))
    if planned_arrival_s is None:
        planned_arrival_s = float((table[..., 8] / table[..., 10]).sum(-1).max())
    if max_time_s is None:
        max_time_s = 1.5 * planned_arrival_s + 120.0
    shape = (draws, u_n)
    steady = torch.as_tensor(wind_mps, device=device, dtype=dtype).expand(*shape, 2)
    steady3 = torch.cat([steady, steady.new_zeros(*shape, 1)], -1)
    gen = torch.Generator(device=device)
    gen.manual_seed(int(seed))
    gusts = Gusts.start(shape, gust_mps, gen, device, dtype)

    # the start: on the first waypoint, along the first leg at its commanded speed
    leg = torch.zeros(shape, dtype=torch.long, device=device)
    first = view(table, leg)
    u0 = first.leg[..., 6:8]
    slope0 = first.leg[..., 9]
    g0 = first.leg[..., 10]
    air_h = g0.unsqueeze(-1) * u0 - steady - gusts.value_mps[..., :2]
    state = State(paths[:, 0].expand(*shape, 3).clone(),
                  torch.sqrt((air_h ** 2).sum(-1) + (slope0 * g0) ** 2),
                  torch.atan2(air_h[..., 1], air_h[..., 0]),
                  torch.atan2(slope0 * g0, torch.linalg.vector_norm(air_h, dim=-1)),
                  torch.zeros(shape, device=device, dtype=dtype))
    state = state._replace(airspeed_mps=torch.minimum(torch.maximum(
        state.airspeed_mps, frame.lowest_mps), frame.highest_mps))
    integral = torch.zeros(shape, device=device, dtype=dtype)
    if start is not None:
        state = State(*(t.to(device, dtype).expand(*shape, *t.shape[2:]).clone() for t in start.state))
        leg = start.leg.to(device).expand(shape).clone()
        integral = start.integral_mps.to(device, dtype).expand(shape).clone()

    nan = torch.full(shape, math.nan, device=device, dtype=dtype)
    arrival = nan.clone()
    cross_max = torch.zeros(shape, device=device, dtype=dtype)
    alt_max = torch.zeros_like(cross_max)
    zone_max = torch.zeros_like(cross_max)
    clear_min = torch.full(shape, math.inf, device=device, dtype=dtype)
    v_min, v_max = state.airspeed_mps.clone(), state.airspeed_mps.clone()
    arrived = torch.zeros(shape, dtype=torch.bool, device=device)
    last = p_n - 2
    n_max = max(1, math.ceil(max_time_s / dt_s))
    every = None if record_every_s is None else max(1, round(record_every_s / dt_s))
    rec_t: list[float] = []
    rec_p: list[Tensor] = []
    if every is not None:
        rec_t.append(0.0)
        rec_p.append(state.position_m[:record_draws].clone())

    n = 0
    for n in range(1, n_max + 1):
        current = view(table, leg)
        wind = steady3 + gusts.value_mps
        ground = state.air_velocity() + wind
        lateral, gamma_cmd, airspeed_cmd, remaining, integral = commands(
            current, state, ground, wind, steady, frame, gains, integral, dt_s)
        state, ground = step(state, frame, lateral, gamma_cmd, airspeed_cmd, wind, dt_s)
        gusts = gusts.advance(state.airspeed_mps, dt_s, gen)
        along, _, z_err = current.along_cross(state.position_m)
        left = current.length_m - along
        active = ~arrived
        on_last = leg == last
        crossed = active & on_last & (left <= 0)
        frac = (remaining / (remaining - left).clamp(min=1e-9)).clamp(0.0, 1.0)
        arrival = torch.where(crossed, (n - 1 + frac) * dt_s, arrival)
        # the metrics of the aircraft still flying the plan
        pos = state.position_m
        # off the planned path: the nearer of the current leg and the one before (a turn's fillet)
        before = view(table, (leg - 1).clamp(min=0))
        off = torch.minimum(current.offset_m(pos, beyond=True), before.offset_m(pos))
        cross_max = torch.where(active, torch.maximum(cross_max, off), cross_max)
        alt_max = torch.where(active, torch.maximum(alt_max, z_err.abs()), alt_max)
        va = state.airspeed_mps
        v_min = torch.where(active, torch.minimum(v_min, va), v_min)
        v_max = torch.where(active, torch.maximum(v_max, va), v_max)
        if surface is not None:
            clear = pos[..., 2] - surface.height(pos[..., 0], pos[..., 1])
            clear_min = torch.where(active, torch.minimum(clear_min, clear), clear_min)
        if zones is not None and len(zones):
            depth = zones.penetration(pos, terrain=surface)
            zone_max = torch.where(active, torch.maximum(zone_max, depth), zone_max)
        arrived = arrived | crossed
        speed = torch.linalg.vector_norm(ground[..., :2], dim=-1)
        switch = ~on_last & (left <= current.turn_lead_m(speed, frame))
        leg = leg + switch.long()
        if every is not None and n % every == 0:
            rec_t.append(n * dt_s)
            rec_p.append(pos[:record_draws].clone())
        if n % check_every == 0 and bool(arrived.all()):
            break
    if surface is None:
        clear_min = torch.full_like(clear_min, math.nan)
    return FlightResult(
        arrival, cross_max, alt_max, clear_min, zone_max, v_min, v_max, float(planned_arrival_s),
        float(dt_s), n,
        None if every is None else torch.tensor(rec_t, dtype=torch.float64),
        None if every is None else torch.stack(rec_p), Start(state, leg, integral))


def fly_plan(scenario: Any, paths: Tensor, *, draws: int = 1, wind_mps: Sequence[float] | None = None,
             gust_mps: float = 0.0, seed: int = 0, dt_s: float = 0.1, arrival_s: float | None = None,
             device: torch.device | str = "cpu", dtype: torch.dtype = torch.float64,
             envelopes: Sequence[Envelope | None] | None = None,
             airframe_envelopes: Sequence[Envelope | None] | None = None, **options: Any) -> FlightResult:
    """Fly a scenario's plan ``paths (U, P, 3)`` (metres) as its export commands it: each UAV's
    envelope (``scenario.uavs[u].vehicle``, or ``envelopes``; None: the paper's vehicle), the
    ground speeds of :func:`~torchiso.uav.vehicle.segments.schedule` to the common arrival
    ``arrival_s`` (default the schedule's), over the scenario's ground and no-fly zones.
    ``wind_mps``: the steady wind ``(east, north)`` (default: each envelope's);
    ``airframe_envelopes``: the aircraft's own limits where they differ from the planning ones (a
    planning envelope kept inside them by a control margin), for its climb and glide (default
    ``envelopes``). ``options`` go to :func:`simulate`."""
    if envelopes is None:
        envelopes = [getattr(u, "vehicle", None) for u in scenario.uavs]
    if len(envelopes) != scenario.n_uavs:
        raise ValueError(f"envelopes: need one per UAV ({scenario.n_uavs}), got {len(envelopes)}")
    paths = torch.as_tensor(paths).to(device=device, dtype=dtype)
    if paths.ndim != 3 or paths.shape[0] != scenario.n_uavs or paths.shape[-1] != 3:
        raise ValueError(f"paths: must have shape ({scenario.n_uavs}, P, 3), got {tuple(paths.shape)}")
    vp = vehicle_params(envelopes, scenario.v_min, scenario.v_max, device=device, dtype=dtype)
    plan = schedule(paths, vp, arrival_s)
    physical = envelopes if airframe_envelopes is None else airframe_envelopes
    if len(physical) != scenario.n_uavs:
        raise ValueError(f"airframe_envelopes: need one per UAV ({scenario.n_uavs}), got {len(physical)}")
    frame = airframes(physical, scenario.v_min, scenario.v_max, device=device, dtype=dtype)
    wind = vp.wind_mps if wind_mps is None else torch.as_tensor(wind_mps, device=device, dtype=dtype)
    zones = ZoneSet(scenario.no_fly_zones, device, dtype) if scenario.no_fly_zones else None
    return simulate(paths, frame, plan.ground_speed_mps, draws=draws, wind_mps=wind, gust_mps=gust_mps,
                    seed=seed, dt_s=dt_s, planned_arrival_s=plan.arrival_s,
                    surface=scenario.terrain.surface(device, dtype), zones=zones, **options)


def format_flight(summary: dict[str, Any]) -> str:
    """The text of a :meth:`FlightResult.to_dict` summary: per UAV over the draws, then the
    fleet's arrival spread."""
    def num(x: float | None, fmt: str = ".1f") -> str:
        return "-" if x is None else format(x, fmt)

    k = summary["draws"]
    lines = [f"Flight: {k} draw{'s' * (k > 1)} at {1 / summary['dt_s']:g} Hz, planned arrival "
             f"{summary['planned_arrival_s']:.1f} s",
             f"{'UAV':>4}  {'arrival - plan/s':>22}  {'xtrack/m':>8}  {'alt err/m':>9}  "
             f"{'clear/m':>7}  {'airspeed/m/s':>13}  zones"]
    for u in summary["uavs"]:
        e = u["arrival_error_s"]
        err = f"{num(e['median'], '+.1f')} [{num(e['min'], '+.1f')}, {num(e['max'], '+.1f')}]"
        lines.append(f"{u['id']:>4}  {err:>22}  {u['max_cross_track_m']:>8.1f}  "
                     f"{u['max_altitude_error_m']:>9.1f}  {u['min_clearance_m']:>7.1f}  "
                     f"{u['min_airspeed_mps']:>6.1f}-{u['max_airspeed_mps']:<6.1f}  "
                     f"{u['zone_entries']}/{k}" + ("" if u["arrived"] == k else
                                                  f"  ({k - u['arrived']} not arrived)"))
    s = summary["fleet"]["arrival_spread_s"]
    lines.append(f"Arrival spread: median {num(s['median'], '.2f')} s, 95th percentile "
                 f"{num(s['p95'], '.2f')} s, max {num(s['max'], '.2f')} s"
                 + ("" if summary["fleet"]["all_arrived"] else " (some UAVs did not arrive)"))
    return "\n".join(lines)
