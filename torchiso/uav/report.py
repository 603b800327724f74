"""What a plan reports: the layout of paper Tables 6/8/10 and the ``result.json`` record.

Per UAV the range (path length, km) and the flight-time window ``[L / v_max, L / v_min]`` (s;
with a vehicle envelope the window of the speeds each segment holds, and the worst margins); for
the fleet the intersection of the windows (eq. 11), the cost breakdown (eqs. 4-12) and the dense
feasibility check (:func:`~torchiso.uav.feasibility.check_plan`). The cost's entries, their units
and the terms on the text's cost line follow the table of the terms
(:class:`~torchiso.uav.cost.table.Report` of each row), so that a new term is reported without a
change here.
"""

from __future__ import annotations

import math
from typing import Any

from torch import Tensor

from ..workflows.polish import PolishResult
from .cost import COST_TERMS, Term, TermTable
from .feasibility import check_plan
from .planner import PlanResult


def _select(t, run: int | None):
    return t if run is None else t[run]


def plan_record(result: PlanResult, *, run: int | None = None, case: int | None = None,
                feasibility: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON-ready record of one run of ``result`` (``run`` indexes a batched result)."""
    sc = result.scenario
    cost = result.cost
    terms = COST_TERMS if result.problem is None else result.problem.params.terms
    paths = _select(result.paths, run).detach().double().cpu()
    if feasibility is None:
        feasibility = check_plan(sc, paths)
    # the lengths in float64 on the host (ranges, windows); the other terms as the cost has them
    fuel = _select(getattr(cost, terms.length), run).detach().double().cpu()
    per_uav = [(row.report.uav_key, _term_values(cost, row, run, terms, fuel))
               for row in terms.rows if row.report.uav_key is not None]
    uavs = []
    for u in range(sc.n_uavs):
        length = fuel[u].item()
        checked = feasibility["uavs"][u]
        # with envelopes the window of the speeds each segment holds (the dense check's schedule)
        window = ([length / sc.v_max, length / sc.v_min] if sc.envelopes is None
                  else list(checked["window_s"]))
        uavs.append({
            "id": u + 1,
            "waypoints_m": paths[u].tolist(),
            "range_km": length / 1000.0,
            "time_window_s": window,
            "safe_altitude_m": sc.uavs[u].safe_altitude,
            "cost": {
                "single": _select(cost.single, run)[u].item(),
                **{key: values[u].item() for key, values in per_uav},
            },
            **({"envelope": checked["envelope"]} if "envelope" in checked else {}),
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
            **{row.name: _fleet_value(cost, row, run, terms, fuel) for row in terms.rows},
            "units": {"total": "weighted normalized (eq. 4)",
                      **{row.name: row.report.units for row in terms.rows}},
        },
        "history": {
            "best_total": history.double().cpu().tolist(),
            "uav_single": uav_history.double().cpu().T.tolist(),
        },
        "feasibility": feasibility,
        **({} if result.polished is None else {"polish": _polish_info(result.polished, run)}),
    }


def _term_values(cost: Any, row: Term, run: int | None, terms: TermTable, lengths: Tensor) -> Tensor:
    """A term's values in a plan's cost: the lengths (float64, on the host) for the path-length
    term, the cost's own otherwise."""
    return lengths if row.name == terms.length else _select(getattr(cost, row.name), run)


def _fleet_value(cost: Any, row: Term, run: int | None, terms: TermTable, lengths: Tensor) -> float:
    """A term's fleet value: a fleet term's own, a path term's or penalty's sum over the UAVs."""
    if row.kind == "fleet":
        return _select(getattr(cost, row.name), run).item()
    return _term_values(cost, row, run, terms, lengths).sum().item()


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


def format_plan(record: dict[str, Any], terms: TermTable = COST_TERMS) -> str:
    """Tables 6/8/10 layout, the cost breakdown (the terms of ``terms`` that have a text unit)
    and the feasibility verdict, as text."""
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
    shown = [f"total {c['total']:.5g}"]
    for row in terms.rows:
        unit = row.report.text_unit
        if unit is not None and row.name in c:
            value = c[row.name] / row.report.text_divisor
            shown.append(f"{row.display} {value:.4g}" + (f" {unit}" if unit else ""))
    lines.append("Cost: " + " | ".join(shown))
    feas = record["feasibility"]
    if feas.get("feasible"):
        lines.append("Feasibility: OK (dense check: terrain clearance, planning space, time "
                     "windows, common arrival speeds, separation)")
    else:
        lines.append("Feasibility: VIOLATED")
        lines.extend(f"  ! {v}" for v in feas.get("violations", []))
    margins = [(u["id"], u["envelope"]) for u in record["uavs"] if "envelope" in u]
    if margins:
        lines.append("Vehicle envelope, worst margins (climb/descent, turn lead, airspeed over the "
                     "lowest safe):")
        lines.extend(f"  UAV {k}: {_margin(e['angle_margin_deg'], 'deg', 2)}, "
                     f"{_margin(e['turn_margin_m'], 'm', 1)}, {_margin(e['airspeed_margin_mps'], 'm/s', 2)}"
                     for k, e in margins)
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


def _margin(value: float | None, unit: str, digits: int) -> str:
    return "unlimited" if value is None else f"{value:+.{digits}f} {unit}"


def straight_line_km(result: PlanResult) -> list[float]:
    """Each UAV's straight-line distance from start to target (km): the lower bound of its range."""
    out = []
    for u in result.scenario.uavs:
        out.append(math.dist(u.start, u.target) / 1000.0)
    return out
