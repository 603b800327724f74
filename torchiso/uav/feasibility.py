"""Dense feasibility check of a final fleet plan (not part of the optimised cost).

The cost of eqs. (4)-(12) samples the threat at ``m`` points per segment and the height at the
waypoints only. :func:`check_plan` re-checks a final plan densely, in float64: terrain clearance
every ``step`` metres along every segment (except within ``endpoint_radius`` of ``S`` and ``E``),
the planning space up to :func:`space_tolerance`, the declared no-fly zones, the threat cones of
eqs. (9)-(10), the time windows of eq. (11), one common arrival time reached at constant speeds in
``[v_min, v_max]``, and the separation of the UAVs flying those schedules. With vehicle envelopes
the windows and each leg's ground speed come from :func:`~torchiso.uav.vehicle.schedule`, and the
envelope is checked at those speeds (every segment's path angle through the air, every turn's
lead, the airspeeds against the lowest safe one). The result is a dict of
plain Python values (JSON-ready) with an overall ``feasible`` flag and a ``violations`` list of
one-line messages.

Key choice: only the physical constraints make a plan infeasible; entering a threat cone or a
declared threat site is a cost (eqs. 8-10), reported under ``warnings``. Each check, its
tolerance and its default: docs/MODEL.md, "Feasibility of a final plan (`check_plan`)".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor

from .scenario import Scenario
from .vehicle import Envelope, flown_margins, schedule, vehicle_params
from .zones import ZoneSet

__all__ = ["check_plan", "densify", "space_excess", "space_tolerance"]

# The absolute floor of the planning-space tolerance, metres: far below anything a flight
# controller or a map resolves, so a point this close to a face counts as on it.
SPACE_TOLERANCE_FLOOR_M = 1e-3
# float32 ulps of an axis extent: decoding a waypoint takes a few float32 operations on
# coordinates of the size of the space (offsets along S-E, clipping, interpolation), each rounding
# by at most half an ulp of the extent; two ulps cover them (100 km: 1.6 cm; 500 m: the floor).
SPACE_TOLERANCE_ULPS = 2
# How far beyond the envelope a plan optimised in float32 may lie and still count as inside it:
# the cost's zero crossings are interpolated between the airspeeds of its grid.
ENVELOPE_TOLERANCE_DEG = 0.05
ENVELOPE_TOLERANCE_MPS = 0.01
ENVELOPE_TOLERANCE_M = 0.5


def space_tolerance(space: tuple[float, float, float] | list[float]) -> Tensor:
    """How far outside ``[0, X] x [0, Y] x [0, Z]`` a point may lie and still count as inside,
    per axis (m, ``(3,)`` float64): ``max(1 mm, 2 ulp_float32(extent))``.

    The same for every run dtype, so a plan's verdict does not depend on the precision it was
    optimised in; float64 plans are as exact as the floor anyway."""
    extent = torch.tensor(list(space), dtype=torch.float64)
    ulp = torch.finfo(torch.float32).eps * 2.0 ** torch.ceil(torch.log2(extent))
    return torch.clamp(SPACE_TOLERANCE_ULPS * ulp, min=SPACE_TOLERANCE_FLOOR_M)


def space_excess(points: Tensor, low: Sequence[float], high: Sequence[float]) -> Tensor:
    """How far each point ``(..., 3)`` (m) lies outside the planning space ``[low, high]`` beyond
    :func:`space_tolerance` (of the largest coordinate magnitude per axis), ``(...,)`` metres (0
    inside or within the tolerance). The one comparison of positions with the space bounds."""
    points = points.to(torch.float64)
    lo = torch.tensor(list(low), dtype=torch.float64, device=points.device)
    hi = torch.tensor(list(high), dtype=torch.float64, device=points.device)
    tol = space_tolerance(torch.maximum(lo.abs(), hi.abs()).tolist()).to(points.device)
    beyond = torch.maximum(lo - points, points - hi)  # (..., 3) metres outside each face pair
    return torch.where(beyond > tol, beyond, 0.0).amax(dim=-1).clamp(min=0.0)


def densify(path: Tensor, step: float) -> tuple[Tensor, Tensor]:
    """Resample a polyline ``(P, 3)`` with spacing ``<= step`` (keeps all vertices).

    Returns ``(points (M, 3), arc length (M,))``.
    """
    a, d = path[:-1], path[1:] - path[:-1]  # (S, 3) segment starts and vectors
    k = torch.ceil(torch.linalg.vector_norm(d, dim=-1) / step).clamp(min=1).long()  # (S,)
    seg = torch.repeat_interleave(torch.arange(k.numel(), device=path.device), k)  # (M - 1,)
    # the j-th of the k points of a segment (j = 1..k) sits at the fraction j / k of it
    first = torch.repeat_interleave(k.cumsum(0) - k, k)
    j = torch.arange(1, seg.numel() + 1, device=path.device) - first
    f = j.to(path.dtype) / k[seg].to(path.dtype)
    dense = torch.cat([path[:1], a[seg] + f[:, None] * d[seg]])
    seg = torch.linalg.vector_norm(dense[1:] - dense[:-1], dim=-1)
    return dense, torch.cat([seg.new_zeros(1), seg.cumsum(0)])


def _scheduled(path: Tensor, leg_time_s: Tensor, t: Tensor) -> Tensor:
    """Points of ``path (P, 3)`` at times ``t (T,)``, each leg flown in its ``leg_time_s (S,)`` at
    a constant speed (clamped to the ends)."""
    ends = torch.cat([leg_time_s.new_zeros(1), leg_time_s.cumsum(0)])
    t = t.clamp(0.0, float(ends[-1]))
    i = torch.searchsorted(ends, t, right=True).clamp(1, ends.numel() - 1)
    w = ((t - ends[i - 1]) / leg_time_s[i - 1].clamp(min=1e-12)).clamp(0.0, 1.0).unsqueeze(-1)
    return path[i - 1] + w * (path[i] - path[i - 1])


def _check_envelope(u: int, path: Tensor, env: Envelope | None, ground_speed: Tensor, info: dict[str, Any],
                    violations: list[str]) -> None:
    """The envelope of UAV ``u`` at its scheduled speeds: every segment's climb or descent, every
    turn's lead, every airspeed against the lowest safe one; the worst margins into ``info``."""
    if env is None:
        return
    m = flown_margins(path, env, ground_speed)
    angle = float(m.angle_margin_rad.min()) if m.angle_margin_rad.numel() else math.inf
    turn = float(m.turn_margin_m.min()) if m.turn_margin_m.numel() else math.inf
    low = env.lowest_airspeed_mps
    air = float(m.airspeed_mps.min()) - low if low is not None else math.inf
    info["envelope"] = {
        "angle_margin_deg": math.degrees(angle) if math.isfinite(angle) else None,
        "turn_margin_m": turn if math.isfinite(turn) else None,
        "airspeed_margin_mps": air if math.isfinite(air) else None,
        "airspeed_mps": [float(m.airspeed_mps.min()), float(m.airspeed_mps.max())],
        "path_angle_deg": [math.degrees(float(m.gamma_rad.min())), math.degrees(float(m.gamma_rad.max()))],
    }
    if math.degrees(angle) < -ENVELOPE_TOLERANCE_DEG:
        k = int(torch.argmin(m.angle_margin_rad))
        violations.append(f"UAV {u + 1}: segment {k + 1} flies a path angle of "
                          f"{math.degrees(float(m.gamma_rad[k])):.2f} deg at {float(m.airspeed_mps[k]):.1f} "
                          f"m/s airspeed, {-math.degrees(angle):.2f} deg beyond its envelope")
    if turn < -ENVELOPE_TOLERANCE_M:
        k = int(torch.argmin(m.turn_margin_m))
        violations.append(f"UAV {u + 1}: the turn at waypoint {k + 1} needs {-turn:.1f} m more leg "
                          "than half the shorter adjacent leg at its turn radius")
    if air < -ENVELOPE_TOLERANCE_MPS:
        violations.append(f"UAV {u + 1}: flies {float(m.airspeed_mps.min()):.2f} m/s airspeed, below "
                          f"its lowest safe airspeed {low:.2f} m/s")
    high = env.max_airspeed_mps
    if high is not None and float(m.airspeed_mps.max()) > high + ENVELOPE_TOLERANCE_MPS:
        violations.append(f"UAV {u + 1}: flies {float(m.airspeed_mps.max()):.2f} m/s airspeed, above "
                          f"max_airspeed_mps = {high}")


