"""Case 3's co-evolution fitness on the CPU: eager torch, torch.compile (chunked) and the fused kernel.

Usage: python experiments/speed/fused.py [--threads 2] [--repeat 5] [--sizes 10000 100000 1000000]
       [--min-seconds 1.0] [--no-compile] [--quick] [--cpu-time]

One process, the modes alternating call by call at each size and dtype, so that a loaded machine
weighs on all of them alike; medians and the ratios to eager, over ``--repeat`` calls of each mode
or as many more as the fastest mode needs to add up to ``--min-seconds`` (the count is printed).
``PlanningProblem.fleet_fitness`` of a population ``(1, U, N, D)`` against representatives whose
terms are computed once (as the planner does), paths = ``U N``. Modes: ``eager``
(``TORCHISO_FUSED=0``), ``compiled`` (one ``torch.compile`` of the call on fixed chunks of 10,002
paths, looped, as ``run.py`` measures it; compile time excluded), ``fused`` (the default dispatch:
the kernel above ``MIN_PATHS``). Also: the elevation-grid case (case 3 over a grid sampled from
its terrain), case 3 with declared zones (:func:`zoned_case`), where the kernel starts to pay
(small batches, forced), eager measured before any kernel ran against after (numba's threads
beside torch's), and the first call's time with a cold and a warm numba cache (subprocesses).
"""

from __future__ import annotations

# first, as the CLI: its process settings (OpenMP's spin, huge pages) precede torch's load
import torchiso  # noqa: F401

# isort: split
import argparse
import dataclasses
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

from torchiso.uav import PlanningProblem, Scenario, fused

CHUNK_PER_UAV = 1667  # 10,002 paths of case 3's six UAVs


def machine() -> str:
    model = "?"
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "?")
    except OSError:
        pass
    import numba

    return (f"{platform.machine()} {model}, {os.cpu_count()} cores, torch {torch.__version__} "
            f"threads={torch.get_num_threads()} ISA={torch.backends.cpu.get_cpu_capability()}, "
            f"numba {numba.__version__}, load average {os.getloadavg()[0]:.2f}")


def grid_case() -> Scenario:
    """Case 3 over an elevation grid (250 m cells) sampled from its own terrain, lowered so that
    the starts clear it."""
    from torchiso.uav.ground.elevation import RasterTerrain
    from torchiso.uav.ground.grid import ElevationGrid

    sc = Scenario.paper_case(3)
    x_m, y_m, _ = sc.space
    step = 250.0
    xs = np.arange(-500.0, x_m + 500.0, step)
    ys = np.arange(-500.0, y_m + 500.0, step)
    gx, gy = np.meshgrid(xs, ys[::-1])
    h = sc.terrain.height(torch.tensor(gx), torch.tensor(gy)).numpy() - sc.clearance_m - 5.0
    grid = ElevationGrid.regular(h, xs[0] - step / 2, ys[0] - step / 2, step, step)
    return dataclasses.replace(sc, terrain=RasterTerrain(grid))


def zoned_case() -> Scenario:
    """Case 3 with two no-fly zones (a circle up to 400 m, a square 150 m above the ground) and a
    threat site across its paths."""
    from torchiso.uav.zones import CircleZone, PolygonZone

    square = ((30_000.0, 30_000.0), (60_000.0, 30_000.0), (60_000.0, 60_000.0), (30_000.0, 60_000.0))
    return dataclasses.replace(Scenario.paper_case(3), zones=(
        CircleZone(center_m=(20_000.0, 60_000.0), radius_m=8_000.0, ceiling_m=400.0),
        PolygonZone(rings_m=(square,), ceiling_m=150.0, altitude_ref="agl"),
        CircleZone(center_m=(70_000.0, 30_000.0), radius_m=9_000.0, kind="threat")))


def population(problem: PlanningProblem, n: int, seed: int = 0) -> torch.Tensor:
    lo, hi = problem.bounds()
    g = torch.Generator().manual_seed(seed)
    return lo[:, None] + (hi - lo)[:, None] * torch.rand((1, problem.n_uavs, n, lo.shape[-1]),
                                                        generator=g, dtype=lo.dtype)


def modes(problem: PlanningProblem, x: torch.Tensor, compiled) -> dict:
    reps = x[:, :, 0]
    rep = problem.representative_terms(reps)

    def eager():
        os.environ[fused.ENV] = "0"
        return problem.fleet_fitness(x, reps, rep_terms=rep)

    def fused_call():
        os.environ[fused.ENV] = "auto"
        return problem.fleet_fitness(x, reps, rep_terms=rep)

    out = {"eager": eager, "fused": fused_call}
    if compiled is not None:
        def comp():
            os.environ[fused.ENV] = "0"
            return torch.cat([compiled(c, reps, rep_terms=rep)
                              for c in x.split(CHUNK_PER_UAV, dim=2)], dim=2)
        out["compiled"] = comp
    return out


CLOCK = time.perf_counter
MAX_REPEAT = 200


