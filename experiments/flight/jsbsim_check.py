"""Fly a plan's exported ``.waypoints`` files in JSBSim and print, per UAV, how the flight departs
from the plan.

    python -m torchiso plan --scenario examples/jacksboro.toml --export DIR
    python experiments/flight/jsbsim_check.py DIR [--aircraft etrainer25] [--wind E N] [--dt S]

Each ``DIR/*.waypoints`` file is read with pymavlink (``legs_from_waypoints``) and flown by
``fly_mission`` from its take-off point to its last waypoint, every UAV in the local frame of the
first file's home. JSBSim's flat ground lies below the lowest of the home, the landing site and
the lowest waypoint less 100 m. Printed per UAV: the time planned (the horizontal legs at their
commanded ground speeds), the arrival flown at the last waypoint, their difference, the largest
cross-track and altitude errors against the exported polyline, the steepest descent of the plan's
legs, the highest ground speed and the lowest airspeed flown, and the CPU seconds; for the fleet,
the spread of the arrivals (latest minus earliest).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from torchiso.uav.flight.jsbsim import AIRCRAFT, fly_mission, legs_from_waypoints


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("directory", type=Path)
    p.add_argument("--aircraft", default="etrainer25", choices=sorted(AIRCRAFT))
    p.add_argument("--wind", type=float, nargs=2, default=(0.0, 0.0), metavar=("EAST", "NORTH"),
                   help="steady wind velocity, m/s (the air moves that way)")
    p.add_argument("--dt", type=float, default=1.0 / 120.0)
    args = p.parse_args(argv)
    files = sorted(args.directory.glob("*.waypoints"))
    if not files:
        print(f"error: no .waypoints files in {args.directory}", file=sys.stderr)
        return 2
    origin = legs_from_waypoints(files[0]).origin
    print(f"{len(files)} missions from {args.directory}, aircraft {args.aircraft}, wind "
          f"({args.wind[0]:g}, {args.wind[1]:g}) m/s, dt {args.dt:.5g} s")
    print(f"{'uav':<8}{'legs':>5}{'planned/s':>11}{'arrival/s':>11}{'diff/s':>9}{'xtrack/m':>10}"
          f"{'alt err/m':>11}{'descent/deg':>13}{'max Vg':>8}{'min V':>7}{'cpu/s':>7}")
    arrivals = []
    for f in files:
        m = legs_from_waypoints(f, origin)
        ground = min(m.home[2], m.land_alt_m, float(m.waypoints_m[:, 2].min()) - 100.0)
        t0 = time.process_time()
        r = fly_mission(m.waypoints_m, m.ground_speeds_mps, aircraft=args.aircraft, origin=origin,
                        wind_mps=args.wind, ground_elevation_m=ground,
                        acceptance_radius_m=m.acceptance_radius_m, dt=args.dt)
        cpu = time.process_time() - t0
        arrivals.append(r.arrival_time_s)
        d = np.diff(m.waypoints_m, axis=0)
        descent = math.degrees(float(np.min(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))))
        print(f"{f.stem:<8}{len(m.ground_speeds_mps):>5}{r.planned_time_s:>11.1f}{r.arrival_time_s:>11.1f}"
              f"{r.arrival_time_s - r.planned_time_s:>9.1f}{r.max_cross_track_m:>10.1f}"
              f"{r.max_altitude_error_m:>11.1f}{descent:>13.1f}{r.ground_speed_mps.max():>8.1f}"
              f"{r.min_airspeed_mps:>7.1f}{cpu:>7.1f}", flush=True)
    print(f"arrival spread: {max(arrivals) - min(arrivals):.1f} s "
          f"(earliest {min(arrivals):.1f} s, latest {max(arrivals):.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
