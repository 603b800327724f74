"""Throughput of the UAV path cost (paths evaluated per second).

Usage: python experiments/speed/cost.py [--paths 65536] [--dtype float32]
       [--device cpu] [--threads N] [--case 1]

Times ``PlanningProblem.evaluate`` (the full fleet cost, paper case 1 by default: 3 UAVs, n = 10 waypoints
(12 points), default samples per segment, 6 peaks), ``PlanningProblem.path_terms`` (single-path
terms) and ``PlanningProblem.fleet_fitness`` (co-evolution fitness incl. decoding) and prints
UAV paths per second for each.
"""

from __future__ import annotations

import argparse
import time

import torch

from torchiso.uav import PlanningProblem, Scenario


def _rate(fn, n_paths: int, device: torch.device, repeat: int = 10) -> float:
    fn()  # warm up
    if device.type == "cuda":
        torch.cuda.synchronize()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - t0)
    return n_paths / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=65536, help="UAV paths per call (approx.)")
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    ap.add_argument("--case", type=int, default=1, choices=[1, 2, 3], help="the paper's case")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    dtype = getattr(torch, args.dtype)
    device = torch.device(args.device)
    sc = Scenario.paper_case(args.case)
    problem = PlanningProblem(sc, device=device, dtype=dtype)
    enc = problem.encoding
    lo, hi = problem.bounds()
    u = sc.n_uavs
    g = torch.Generator(device=device).manual_seed(0)

    fleets = max(1, args.paths // u)
    x = lo + (hi - lo) * torch.rand((fleets, u, enc.dim), generator=g, device=device, dtype=dtype)
    paths = enc.decode(x)
    n_paths = fleets * u
    print(
        f"device={device} dtype={args.dtype} threads={torch.get_num_threads()} "
        f"points/path={sc.n_points} samples/segment={sc.samples_per_segment} "
        f"peaks={len(sc.terrain.peaks)} paths/call={n_paths}"
    )
    r = _rate(lambda: problem.evaluate(paths), n_paths, device)
    print(f"evaluate        {r:12.0f} paths/s")
    r = _rate(lambda: problem.path_terms(paths), n_paths, device)
    print(f"path_terms      {r:12.0f} paths/s")
    r = _rate(lambda: problem.evaluate(enc.decode(x)), n_paths, device)
    print(f"decode+evaluate {r:12.0f} paths/s")

    pop = 50
    batch = max(1, args.paths // (u * pop))
    xp = lo[:, None] + (hi - lo)[:, None] * torch.rand(
        (batch, u, pop, enc.dim), generator=g, device=device, dtype=dtype
    )
    reps = xp[:, :, 0]
    r = _rate(lambda: problem.fleet_fitness(xp, reps), batch * u * (pop + 1), device)
    print(f"fleet_fitness   {r:12.0f} paths/s (incl. decode; N={pop}, batch={batch})")


if __name__ == "__main__":
    main()
