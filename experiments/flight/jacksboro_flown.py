"""The Jacksboro plan flown in the batched simulation as its export commands it (one 3-D speed per
UAV to the common arrival, the paper's model): by the simulation's default vehicle, and by a small
fixed-wing whose idle glide is the one measured in JSBSim (``docs/MODEL.md``, "Flight
simulation"), in calm air and in wind with gusts.

    OMP_NUM_THREADS=1 python experiments/flight/jacksboro_flown.py [--result result.json]
        [--draws 100] [--out flown.json]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import torch
from speed import jacksboro  # noqa: I001 (this folder)

from torchiso.uav.flight.pointmass import airframes
from torchiso.uav.flight.simulate import simulate
from torchiso.uav.flight.wind import steady_wind
from torchiso.uav.vehicle import Envelope, Limit, schedule, vehicle_params
from torchiso.uav.zones import ZoneSet

#: A small fixed-wing (6.6 kg, 0.98 m^2, stall about 9 m/s): its steepest descent at constant
#: airspeed at idle, measured in closed loop in JSBSim; climb at full throttle 16-28 degrees.
SMALL_UAV = Envelope(stall_speed_mps=9.0, max_airspeed_mps=26.0, max_bank_deg=30.0,
                     climb=Limit(angle_deg=(16.0,)),
                     descent=Limit(angle_deg=(3.3, 3.6, 4.6, 6.7, 10.5),
                                   speeds_mps=(12.0, 15.0, 18.0, 22.0, 26.0)),
                     source="JSBSim closed-loop runs of a small fixed-wing")


def steepest(paths: torch.Tensor) -> list[tuple[float, float]]:
    d = paths[:, 1:] - paths[:, :-1]
    angle = torch.rad2deg(torch.atan2(d[..., 2], torch.linalg.vector_norm(d[..., :2], dim=-1)))
    return [(round(a.min().item(), 1), round(a.max().item(), 1)) for a in angle]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--result", default=None)
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    sc, paths, arrival = jacksboro(a.result)
    u_n = sc.n_uavs
    plan = schedule(paths, vehicle_params([None] * u_n, sc.v_min, sc.v_max), arrival)
    surface = sc.terrain.surface("cpu", torch.float64)
    zones = ZoneSet(sc.no_fly_zones, "cpu", torch.float64)
    runs = {}
    for name, env in (("default vehicle", None), ("small fixed-wing", SMALL_UAV)):
        frame = airframes([env] * u_n, sc.v_min, sc.v_max)
        for wind, gust, draws in (("calm", 0.0, 1), ("5 m/s from the west, gusts 1 m/s", 1.0, a.draws)):
            w = (0.0, 0.0) if wind == "calm" else steady_wind(5.0, 270.0)
            res = simulate(paths, frame, plan.ground_speed_mps, draws=draws, wind_mps=w, gust_mps=gust,
                           planned_arrival_s=arrival, surface=surface, zones=zones)
            summary = res.to_dict()
            runs[f"{name}, {wind}"] = {
                "arrival_error_s": [round(u["arrival_error_s"]["median"], 1) for u in summary["uavs"]],
                "max_airspeed_mps": [round(u["max_airspeed_mps"], 1) for u in summary["uavs"]],
                "min_airspeed_mps": [round(u["min_airspeed_mps"], 1) for u in summary["uavs"]],
                "max_cross_track_m": [round(u["max_cross_track_m"], 1) for u in summary["uavs"]],
                "max_altitude_error_m": [round(u["max_altitude_error_m"], 1) for u in summary["uavs"]],
                "min_clearance_m": [round(u["min_clearance_m"], 1) for u in summary["uavs"]],
                "zone_entries": summary["fleet"]["zone_entries"],
                "spread_s": {k: None if v is None else round(v, 2)
                             for k, v in summary["fleet"]["arrival_spread_s"].items()},
            }
    out = {"planned_arrival_s": arrival, "path_angles_deg": steepest(paths),
           "draws": a.draws, "runs": runs}
    print(json.dumps(out, indent=1))
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    assert math.isfinite(arrival)


if __name__ == "__main__":
    main()
