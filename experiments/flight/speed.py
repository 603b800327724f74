"""Speed of the batched flight simulation against a Python loop over the same model, one run.

The Jacksboro mission (examples/jacksboro.toml, planned once: GWO, 50 x 100, seed 0, or read
from a ``result.json``) flown by ``--fleets`` fleets of its 4 UAVs at 10 Hz with gusts, as one
tensor ``(fleets, 4, ...)``; then the same simulation called in a Python loop, one fleet at a
time (``(1, 4, ...)``) and one UAV at a time (``(1, 1, ...)``), over ``--loop-fleets`` fleets and
extrapolated per fleet. Both fly until every aircraft has arrived. Reports seconds, aircraft-steps
per second and the ratios side by side.

    OMP_NUM_THREADS=1 python experiments/flight/speed.py [--fleets 1000] [--loop-fleets 2]
        [--dtype float32] [--device cpu] [--result result.json] [--out speed.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch

from torchiso.uav import Scenario
from torchiso.uav.flight.simulate import fly_plan
from torchiso.uav.planner import Planner
from torchiso.uav.report import plan_record

ROOT = Path(__file__).resolve().parents[2]


def jacksboro(result: str | None) -> tuple[Scenario, torch.Tensor, float]:
    sc = Scenario.from_file(ROOT / "examples" / "jacksboro.toml")
    if result is not None:
        record = json.loads(Path(result).read_text())
    else:
        record = plan_record(Planner(sc, "gwo", 50, 100, seed=0, dtype=torch.float64).run())
    paths = torch.tensor([u["waypoints_m"] for u in record["uavs"]], dtype=torch.float64)
    return sc, paths, float(record["feasibility"]["arrival_time_s"])


def timed(fn) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    if torch.cuda.is_available():
        torch.cuda.synchronize()
    return time.perf_counter() - t, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", type=int, default=1000)
    ap.add_argument("--loop-fleets", type=int, default=2)
    ap.add_argument("--gust", type=float, default=1.0)
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--result", default=None, help="a Jacksboro result.json (default: plan it)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    sc, paths, arrival = jacksboro(a.result)
    dtype = getattr(torch, a.dtype)
    common = dict(gust_mps=a.gust, arrival_s=arrival, device=a.device, dtype=dtype)
    u_n = sc.n_uavs

    fly_plan(sc, paths, draws=2, max_time_s=5.0, **common)  # warm-up: allocator, kernels
    batch_s, batch = timed(lambda: fly_plan(sc, paths, draws=a.fleets, seed=0, **common))
    loop_s, fleets = timed(lambda: [fly_plan(sc, paths, draws=1, seed=1 + k, **common)
                                    for k in range(a.loop_fleets)])
    # one UAV at a time: the scenario's plan, a one-UAV fleet each (the same model and commands)
    one_s = 0.0
    for u in range(u_n):
        alone = Scenario.make([sc.uavs[u].start], [sc.uavs[u].target], [sc.uavs[u].safe_altitude],
                              terrain=sc.terrain, space=sc.space, space_min=sc.space_min,
                              v_min=sc.v_min, v_max=sc.v_max, zones=sc.zones, origin=sc.origin,
                              clearance_m=sc.clearance_m, n_waypoints=sc.n_waypoints)
        s, _ = timed(lambda u=u, alone=alone: [fly_plan(alone, paths[u:u + 1], draws=1, seed=1 + k,
                                                        **common) for k in range(a.loop_fleets)])
        one_s += s
    per_fleet = {"batched": batch_s / a.fleets, "loop over fleets": loop_s / a.loop_fleets,
                 "loop over fleets and UAVs": one_s / a.loop_fleets}
    steps = batch.steps
    out = {
        "command": f"OMP_NUM_THREADS=1 python experiments/flight/speed.py --fleets {a.fleets} "
                   f"--loop-fleets {a.loop_fleets} --dtype {a.dtype} --device {a.device}",
        "machine": f"{platform.processor() or platform.machine()}, torch {torch.__version__}, "
                   f"{torch.get_num_threads()} threads, {a.device}",
        "fleets": a.fleets, "uavs": u_n, "dt_s": batch.dt_s, "steps": steps,
        "mission_s": steps * batch.dt_s, "planned_arrival_s": arrival,
        "seconds": {"batched": batch_s, "loop over fleets": loop_s, "loop over fleets and UAVs": one_s},
        "seconds_per_fleet": per_fleet,
        "aircraft_steps_per_s": {k: u_n * steps / v for k, v in per_fleet.items()},
        "batched_speedup": {k: v / per_fleet["batched"] for k, v in per_fleet.items()},
        "loop_fleet_steps": [f.steps for f in fleets],
        "spread_s": batch.to_dict()["fleet"]["arrival_spread_s"],
    }
    print(json.dumps(out, indent=1))
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
