"""The batched simulation against JSBSim on whole plans: every UAV of the Jacksboro example's
exported missions (etrainer25) and of a paper case 3 plan (c172x), flown in both, in calm air and
in a steady wind, and their arrivals and tracks compared.

    python -m torchiso plan --scenario examples/jacksboro.toml --export DIR
    python -m torchiso plan --case 3 --out CASE3.json
    OMP_NUM_THREADS=1 python experiments/flight/crosscheck.py DIR CASE3.json [--wind E N ...]

Jacksboro: each ``DIR/*.waypoints`` is read with ``legs_from_waypoints`` (in the frame of the
first file's home) and flown from its take-off point over flat ground 100 m below the lowest of
its home, landing and waypoints. Case 3 has no geographic origin and cannot be exported: its
local waypoints are flown directly at the schedule's per-leg ground speeds (the paper's vehicle,
one 3-D speed to the common arrival) under an arbitrary origin, 500 m higher (the start is on the
ground at 0 m), over flat ground at 400 m. The simulation flies each mission with the aircraft's
measured envelope (``ENVELOPES``, 1 degree of control margin) and again with the measured limits
themselves (margin 0, its energy bounds the aircraft's own), every UAV and both in one batch.
Printed per UAV and wind: the plan, the arrivals less the plan, the simulation's less JSBSim's,
the largest track gap at matched times after 20 s; per fleet the arrival spreads.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from torchiso.uav.flight.crosscheck import track_gap_m
from torchiso.uav.flight.jsbsim import fly_mission, legs_from_waypoints
from torchiso.uav.flight.jsbsim.envelopes import ENVELOPES, measured_envelope
from torchiso.uav.flight.pointmass import airframes
from torchiso.uav.flight.simulate import simulate
from torchiso.uav.geo import GeoOrigin
from torchiso.uav.vehicle import schedule, vehicle_params

CASE3_ORIGIN = GeoOrigin(36.6, -84.25, 400.0)
CASE3_LIFT_M, CASE3_GROUND_M = 500.0, 400.0


def jacksboro(directory: Path) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, GeoOrigin, float]]:
    files = sorted(directory.glob("*.waypoints"))
    first = legs_from_waypoints(files[0])
    out = []
    for f in files:
        m = legs_from_waypoints(f, origin=first.origin)
        ground = min(m.home[2], m.land_alt_m if np.isfinite(m.land_alt_m) else m.home[2],
                     float(m.waypoints_m[:, 2].min())) - 100.0
        out.append((f.stem, m.waypoints_m, m.ground_speeds_mps, m.acceptance_radius_m, m.origin, ground))
    return out


def case3(result: Path) -> list[tuple[str, np.ndarray, np.ndarray, None, GeoOrigin, float]]:
    record = json.loads(result.read_text())
    paths = torch.tensor([u["waypoints_m"] for u in record["uavs"]], dtype=torch.float64)
    plan = schedule(paths, vehicle_params([None] * len(paths), 40.0, 60.0),
                    float(record["feasibility"]["arrival_time_s"]))
    lifted = paths.numpy() + [0.0, 0.0, CASE3_LIFT_M]
    return [(f"uav{u + 1}", lifted[u], plan.ground_speed_mps[u].numpy(), None, CASE3_ORIGIN,
             CASE3_GROUND_M) for u in range(len(paths))]


def fly(name: str, aircraft: str, missions: list, wind: tuple[float, float]) -> dict:
    """JSBSim per UAV; the simulation of every UAV under both envelopes as one batch ``(2U, P)``."""
    t0 = time.process_time()
    flights = [fly_mission(pts, speeds, aircraft=aircraft, origin=origin, wind_mps=wind,
                           acceptance_radius_m=accept, ground_elevation_m=ground, dt=1 / 60)
               for _, pts, speeds, accept, origin, ground in missions]
    u_n = len(missions)
    paths = torch.tensor(np.stack([m[1] for m in missions]))  # (U, P, 3): one waypoint count
    speeds = torch.tensor(np.stack([m[2] for m in missions]))  # (U, S)
    envs = [ENVELOPES[aircraft]] * u_n + [measured_envelope(aircraft, 0.0)] * u_n
    frame = airframes(envs, 0.0, 1.0)  # every envelope gives its airspeeds
    sim = simulate(torch.cat([paths, paths]), frame, torch.cat([speeds, speeds]), wind_mps=wind,
                   dt_s=0.05, planned_arrival_s=max(f.planned_time_s for f in flights),
                   record_every_s=0.1)
    arrival = sim.arrival_s[0].tolist()
    rows = []
    for u, ((uav, pts, *_), f) in enumerate(zip(missions, flights, strict=True)):
        d = np.degrees(np.arctan2(np.diff(pts[:, 2]), np.hypot(*np.diff(pts[:, :2], axis=0).T)))
        rows.append({"uav": uav, "planned_s": f.planned_time_s, "jsbsim_s": f.arrival_time_s,
                     "sim_s": arrival[u], "sim_measured_s": arrival[u_n + u],
                     "gap_m": track_gap_m(f, sim, uav=u), "gap_measured_m": track_gap_m(f, sim, uav=u_n + u),
                     "steepest_descent_deg": float(d.min()),
                     "jsbsim_max_airspeed_mps": float(f.airspeed_mps.max()),
                     "sim_max_airspeed_mps": float(sim.max_airspeed_mps[0, u]),
                     "jsbsim_min_airspeed_mps": f.min_airspeed_mps,
                     "sim_min_airspeed_mps": float(sim.min_airspeed_mps[0, u])})
    spread = {k: max(r[k] for r in rows) - min(r[k] for r in rows)
              for k in ("jsbsim_s", "sim_s", "sim_measured_s")}
    print(f"\n{name}, {aircraft}, wind {wind} m/s (east, north) - {time.process_time() - t0:.0f} CPU-s")
    print(f"{'UAV':>5} {'plan s':>8} {'descent':>8} {'JSBSim-plan':>11} {'sim-plan':>9} {'sim-JSB':>8} "
          f"{'gap m':>6} {'sim0-JSB':>9} {'gap0 m':>7} {'Vmax J/s':>11} {'Vmin J/s':>11}")
    for r in rows:
        print(f"{r['uav']:>5} {r['planned_s']:>8.1f} {r['steepest_descent_deg']:>7.1f}° "
              f"{r['jsbsim_s'] - r['planned_s']:>+11.2f} {r['sim_s'] - r['planned_s']:>+9.2f} "
              f"{r['sim_s'] - r['jsbsim_s']:>+8.2f} {r['gap_m']:>6.1f} "
              f"{r['sim_measured_s'] - r['jsbsim_s']:>+9.2f} {r['gap_measured_m']:>7.1f} "
              f"{r['jsbsim_max_airspeed_mps']:>5.1f}/{r['sim_max_airspeed_mps']:<5.1f} "
              f"{r['jsbsim_min_airspeed_mps']:>5.1f}/{r['sim_min_airspeed_mps']:<5.1f}")
    print(f"arrival spread: JSBSim {spread['jsbsim_s']:.2f} s, simulation {spread['sim_s']:.2f} s "
          f"(with the measured limits {spread['sim_measured_s']:.2f} s)")
    return {"rows": rows, "spread_s": spread}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("jacksboro_dir", type=Path)
    p.add_argument("case3_result", type=Path)
    p.add_argument("--wind", type=float, nargs=2, action="append", metavar=("EAST", "NORTH"),
                   help="a steady wind (m/s, the air moves that way); repeat; default calm, 5 0, -5 0")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    winds = [tuple(w) for w in args.wind] if args.wind else [(0.0, 0.0), (5.0, 0.0), (-5.0, 0.0)]
    assert set(ENVELOPES) == {"etrainer25", "c172x"}
    out = {}
    for name, aircraft, missions in (("Jacksboro", "etrainer25", jacksboro(args.jacksboro_dir)),
                                     ("case 3", "c172x", case3(args.case3_result))):
        for wind in winds:
            out[f"{name}, wind {wind}"] = fly(name, aircraft, missions, wind)
    if args.out:
        args.out.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
