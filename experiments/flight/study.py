"""Plans flown in JSBSim and in the batched simulation, with and without the vehicle envelope, in
calm air and in a steady wind: does the fleet still arrive together, clear of the ground and of
the no-fly zone?

    OMP_NUM_THREADS=1 python experiments/flight/study.py [--draws 100] [--seed 0] [--skip-case3]

For the Jacksboro example (GWO, 50 x 100, as `torchiso plan` runs it) it plans four variants:
without the `[vehicle]` table, with it (calm air), with it and a 5 m/s wind from the west (the
plan made for that wind), and flies each plan's exported missions (read back with pymavlink) in
JSBSim on etrainer25, torchiso's small fixed-wing, in calm air and in that wind; and every plan
in the batched torch simulation on etrainer25's own climb and glide, once without gusts and
`--draws` times with gusts of 1 m/s. Per flight: the spread of the
arrival errors (each UAV's arrival less the time its legs are planned to take from where its
flight starts: the take-off is timed by the ground station, the rest by the plan), the lowest
clearance over the DEM, the deepest no-fly entry, the largest cross-track error and the lowest
airspeed. For paper case 3 it plans with and without the c172x's envelope and flies both in
JSBSim's c172x (local waypoints at the schedule's speeds; the case has no geographic origin).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from torchiso.uav import Scenario
from torchiso.uav.flight.jsbsim import FlightError, fly_mission, legs_from_waypoints
from torchiso.uav.flight.jsbsim.envelopes import ENVELOPES, measured_envelope
from torchiso.uav.flight.simulate import fly_plan
from torchiso.uav.geo import GeoOrigin
from torchiso.uav.mission import export_plan
from torchiso.uav.planner import plan
from torchiso.uav.vehicle import schedule, vehicle_params
from torchiso.uav.zones import ZoneSet

ROOT = Path(__file__).resolve().parents[2]
WIND = (5.0, 270.0)  # m/s, from the west: a tailwind on the west-to-east missions


def with_envelopes(sc: Scenario, make) -> Scenario:
    return dataclasses.replace(sc, uavs=tuple(dataclasses.replace(u, vehicle=make(u.vehicle))
                                              for u in sc.uavs))


def wind_vector(speed: float, from_deg: float) -> tuple[float, float]:
    frm = math.radians(from_deg)
    return (-speed * math.sin(frm), -speed * math.cos(frm))


def steepest_descent_deg(paths: torch.Tensor) -> float:
    d = paths[:, 1:] - paths[:, :-1]
    return math.degrees(float(torch.atan2(d[..., 2], torch.linalg.vector_norm(d[..., :2], dim=-1)).min()))


def track_checks(sc: Scenario, xs: list[np.ndarray]) -> tuple[float, float]:
    """The lowest clearance over the ground and the deepest no-fly entry of flown tracks (m)."""
    surface = sc.terrain.surface("cpu", torch.float64)
    zones = ZoneSet(sc.no_fly_zones, "cpu", torch.float64) if sc.no_fly_zones else None
    clear, depth = math.inf, 0.0
    for pts in xs:
        p = torch.as_tensor(pts, dtype=torch.float64)
        clear = min(clear, float((p[:, 2] - surface.height(p[:, 0], p[:, 1])).min()))
        if zones is not None:
            depth = max(depth, float(zones.penetration(p, terrain=surface).max()))
    return clear, depth


def fly_jsbsim(sc: Scenario, paths: torch.Tensor, wind: tuple[float, float], aircraft: str) -> dict:
    """Export the plan (fixed-wing), read every UAV's mission back and fly it in JSBSim."""
    rows, lost = [], []
    with tempfile.TemporaryDirectory() as tmp:
        export_plan(sc, paths, tmp, formats=["wpl"])
        files = sorted(Path(tmp).glob("*.waypoints"))
        for f in files:
            m = legs_from_waypoints(f, sc.origin)
            # JSBSim's flat ground below every waypoint; the DEM is checked after the flight
            ground = min(m.home[2], float(m.waypoints_m[:, 2].min()) - 100.0)
            try:
                r = fly_mission(m.waypoints_m, m.ground_speeds_mps, aircraft=aircraft, origin=sc.origin,
                                wind_mps=wind, ground_elevation_m=ground,
                                acceptance_radius_m=m.acceptance_radius_m)
            except FlightError as err:  # a flight that ends early is a result here
                lost.append(f"{f.stem}: {err}")
                continue
            rows.append(r)
    out = summarise(sc, rows)
    out["lost"] = lost
    return out


def summarise(sc: Scenario | None, rows: list) -> dict:
    errors = [r.arrival_time_s - r.planned_time_s for r in rows]
    out = {"errors_s": errors, "spread_s": max(errors) - min(errors),
           "xtrack_m": max(r.max_cross_track_m for r in rows),
           "alt_err_m": max(r.max_altitude_error_m for r in rows),
           "min_airspeed_mps": min(r.min_airspeed_mps for r in rows)}
    if sc is not None:
        tracks = []
        for r in rows:
            keep = (r.t_s >= 0) & (r.t_s <= r.arrival_time_s)
            tracks.append(np.stack([r.x_m[keep], r.y_m[keep], r.z_m[keep]], -1))
        out["clearance_m"], out["no_fly_m"] = track_checks(sc, tracks)
    return out


