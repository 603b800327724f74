"""What a plan reports: the layout of paper Tables 6/8/10 and the ``result.json`` record.

Per UAV the range (path length, km) and the flight-time window ``[L / v_max, L / v_min]`` (s); for
the fleet the intersection of the windows (eq. 11), the cost breakdown (eqs. 4-12) and the dense
feasibility check (:func:`~torchiso.uav.feasibility.check_plan`).
"""

from __future__ import annotations

import math
from typing import Any

from torch import Tensor

from ..workflows.polish import PolishResult
from .feasibility import check_plan
from .planner import PlanResult


def _select(t, run: int | None):
    return t if run is None else t[run]


def plan_record(result: PlanResult, *, run: int | None = None, case: int | None = None,
                feasibility: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON-ready record of one run of ``result`` (``run`` indexes a batched result)."""
    sc = result.scenario
    cost = result.cost
    paths = _select(result.paths, run).detach().double().cpu()
    if feasibility is None:
        feasibility = check_plan(sc, paths)
    fuel = _select(cost.fuel, run).detach().double().cpu()
    uavs = []
    for u in range(sc.n_uavs):
        length = fuel[u].item()
        uavs.append({
            "id": u + 1,
            "waypoints_m": paths[u].tolist(),
            "range_km": length / 1000.0,
            "time_window_s": [length / sc.v_max, length / sc.v_min],
            "safe_altitude_m": sc.uavs[u].safe_altitude,
            "cost": {
                "single": _select(cost.single, run)[u].item(),
                "fuel_m": length,
                "angle_rad": _select(cost.angle, run)[u].item(),
                "height_m": _select(cost.height, run)[u].item(),
                "threat": _select(cost.threat, run)[u].item(),
            },
        })
    lo = max(w["time_window_s"][0] for w in uavs)
    hi = min(w["time_window_s"][1] for w in uavs)
    history = result.history if run is None else result.history[:, run]
    uav_history = result.uav_history if run is None else result.uav_history[:, run]
    return {
        "case": case,
        "scenario": sc.name or ("custom scenario" if case is None else f"paper case {case}"),
        "algorithm": result.algorithm,
        "seed": result.seed,
        "run": run,
        "interrupted": result.interrupted,
        "generations": int(history.shape[0]),
        "evaluations_per_uav": result.evaluations,
        "seconds": result.seconds,
        "uavs": uavs,
        "time_intersection_s": [lo, hi] if lo <= hi else None,
        "cost": {
            "total": _select(cost.total, run).item(),
            "fuel": fuel.sum().item(),
            "angle": _select(cost.angle, run).sum().item(),
            "height": _select(cost.height, run).sum().item(),
            "threat": _select(cost.threat, run).sum().item(),
            "coop": _select(cost.coop, run).item(),
            "units": {"total": "weighted normalized (eq. 4)", "fuel": "m, summed over UAVs",
                      "angle": "rad, summed", "height": "m, summed", "threat": "m, summed",
                      "coop": "eq. 12, in [0, 1]"},
        },
        "history": {
            "best_total": history.double().cpu().tolist(),
            "uav_single": uav_history.double().cpu().T.tolist(),
        },
        "feasibility": feasibility,
        **({} if result.polished is None else {"polish": _polish_info(result.polished, run)}),
    }


#: what the feasibility guard of polishing did to a plan (``polish.guard`` of ``result.json``)
GUARD_OUTCOMES = {
    "accepted": "the polished plan passes the dense check",
    "truncated": "the polished plan failed the dense check, which the unpolished plan passed; an "
                 "earlier polish iterate that passes it was kept",
    "refused": "the polished plan failed the dense check, which the unpolished plan passed, and no "
               "polish iterate that passes it was lower; the unpolished plan was kept",
    "unguarded": "the polished plan fails the dense check, as the unpolished plan did; polishing "
                 "lowered the cost unguarded",
}


def _polish_info(polished: PolishResult, run: int | None) -> dict[str, Any]:
    info = {"steps": polished.steps,
            "improved": bool(_select(polished.improved.squeeze(-1), run).all()),
            "seconds": polished.seconds}
    if polished.feasible is not None:
        def flag(t: Tensor) -> bool:
            return bool(_select(t.squeeze(-1), run).all())

        if flag(polished.truncated):
            info["guard"] = "truncated"
        elif flag(polished.refused):
            info["guard"] = "refused"
        elif flag(polished.feasible):
            info["guard"] = "accepted"
        else:
            info["guard"] = "unguarded"
    return info


def format_plan(record: dict[str, Any]) -> str:
    """Tables 6/8/10 layout, the cost breakdown and the feasibility verdict, as text."""
    lines = [
        f"{record['scenario']} - {record['algorithm'].upper()}, seed {record['seed']}, "
        f"{record['generations']} generations, {record['seconds']:.2f} s"
        + ("  [INTERRUPTED]" if record["interrupted"] else ""),
        "",
        f"{'Number':>6}  {'Range/km':>10}  {'Flight time/s':>26}",
    ]
    for u in record["uavs"]:
        lo, hi = u["time_window_s"]
        lines.append(f"{u['id']:>6}  {u['range_km']:>10.4f}  [{lo:>10.4f}, {hi:>10.4f}]")
    inter = record["time_intersection_s"]
    lines.append("")
    lines.append("Time intersection: " + (f"[{inter[0]:.4f}, {inter[1]:.4f}] s" if inter
                                          else "EMPTY (no common arrival time)"))
    c = record["cost"]
    lines.append(
        f"Cost: total {c['total']:.5g} | fuel {c['fuel'] / 1000:.4g} km | angle {c['angle']:.4g} rad"
        f" | height {c['height']:.4g} m | threat {c['threat']:.4g} | coop {c['coop']:.4g}")
    feas = record["feasibility"]
    if feas.get("feasible"):
        lines.append("Feasibility: OK (dense check: terrain clearance, planning space, time "
                     "windows, common arrival speeds, separation)")
    else:
        lines.append("Feasibility: VIOLATED")
        lines.extend(f"  ! {v}" for v in feas.get("violations", []))
    warnings = feas.get("warnings", [])
    if warnings:
        cones = sum("threat cone" in w for w in warnings)
        counts = [f"{n} {what}" for n, what in ((cones, "cone entries"),
                                                (len(warnings) - cones, "threat-site entries")) if n]
        cost = "cost of eqs. 8-10" if cones == len(warnings) else "a cost"
        lines.append(f"Threat exposure ({cost}, not a constraint): {', '.join(counts)}")
        lines.extend(f"  - {w}" for w in warnings)
    guard = record.get("polish", {}).get("guard")
    if guard in ("truncated", "refused"):
        lines.append(f"Polish {guard}: {GUARD_OUTCOMES[guard]}")
    return "\n".join(lines)


def straight_line_km(result: PlanResult) -> list[float]:
    """Each UAV's straight-line distance from start to target (km): the lower bound of its range."""
    out = []
    for u in result.scenario.uavs:
        out.append(math.dist(u.start, u.target) / 1000.0)
    return out