def alternate(calls: dict, repeat: int, min_s: float = 0.0) -> dict[str, float]:
    """Medians of ``repeat`` alternating calls of each, or more: enough that the fastest call's
    timings add up to ``min_s`` seconds (a 7 ms call's median of three says little)."""
    fastest = float("inf")
    for fn in calls.values():
        fn()  # warm up (and compile)
        t0 = CLOCK()
        fn()
        fastest = min(fastest, CLOCK() - t0)
    repeat = max(repeat, min(MAX_REPEAT, math.ceil(min_s / max(fastest, 1e-9))))
    times: dict[str, list[float]] = {k: [] for k in calls}
    for _ in range(repeat):
        for name, fn in calls.items():
            t0 = CLOCK()
            fn()
            times[name].append(CLOCK() - t0)
    CALLS["last"] = repeat
    return {k: statistics.median(v) for k, v in times.items()}


CALLS = {"last": 0}  # how many calls of each mode the last alternation timed


def report(label: str, n_paths: int, med: dict[str, float]) -> None:
    base = med["eager"]
    parts = [f"{k} {n_paths / v:.3e}/s ({base / v:.2f}x)" for k, v in med.items()]
    print(f"{label:28s} paths={n_paths:>8d}  " + "  ".join(parts) + f"  [{CALLS['last']} calls]",
          flush=True)


FIRST_CALL = """
import os, time, torch
t0 = time.perf_counter()
from torchiso.uav import PlanningProblem, Scenario, fused
sc = Scenario.paper_case(3)
for dt in (torch.float32, torch.float64):
    p = PlanningProblem(sc, dtype=dt)
    lo, hi = p.bounds()
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand((1, 6, 1000, lo.shape[-1]), dtype=dt)
    t = time.perf_counter()
    p.fleet_fitness(x, x[:, :, 0])
    print(f"{dt}: first fused fleet_fitness {time.perf_counter() - t:.2f} s")
print("kernels:", {k: round(v, 2) for k, v in fused.first_call_s().items()})
"""


def first_calls() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, TORCHISO_FUSED="1")
        for state in ("cold", "warm"):
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True)
            lines = (r.stdout + r.stderr).strip().splitlines()
            print(f"first call, {state} numba cache ({time.perf_counter() - t0:.1f} s in all): "
                  + "; ".join(ln for ln in lines if "first" in ln or "kernels" in ln), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--min-seconds", type=float, default=1.0,
                    help="repeat a size's calls until the fastest mode's add up to this (at least --repeat)")
    ap.add_argument("--no-compile", action="store_true", help="skip torch.compile")
    ap.add_argument("--quick", action="store_true", help="10^4 and 10^5 only, 3 repeats")
    ap.add_argument("--cpu-time", action="store_true",
                    help="time by the process's CPU time (with --threads 1: paths per second per core, "
                         "robust to other processes' load)")
    args = ap.parse_args()
    global CLOCK
    if args.cpu_time:
        CLOCK = time.process_time
    if args.quick:
        args.sizes, args.repeat = [s for s in args.sizes if s <= 100_000], 3
    torch.set_num_threads(args.threads)
    print(machine(), flush=True)
    sc3 = Scenario.paper_case(3)
    u = sc3.n_uavs

    # eager before any kernel ran, for the comparison after
    p32 = PlanningProblem(sc3, dtype=torch.float32)
    x0 = population(p32, 10_000 // u)
    before = alternate({"eager": modes(p32, x0, None)["eager"]}, args.repeat)["eager"]

    for dtype in (torch.float32, torch.float64):
        problem = PlanningProblem(sc3, dtype=dtype)
        compiled = None if args.no_compile else torch.compile(problem.fleet_fitness, dynamic=False)
        for size in args.sizes:
            n = size // u
            x = population(problem, n)
            report(f"case 3 {str(dtype)[6:]}", u * n,
                   alternate(modes(problem, x, compiled), args.repeat, args.min_seconds))
        if compiled is not None:
            torch._dynamo.reset()

    after = alternate({"eager": modes(p32, x0, None)["eager"]}, args.repeat)["eager"]
    print(f"eager case 3 float32 at 10^4 before any kernel ran {x0.numel() // x0.shape[-1] / before:.3e}/s, "
          f"after {x0.numel() // x0.shape[-1] / after:.3e}/s ({before / after:.2f}x)", flush=True)

    for label, scenario in (("grid case 3", grid_case()), ("zoned case 3", zoned_case())):
        for dtype in (torch.float32, torch.float64):
            problem = PlanningProblem(scenario, dtype=dtype)
            for size in [s for s in args.sizes if s <= 100_000]:
                n = size // u
                x = population(problem, n)
                report(f"{label} {str(dtype)[6:]}", u * n,
                       alternate(modes(problem, x, None), args.repeat, args.min_seconds))

    # where the kernel starts to pay: forced below the threshold
    for size in (300, 1000, 2000, 4000, 8000):
        n = size // u
        x = population(p32, n)
        calls = modes(p32, x, None)
        reps = x[:, :, 0]
        rep = p32.representative_terms(reps)

        def forced(x=x, reps=reps, rep=rep):
            os.environ[fused.ENV] = "1"
            return p32.fleet_fitness(x, reps, rep_terms=rep)

        report("small batches, float32", u * n,
               alternate({"eager": calls["eager"], "fused (forced)": forced}, args.repeat * 4))
    os.environ.pop(fused.ENV, None)
    import numba

    print(f"numba threading layer {numba.threading_layer()}, threads {numba.get_num_threads()}; "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    first_calls()


if __name__ == "__main__":
    main()