def _ordered(zones: ZoneSet) -> tuple:
    """The zones in the order of :meth:`ZoneSet.depth`'s last axis (circles, then polygons)."""
    return zones.circles + zones.polygons


def _zone_depths(zones: ZoneSet, dense: Tensor, surface: Any) -> list[float]:
    """Per zone, the deepest dense sample inside it (m, 0 if none is)."""
    if not len(zones):
        return []
    return zones.depth(dense, surface).amax(0).clamp(min=0.0).tolist()


def check_plan(
    scenario: Scenario,
    paths: Tensor,
    step: float = 50.0,
    min_clearance: float = 0.0,
    min_separation: float = 100.0,
    arrival_time: float | None = None,
    endpoint_radius: float | None = None,
) -> dict[str, Any]:
    """Check a plan ``paths (U, P, 3)`` (metres, ``P >= 2`` points from ``S`` to ``E``).

    Args:
        scenario: the scenario the plan is for.
        paths: one polyline per UAV.
        step: dense sampling step along paths, metres.
        min_clearance: required height above terrain, metres.
        min_separation: required distance between any two UAVs at any time, metres.
        arrival_time: common arrival time (s); default the middle of the intersection.
        endpoint_radius: no clearance check this close (horizontally) to ``S`` and ``E``, m
            (default 1000 on the analytic terrain, 0 over elevation data).
    """
    sc = scenario
    paths = paths.detach().to(device="cpu", dtype=torch.float64)
    if paths.dim() != 3 or paths.shape[0] != sc.n_uavs or paths.shape[-1] != 3:
        raise ValueError(f"paths: expected ({sc.n_uavs}, P, 3), got shape {tuple(paths.shape)}")
    violations: list[str] = []
    warnings: list[str] = []
    if endpoint_radius is None:
        endpoint_radius = 0.0 if sc.terrain.ends_above_ground else 1000.0
    surface = sc.terrain.surface("cpu", torch.float64)
    peaks = sc.cone_peaks
    heights = torch.tensor([p.height for p in peaks], dtype=torch.float64)
    centres = torch.tensor([p.center for p in peaks], dtype=torch.float64).reshape(-1, 2)
    cot = 1.0 / sc.tan_theta
    low, high = sc.space_box
    no_fly = ZoneSet(sc.no_fly_zones, "cpu", torch.float64)
    sites = ZoneSet(sc.threat_zones, "cpu", torch.float64)
    uavs: list[dict[str, Any]] = []
    for u in range(sc.n_uavs):
        p = paths[u]
        dense, arc = densify(p, step)
        start, target = torch.tensor(sc.uavs[u].start), torch.tensor(sc.uavs[u].target)
        ends_ok = bool(
            torch.allclose(p[0], start.to(p), atol=1e-3)
            and torch.allclose(p[-1], target.to(p), atol=1e-3)
        )
        ground = surface.height(dense[:, 0], dense[:, 1])
        clearance = dense[:, 2] - ground
        near = torch.minimum(
            torch.linalg.vector_norm(dense[:, :2] - start[:2].to(dense), dim=-1),
            torch.linalg.vector_norm(dense[:, :2] - target[:2].to(dense), dim=-1),
        )
        clearance = torch.where(near < endpoint_radius, math.inf, clearance)
        worst = int(torch.argmin(clearance))
        checked = bool(torch.isfinite(clearance[worst]))
        excess = space_excess(dense, low, high)
        outside = int(torch.argmax(excess))
        inside = bool(excess[outside] == 0)
        if heights.numel():
            below = heights - dense[:, 2:3]  # (M, K)
            dist = torch.linalg.vector_norm(dense[:, None, :2] - centres, dim=-1)
            depth = torch.where(below > 0, below * cot + sc.d_t_min - dist, -math.inf)
            pen = depth.amax(0).tolist()
        else:
            pen = []
        length = float(arc[-1])
        info = {
            "length_m": length,
            "window_s": [length / sc.v_max, length / sc.v_min],
            "endpoints_ok": ends_ok,
            "inside_space": inside,
            "space_excess_m": float(excess[outside]),
            "min_clearance_m": float(clearance[worst]) if checked else None,
            "min_clearance_at": [float(v) for v in dense[worst]] if checked else None,
            "clearance_ok": bool(clearance[worst] >= min_clearance),  # True if none checked
            "cone_penetration_m": [max(0.0, v) for v in pen],
            "cones_entered": [k for k, v in enumerate(pen) if v > 0],
            "no_fly_depth_m": _zone_depths(no_fly, dense, surface),
            "threat_site_depth_m": _zone_depths(sites, dense, surface),
        }
        uavs.append(info)
        if not ends_ok:
            violations.append(f"UAV {u + 1}: path does not run from its start to its target")
        if not inside:
            at = [round(v, 3) for v in dense[outside].tolist()]
            violations.append(f"UAV {u + 1}: leaves the planning space by {float(excess[outside]):.3g} m "
                              f"at {at}")
        if not info["clearance_ok"]:
            violations.append(
                f"UAV {u + 1}: terrain clearance {info['min_clearance_m']:.1f} m < {min_clearance} m "
                f"at {[round(v) for v in info['min_clearance_at']]}"
            )
        for k in info["cones_entered"]:
            warnings.append(f"UAV {u + 1}: enters the threat cone of peak {k + 1} by {pen[k]:.1f} m")
        for z, depth in zip(_ordered(no_fly), info["no_fly_depth_m"], strict=True):
            if depth > 0:
                violations.append(f"UAV {u + 1}: enters no-fly zone {z.name!r} by {depth:.1f} m")
        for z, depth in zip(_ordered(sites), info["threat_site_depth_m"], strict=True):
            if depth > 0:
                warnings.append(f"UAV {u + 1}: enters threat site {z.name!r} by {depth:.1f} m")

    envelopes = sc.envelopes
    vp = vehicle_params(envelopes or (None,) * sc.n_uavs, sc.v_min, sc.v_max)
    if envelopes is not None:
        # the windows of the speeds each segment can be flown at (docs/MODEL.md, "Vehicle envelopes")
        plan = schedule(paths, vp, arrival_time)
        for u, i in enumerate(uavs):
            i["window_s"] = [float(plan.t_early_s[u]), float(plan.t_late_s[u])]
    t_lo = max(i["window_s"][0] for i in uavs)
    t_hi = min(i["window_s"][1] for i in uavs)
    time_ok = t_lo <= t_hi
    if not time_ok:
        violations.append(f"fleet: time windows do not intersect ({t_lo:.1f} s > {t_hi:.1f} s)")
    if arrival_time is None:
        arrival = 0.5 * (t_lo + t_hi) if time_ok else t_lo
    else:
        arrival = float(arrival_time)
    if envelopes is None:
        # the paper's vehicle: one 3-D speed per UAV, each leg's ground speed its horizontal part
        plan = schedule(paths, vp, arrival)
    speeds = [i["length_m"] / arrival for i in uavs]
    tol = 1e-9 * sc.v_max
    if envelopes is None:
        speed_ok = all(sc.v_min - tol <= v <= sc.v_max + tol for v in speeds)
        reach = f"needs speeds outside [{sc.v_min}, {sc.v_max}] m/s"
    else:
        slack = 1e-9 * arrival
        speed_ok = all(i["window_s"][0] - slack <= arrival <= i["window_s"][1] + slack for i in uavs)
        reach = "lies outside a UAV's window of the speeds its envelope holds"
    if not speed_ok:
        violations.append(f"fleet: arrival at {arrival:.1f} s {reach}")
    for u, (i, v) in enumerate(zip(uavs, speeds, strict=True)):
        i["speed_mps"] = v
        i["leg_speeds_mps"] = plan.ground_speed_mps[u].tolist()
        i["leg_times_s"] = plan.leg_time_s[u].tolist()
        if envelopes is not None:
            _check_envelope(u, paths[u], envelopes[u], plan.ground_speed_mps[u], i, violations)

    sep_min, sep_pair, sep_time = math.inf, None, None
    if sc.n_uavs > 1:
        # each leg at its scheduled ground speed: the fastest 3-D speed sets the time step
        d = paths[:, 1:] - paths[:, :-1]
        fastest = float((torch.linalg.vector_norm(d, dim=-1) / plan.leg_time_s).max())
        dt = step / fastest
        t = torch.linspace(0.0, arrival, max(2, math.ceil(arrival / dt) + 1), dtype=torch.float64)
        pos = torch.stack([_scheduled(paths[u], plan.leg_time_s[u], t) for u in range(sc.n_uavs)])
        # (U, T, 3)
        dist = torch.linalg.vector_norm(pos[:, None] - pos[None, :], dim=-1)  # (U, U, T)
        iu = torch.triu_indices(sc.n_uavs, sc.n_uavs, 1)
        pair_d = dist[iu[0], iu[1]]  # (pairs, T)
        flat = int(torch.argmin(pair_d))
        q, ti = divmod(flat, pair_d.shape[1])
        sep_min = float(pair_d[q, ti])
        sep_pair = [int(iu[0, q]), int(iu[1, q])]
        sep_time = float(t[ti])
        if sep_min < min_separation:
            violations.append(
                f"fleet: UAVs {sep_pair[0] + 1} and {sep_pair[1] + 1} are {sep_min:.1f} m apart "
                f"at t = {sep_time:.1f} s (< {min_separation} m)"
            )
    separation_ok = sep_min >= min_separation

    return {
        "feasible": not violations,
        "violations": violations,
        "warnings": warnings,
        "uavs": uavs,
        "time_intersection_s": [t_lo, t_hi],
        "time_ok": time_ok,
        "arrival_time_s": arrival,
        "speeds_ok": speed_ok,
        "min_separation_m": None if sep_pair is None else sep_min,
        "min_separation_pair": sep_pair,
        "min_separation_time_s": sep_time,
        "separation_ok": separation_ok,
        "step_m": step,
    }
