"""The fused kernels of this checkout against another commit's, side by side in one process.

    python experiments/speed/kernel_ab.py --base 073b5b6 [--per-uav 16666] [--repeats 15]
                                          [--cases case3 planned anisotropic zoned]

Each case's arguments are captured from a real ``fleet_fitness`` call of this checkout (the
decoding's ``plane_paths`` and the terms' ``analytic_terms``), then replayed on both modules
alternately, call by call, so that a loaded machine slows both alike; the other commit's
``torchiso/uav/fused/kernels.py`` is loaded from git into a temporary folder. Both modules are first
compiled into numba's disk cache by a subprocess (``--warm``), and the measuring process loads them
from there, as a run after the first does: a kernel compiled in the measuring process itself ran up
to 3x slower than the same kernel loaded from the cache (073b5b6's float32 decoding: 44 against 18
ms). Reported per kernel: medians and bests of the repeats, their ratios, and whether the two
modules wrote the same bits. Cases: ``case3`` (random decision vectors within the bounds),
``planned`` (a converged swarm: a short GWO plan's best fleet, perturbed by 2% of the box),
``anisotropic`` (case 3's peaks wider along x than y: the cones stand apart from eq. 2's bound) and
``zoned`` (case 3 with two no-fly zones and a threat site, ``fused.py``'s ``zoned_case``).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from torchiso.uav import PlanningProblem, Scenario, fused
from torchiso.uav.fused import kernels
from torchiso.uav.ground.analytic import Peak
from torchiso.uav.planner import plan

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from fused import machine, population, zoned_case  # noqa: E402


def base_kernels(commit: str, folder: Path):
    """The other commit's kernels module, imported from a copy in ``folder`` (written once)."""
    path = folder / "kernels_base.py"
    if not path.exists():
        src = subprocess.run(["git", "show", f"{commit}:torchiso/uav/fused/kernels.py"], cwd=ROOT,
                             check=True, capture_output=True, text=True).stdout
        path.write_text(src)
    # imported by name (numba's cache finds a kernel's module again by its name)
    sys.path.insert(0, str(folder))
    return importlib.import_module("kernels_base")


def anisotropic_case() -> Scenario:
    sc = Scenario.paper_case(3)
    peaks = tuple(Peak(p.height, p.center, (1.3 * p.slope_km[0], 0.8 * p.slope_km[1]))
                  for p in sc.terrain.peaks)
    return dataclasses.replace(sc, terrain=dataclasses.replace(sc.terrain, peaks=peaks))


def planned(problem: PlanningProblem, n: int, seed: int = 2) -> torch.Tensor:
    best = plan(problem.scenario, "gwo", pop_size=20, iters=15, seed=seed, dtype=problem.dtype).best_x
    lo, hi = problem.bounds()
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn((1, problem.n_uavs, n, lo.shape[-1]), generator=g, dtype=lo.dtype)
    x = best.reshape(1, problem.n_uavs, 1, -1) + 0.02 * (hi - lo)[:, None] * noise
    return torch.minimum(torch.maximum(x, lo[:, None]), hi[:, None])


CASES = {"case3": (lambda: Scenario.paper_case(3), population),
         "planned": (lambda: Scenario.paper_case(3), planned),
         "anisotropic": (anisotropic_case, population),
         "zoned": (zoned_case, population)}


def captured_calls(scenario: Scenario, fleet, dtype: torch.dtype, per_uav: int) -> list[tuple[str, tuple]]:
    """The kernels' names and arguments of one ``fleet_fitness`` call."""
    calls: list[tuple[str, tuple]] = []
    real = fused.timed_first

    def grab(name, fn, *args):
        calls.append((name, args))
        return real(name, fn, *args)

    problem = PlanningProblem(scenario, dtype=dtype)
    x = fleet(problem, per_uav)
    reps = x[:, :, 0]
    rep = problem.representative_terms(reps)
    fused.timed_first = grab
    try:
        problem.fleet_fitness(x, reps, rep_terms=rep)
    finally:
        fused.timed_first = real
    return calls


def warm(args: argparse.Namespace, folder: Path) -> None:
    """Compile both modules' kernels for every case's signatures into numba's disk caches."""
    modules = {"base": base_kernels(args.base, folder), "this": kernels}
    for case in args.cases:
        make, fleet = CASES[case]
        for dtype in (torch.float32, torch.float64):
            for name, call in captured_calls(make(), fleet, dtype, 700):
                for module in modules.values():
                    getattr(module, name)(*[np.array(a, copy=True) if isinstance(a, np.ndarray) else a
                                            for a in call])


def compare(name: str, args: tuple, modules: dict, repeats: int) -> dict:
    outs = {}
    for side, module in modules.items():
        copied = [np.array(a, copy=True) if isinstance(a, np.ndarray) else a for a in args]
        getattr(module, name)(*copied)
        outs[side] = copied
    same = all(np.array_equal(a, b) for a, b in zip(outs["base"], outs["this"], strict=True)
               if isinstance(a, np.ndarray))
    times: dict[str, list[float]] = {side: [] for side in modules}
    for _ in range(repeats):
        for side, module in modules.items():
            t0 = time.perf_counter()
            getattr(module, name)(*outs[side])
            times[side].append(time.perf_counter() - t0)
    med = {side: statistics.median(v) for side, v in times.items()}
    best = {side: min(v) for side, v in times.items()}
    return {"same_bits": same, "median_s": med, "best_s": best,
            "ratio_median": med["base"] / med["this"], "ratio_best": best["base"] / best["this"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the commit to compare against")
    ap.add_argument("--per-uav", type=int, default=16666, help="individuals per UAV (6 UAVs)")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", help="write the results as JSON to this file")
    ap.add_argument("--warm", help=argparse.SUPPRESS)  # the folder to compile into (subprocess)
    args = ap.parse_args()
    if args.warm:
        warm(args, Path(args.warm))
        return
    torch.set_num_threads(args.threads)
    fused.load()
    import numba

    numba.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, __file__, "--base", args.base, "--cases", *args.cases,
                        "--warm", tmp], check=True)
        modules = {"base": base_kernels(args.base, Path(tmp)), "this": kernels}
        print(machine(), f"base {args.base}", flush=True)
        rows = []
        for case in args.cases:
            make, fleet = CASES[case]
            for dtype in (torch.float32, torch.float64):
                for name, call in captured_calls(make(), fleet, dtype, args.per_uav):
                    got = compare(name, call, modules, args.repeats)
                    row = {"case": case, "dtype": str(dtype).removeprefix("torch."), "kernel": name,
                           "paths": 6 * args.per_uav, **got}
                    rows.append(row)
                    med = got["median_s"]
                    bits = "same" if got["same_bits"] else "DIFFER"
                    print(f"{case:12s} {row['dtype']:8s} {name:15s} bits {bits}"
                          f"  base {med['base'] * 1e3:7.1f} ms  this {med['this'] * 1e3:7.1f} ms"
                          f"  {got['ratio_median']:.2f}x (best {got['ratio_best']:.2f}x)", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f}")
    if args.out:
        report = {"machine": machine(), "base": args.base, "rows": rows}
        Path(args.out).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