def fly_batched(sc: Scenario, paths: torch.Tensor, wind: tuple[float, float], draws: int,
                envelopes: list) -> dict:
    """The batched simulation on the aircraft's own climb and glide (the planning envelope keeps
    a margin inside them): one flight without gusts (JSBSim's conditions) and ``draws`` with."""
    physical = [measured_envelope("etrainer25", 0.0)] * sc.n_uavs
    steady = fly_plan(sc, paths, wind_mps=wind, envelopes=envelopes, airframe_envelopes=physical)
    r = fly_plan(sc, paths, draws=draws, wind_mps=wind, gust_mps=1.0, seed=0, envelopes=envelopes,
                 airframe_envelopes=physical)
    spread = r.spread_s
    return {"steady_s": float(steady.spread_s[0]), "median_s": float(spread.median()),
            "p95_s": float(spread.quantile(0.95)), "max_s": float(spread.max())}


def jacksboro(draws: int, seed: int) -> None:
    base = Scenario.from_file(ROOT / "examples" / "jacksboro.toml")
    env = base.uavs[0].vehicle
    calm_wind, tail = (0.0, 0.0), wind_vector(*WIND)
    variants = {
        "no envelope": with_envelopes(base, lambda e: None),
        "envelope, calm": base,
        "envelope, 5 m/s wind": with_envelopes(base, lambda e: dataclasses.replace(
            e, wind_speed_mps=WIND[0], wind_from_deg=WIND[1])),
    }
    print(f"Jacksboro, GWO 50 x 100, seed {seed}; JSBSim etrainer25; batched: {draws} draws, "
          "1 m/s gusts")
    print("| plan | cost | steepest descent | flown in | JSBSim spread of arrival errors s | "
          "JSBSim errors s (UAV 1-4) | cross-track max m | lowest clearance m | no-fly depth m | "
          "lowest airspeed m/s | batched spread s, no gusts | with 1 m/s gusts: median / p95 / max s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, sc in variants.items():
        t0 = time.perf_counter()
        r = plan(sc, "gwo", 50, 100, seed=seed)
        paths = r.paths.detach().double()
        # the batched flights fly the example's aircraft on its envelope's schedule (the plan's
        # own where it has one: calm or windy); JSBSim flies the plan's export
        frame = [u.vehicle or env for u in sc.uavs]
        for air_name, wind in (("calm", calm_wind), ("5 m/s W", tail)):
            j = fly_jsbsim(sc, paths, wind, "etrainer25")
            b = fly_batched(sc, paths, wind, draws, frame)
            errs = ", ".join(f"{e:+.1f}" for e in j["errors_s"])
            print(f"| {name} | {float(r.cost.total):.4f} | {steepest_descent_deg(paths):.1f}° | {air_name} | "
                  f"{j['spread_s']:.1f} | {errs} | {j['xtrack_m']:.1f} | {j['clearance_m']:.1f} | "
                  f"{j['no_fly_m']:.1f} | {j['min_airspeed_mps']:.1f} | {b['steady_s']:.1f} | "
                  f"{b['median_s']:.1f} / {b['p95_s']:.1f} / {b['max_s']:.1f} |", flush=True)
            for line in j["lost"]:
                print(f"<!-- {name}, {air_name}: lost in JSBSim: {line} -->", flush=True)
        print(f"<!-- {name}: {time.perf_counter() - t0:.0f} s -->", flush=True)


def case3(seed: int) -> None:
    c172 = ENVELOPES["c172x"]
    base = Scenario.paper_case(3)
    # any origin (the case is in a local frame), the paths 500 m higher over flat ground at 400 m:
    # the case's starts lie on its ground at 0 m
    origin, lift_m, ground_m = GeoOrigin(36.6, -84.25, 400.0), 500.0, 400.0
    print("\nPaper case 3, GWO 50 x 100; JSBSim c172x, local waypoints at the schedule's speeds")
    print("| plan | cost | coop | steepest climb / descent | JSBSim spread of arrival errors s | "
          "cross-track max m | lowest airspeed m/s |")
    print("|---|---|---|---|---|---|---|")
    for name, sc in (("no envelope", base), ("c172x envelope", with_envelopes(base, lambda e: c172))):
        r = plan(sc, "gwo", 50, 100, seed=seed)
        paths = r.paths.detach().double()
        plan_ = schedule(paths, vehicle_params([c172] * sc.n_uavs, sc.v_min, sc.v_max))
        lifted = paths.numpy() + np.array([0.0, 0.0, lift_m])
        rows = [fly_mission(lifted[u], plan_.ground_speed_mps[u].numpy(), aircraft="c172x",
                            origin=origin, ground_elevation_m=ground_m, dt=1 / 60)
                for u in range(sc.n_uavs)]
        s = summarise(None, rows)
        d = paths[:, 1:] - paths[:, :-1]
        angle = torch.atan2(d[..., 2], torch.linalg.vector_norm(d[..., :2], dim=-1)).rad2deg()
        print(f"| {name} | {float(r.cost.total):.4f} | {float(r.cost.coop):.3f} | "
              f"{float(angle.max()):+.1f}° / {float(angle.min()):+.1f}° | {s['spread_s']:.2f} | "
              f"{s['xtrack_m']:.1f} | {s['min_airspeed_mps']:.1f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-case3", action="store_true")
    args = ap.parse_args()
    jacksboro(args.draws, args.seed)
    if not args.skip_case3:
        case3(args.seed)


if __name__ == "__main__":
    main()
