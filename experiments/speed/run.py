"""Speed and memory of torchiso on one device: UAV path evaluations per second, one ISO generation,
the paper protocols' wall times, and the planner's peak memory per individual.

    python experiments/speed/run.py --device cpu|cuda --out FILE.json [--quick]

The README.md beside it is rendered from the JSON by ``python experiments/speed/report.py``.

Sections (all timings are medians of a fixed number of repeats, after a warm-up
call below 10^5 paths):

1. ``PlanningProblem.fleet_fitness`` of paper case 3 (U = 6 UAVs) on ``(U, N, D)`` decision vectors with fixed
   representatives, total paths ``U N`` from 10^2 to 10^6, float32 and float64; eager (the default
   route: ``fused`` where the fused CPU kernel took the calls, from ``MIN_PATHS`` paths with numba
   installed, ``eager`` where torch did), compiled
   (``maybe_compile(problem.fleet_fitness, True, dynamic=False)``, a fresh static-shape compilation per
   size, compile time reported apart) and compiled on fixed chunks of ``CHUNK_PATHS`` paths looped
   by the caller (as ``Planner(compile=True, chunk_size=...)`` would run it; the last chunk is
   padded; CPU only). On the CPU the whole-batch compilation stops at ``CPU_COMPILE_MAX_PATHS``
   (beyond, one compiled call's intermediates grow with the batch; the chunked mode covers the
   large sizes). ``--quick`` compiles float32 only, and on CUDA only the largest size.
2. One ``ISO(...).step(sphere)`` generation for ``N x 30`` from 30 to 10^6 individuals.
3. Wall time of the case-3 default plan (ISO, 50 per UAV, 100 generations), of the Table 3
   protocol (``run_study()`` defaults) and of the comparison protocol
   (``run_comparison(paper_case(3))`` defaults); the last two not with ``--quick``.
4. Peak memory: CUDA ``max_memory_allocated``; CPU the process peak RSS (``VmHWM``), reset
   between measurements through ``/proc/self/clear_refs`` (checked at start; where it does not
   work each measurement runs in a fresh subprocess). Peak bytes per path point of one
   ``fleet_fitness`` call (what ``BYTES_PER_PATH_POINT`` of the planner's memory model stands
   for), and per individual of one planner generation at N = 10^3 .. 10^6 per UAV under the
   default memory budget; the 10^6 run also gives seconds per generation. The optimizer's own
   step (``ask``: ISO's proposal) is measured apart so the two peaks can be compared.

The machine may be shared: the load average before and after is recorded.
"""

from __future__ import annotations

import argparse
import ctypes
import functools
import gc
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

import torchiso
from torchiso.core.compile import maybe_compile
from torchiso.problems.benchmarks import FUNCTIONS
from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav import fused as fused_route
from torchiso.uav.planner import BYTES_PER_PATH_POINT, Planner, plan

CHUNK_PATHS = 10_002  # paths per compiled chunk (1667 per UAV): the fastest compiled size measured
CPU_COMPILE_MAX_PATHS = 100_000
TOTAL_PATHS = (100, 1_000, 10_000, 100_000, 1_000_000)
ISO_SIZES = (30, 1_000, 10_000, 100_000, 1_000_000)
PLANNER_SIZES = (1_000, 10_000, 100_000, 1_000_000)
TARGETS = {
    "cpu_compiled": 1e6,
    "cpu_eager": 1e5,
    "cpu_fused": 1.5e6,
    "iso_1e6_s": 1.0,
    "cuda_paths": 1e8,
}


# -- memory --------------------------------------------------------------------------------
def _status(key: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise KeyError(key)


def _trim() -> None:
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


class Peak:
    """Peak memory above the level at :meth:`reset`, in bytes, on one device."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.base = 0

    def current(self) -> int:
        if self.device.type == "cuda":
            return torch.cuda.memory_allocated(self.device)
        return _status("VmRSS")

    def reset(self) -> None:
        _trim()
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
            torch.cuda.reset_peak_memory_stats(self.device)
        else:
            with open("/proc/self/clear_refs", "w") as fh:
                fh.write("5")
        self.base = self.current()

    def peak(self) -> int:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
            return torch.cuda.max_memory_allocated(self.device) - self.base
        return _status("VmHWM") - self.base


def clear_refs_works() -> bool:
    """Whether writing 5 to /proc/self/clear_refs resets VmHWM here."""
    try:
        p = Peak(torch.device("cpu"))
        p.reset()
        x = torch.ones(64 * 2**20 // 4)
        x += 1
        del x
        high = p.peak()
        p.reset()
        return high > 48 * 2**20 and p.peak() < 16 * 2**20
    except OSError:
        return False


# -- timing --------------------------------------------------------------------------------
def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def median_time(fn: Callable[[], Any], reps: int, device: torch.device) -> float:
    times = []
    for _ in range(reps):
        sync(device)
        t = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def first_call(fn: Callable[[], Any], device: torch.device) -> float:
    sync(device)
    t = time.perf_counter()
    fn()
    sync(device)
    return time.perf_counter() - t


def case3_inputs(n: int, device: torch.device, dtype: torch.dtype):
    sc = Scenario.paper_case(3)
    problem = PlanningProblem(sc, device=device, dtype=dtype)
    lo, hi = problem.bounds()
    g = torch.Generator(device=device).manual_seed(0)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand(
        (sc.n_uavs, n, problem.dim), generator=g, device=device, dtype=dtype)
    reps = lo + (hi - lo) * torch.rand((sc.n_uavs, problem.dim), generator=g, device=device,
                                       dtype=dtype)
    return sc, problem, x, reps


# -- 1. fitness ------------------------------------------------------------------------------
def bench_fitness(device: torch.device, quick: bool, log: Callable[[str], None]) -> dict:
    rows: list[dict] = []
    notes: list[str] = []
    totals = TOTAL_PATHS
    compile_max = CPU_COMPILE_MAX_PATHS if device.type == "cpu" else max(totals)
    if compile_max < max(totals):
        notes.append(
            f"compiled (whole batch) skipped above {compile_max} paths on the CPU, where one "
            "call's intermediates grow with the batch; 'compiled_chunked' (fixed chunks of "
            f"{CHUNK_PATHS} paths) covers the large sizes")
    for dtype in (torch.float32, torch.float64):
        dname = str(dtype).removeprefix("torch.")
        chunked = None
        for total in totals:
            sc, problem, x, reps = case3_inputs(max(2, -(-total // 6)), device, dtype)
            n = x.shape[-2]
            paths = sc.n_uavs * n
            nreps = 3 if paths >= 1_000_000 else 5
            if quick:
                nreps = min(nreps, 3)
            eager = functools.partial(problem.fleet_fitness, x, reps)
            if paths < 100_000:  # warm-up; above, one call's overhead is negligible
                eager()
            kernel_calls = fused_route.routes["fused"]
            t = median_time(eager, nreps, device)
            mode = "fused" if fused_route.routes["fused"] > kernel_calls else "eager"
            rows.append(dict(mode=mode, dtype=dname, n_per_uav=n, paths=paths, reps=nreps,
                             median_s=t, paths_per_s=paths / t))
            log(f"fitness {mode:8} {dname} paths={paths:>8} {paths / t:12.0f} paths/s")
            # --quick compiles float32 only, and on CUDA only the largest size
            compile_here = paths <= compile_max and not (quick and (
                dtype != torch.float32 or (device.type == "cuda" and paths < max(totals))))
            if compile_here:
                torch._dynamo.reset()
                fn = maybe_compile(problem.fleet_fitness, True, dynamic=False)
                t0 = first_call(lambda fn=fn, x=x, r=reps: fn(x, r), device)
                t = median_time(lambda fn=fn, x=x, r=reps: fn(x, r), nreps, device)
                rows.append(dict(mode="compiled", dtype=dname, n_per_uav=n, paths=paths,
                                 reps=nreps, median_s=t, paths_per_s=paths / t,
                                 compile_s=t0 - t))
                log(f"fitness compiled {dname} paths={paths:>8} {paths / t:12.0f} paths/s "
                    f"(compile {t0 - t:.1f} s)")
            if paths >= CHUNK_PATHS and device.type == "cpu":
                nc = CHUNK_PATHS // sc.n_uavs
                if chunked is None:
                    torch._dynamo.reset()
                    fn = maybe_compile(problem.fleet_fitness, True, dynamic=False)
                    c0 = x[:, :nc].contiguous()
                    t0 = first_call(lambda fn=fn, c=c0, r=reps: fn(c, r), device)
                    tc = median_time(lambda fn=fn, c=c0, r=reps: fn(c, r), 5, device)
                    chunked = (fn, t0 - tc)

                def run_chunks(fn=chunked[0], x=x, reps=reps, nc=nc):
                    m = x.shape[-2]
                    outs = []
                    for i in range(0, m, nc):
                        # contiguous: one static shape and stride, whatever the batch size
                        c = x[:, i:i + nc].contiguous()
                        if c.shape[-2] < nc:  # pad the last chunk
                            c = torch.cat([c, x[:, : nc - c.shape[-2]]], dim=-2)
                            outs.append(fn(c, reps)[:, : m - i])
                        else:
                            outs.append(fn(c, reps))
                    return torch.cat(outs, dim=-1)

                if paths < 100_000:
                    run_chunks()
                t = median_time(run_chunks, nreps, device)
                rows.append(dict(mode="compiled_chunked", dtype=dname, n_per_uav=n, paths=paths,
                                 reps=nreps, median_s=t, paths_per_s=paths / t,
                                 compile_s=chunked[1], chunk_paths=nc * sc.n_uavs))
                log(f"fitness chunked  {dname} paths={paths:>8} {paths / t:12.0f} paths/s")
    torch._dynamo.reset()
    return {"rows": rows, "notes": notes}


# -- 2. ISO generation ---------------------------------------------------------------------
def bench_iso(device: torch.device, quick: bool, log: Callable[[str], None]) -> list[dict]:
    fn = FUNCTIONS["f1"]
    rows = []
    for n in ISO_SIZES:
        if quick and n > 100_000:
            continue
        opt = torchiso.ISO(fn.low, fn.high, n, iters=500, dim=30, seed=0, device=device)
        for _ in range(2):
            opt.step(fn)
        reps = 30 if n <= 10_000 else 7 if n <= 100_000 else 5
        t = median_time(lambda opt=opt: opt.step(fn), reps, device)
        rows.append(dict(n=n, dim=30, reps=reps, median_s=t))
        log(f"ISO generation N={n:>8} x 30: {1e3 * t:10.2f} ms")
        del opt
    return rows


# -- 3. protocols --------------------------------------------------------------------------
def bench_protocols(device: torch.device, quick: bool, log: Callable[[str], None]) -> dict:
    out: dict[str, Any] = {}
    sc = Scenario.paper_case(3)
    t = first_call(lambda: plan(sc, device=device), device)
    out["case3_default_plan_s"] = t
    log(f"case 3 default plan (ISO, 50/UAV, 100 gens): {t:.2f} s")
    if quick:
        return out
    from torchiso.studies.comparison import run_comparison
    from torchiso.studies.table3 import run_study

    t = first_call(lambda: run_study(device=device), device)
    out["table3_protocol_s"] = t
    log(f"Table 3 protocol (run_study defaults): {t:.2f} s")
    t = first_call(lambda: run_comparison(sc, device=device), device)
    out["comparison_protocol_s"] = t
    log(f"comparison protocol (run_comparison(case 3) defaults): {t:.2f} s")
    return out


# -- 4. memory -----------------------------------------------------------------------------
def fitness_peak(n: int, device: torch.device, dtype: torch.dtype) -> dict:
    sc, problem, x, reps = case3_inputs(n, device, dtype)
    problem.fleet_fitness(x[:, :2], reps)  # caches, lazy init
    peak = Peak(device)
    peak.reset()
    problem.fleet_fitness(x, reps)
    b = peak.peak()
    points = sc.n_uavs * n * sc.n_points
    return dict(n_per_uav=n, dtype=str(dtype).removeprefix("torch."), paths=sc.n_uavs * n,
                peak_bytes=b, bytes_per_path_point=b / points)


def planner_peak(n: int, device: torch.device, generations: int) -> dict:
    """Peak memory and time of planner generations at ``n`` per UAV (case 3, float32, default
    memory budget). Generation 1 (initial) runs first; the later ones are measured."""
    sc = Scenario.paper_case(3)
    peak = Peak(device)
    peak.reset()
    start = peak.current()
    p = Planner(sc, "iso", n, 100, seed=0, device=device)
    p.step()
    resident = peak.current() - start
    # the optimizer's own move (ISO's proposal) on its own
    peak.reset()
    x = p.optimizer.ask()
    sync(device)
    ask_peak = peak.peak()
    del x
    peak.reset()
    base = peak.current()
    times = []
    for _ in range(generations - 1):
        sync(device)
        t = time.perf_counter()
        p.step()
        sync(device)
        times.append(time.perf_counter() - t)
    step_peak = peak.peak()
    individuals = sc.n_uavs * n
    return dict(
        n_per_uav=n, individuals=individuals, chunk_size=p.chunk_size, generations=generations,
        seconds_per_generation=statistics.median(times),
        resident_bytes=resident, resident_bytes_per_individual=resident / individuals,
        ask_peak_bytes=ask_peak, ask_peak_bytes_per_individual=ask_peak / individuals,
        step_peak_bytes=step_peak, step_peak_bytes_per_individual=step_peak / individuals,
        total_peak_bytes=base - start + step_peak,
        total_peak_bytes_per_individual=(base - start + step_peak) / individuals,
        process_peak_rss=_status("VmHWM") if device.type == "cpu" else None)


def _in_subprocess(kind: str, n: int, device: torch.device, extra: str) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--device", str(device), "--probe", kind,
           str(n), extra]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def bench_memory(device: torch.device, quick: bool, log: Callable[[str], None]) -> dict:
    fresh = device.type == "cpu" and not clear_refs_works()
    out: dict[str, Any] = {
        "method": ("torch.cuda.max_memory_allocated" if device.type == "cuda" else
                   "VmHWM in a fresh subprocess per measurement" if fresh else
                   "VmHWM reset by /proc/self/clear_refs"),
        "bytes_per_path_point_model": BYTES_PER_PATH_POINT,
    }
    fit = []
    for n, dtype in ((1_000, torch.float32), (10_000, torch.float32), (100_000, torch.float32),
                     (10_000, torch.float64)):
        r = (_in_subprocess("fitness", n, device, str(dtype).removeprefix("torch."))
             if fresh else fitness_peak(n, device, dtype))
        fit.append(r)
        log(f"fitness peak {r['dtype']} N/UAV={n:>7}: {r['peak_bytes'] / 2**20:9.1f} MiB, "
            f"{r['bytes_per_path_point']:6.1f} B per path point")
    out["fitness"] = fit
    rows = []
    for n in PLANNER_SIZES:
        if quick and n > 100_000 and device.type == "cpu":
            continue
        gens = 2  # the initial generation, then one measured update
        r = (_in_subprocess("planner", n, device, str(gens)) if fresh
             else planner_peak(n, device, gens))
        rows.append(r)
        log(f"planner N/UAV={n:>8}: chunk {r['chunk_size']:>8}, "
            f"{r['seconds_per_generation']:8.2f} s/gen, resident "
            f"{r['resident_bytes_per_individual']:7.0f} B/ind, ask peak "
            f"{r['ask_peak_bytes_per_individual']:7.0f} B/ind, step peak "
            f"{r['step_peak_bytes_per_individual']:7.0f} B/ind, total "
            f"{r['total_peak_bytes'] / 2**30:6.2f} GiB")
    out["planner"] = rows
    if rows:
        top = max(rows, key=lambda r: r["n_per_uav"])
        per = top["total_peak_bytes_per_individual"]
        out["estimate_1e7_per_uav"] = dict(
            individuals=6 * 10**7, bytes_per_individual=per, bytes=per * 6 * 10**7,
            from_n_per_uav=top["n_per_uav"],
            note="case 3 (6 UAVs), 10^7 individuals per UAV, float32: total peak per individual "
                 "of the largest measured N (state + the larger of the optimizer step and one "
                 "fitness chunk) times 6 x 10^7; with the chunks bounded by the memory budget "
                 "the per-individual figure only falls with N")
    return out


# -- report --------------------------------------------------------------------------------
def targets(result: dict, device: torch.device) -> list[dict]:
    rows = result["fitness"]["rows"]

    def best(mode: str) -> float:
        vals = [r["paths_per_s"] for r in rows if r["mode"] == mode and r["dtype"] == "float32"]
        return max(vals) if vals else float("nan")

    out = []
    compiled = max(best("compiled"), best("compiled_chunked"))
    if device.type == "cpu":
        out.append(dict(what="path evals/s, compiled, float32 (best size)", measured=compiled,
                        target=TARGETS["cpu_compiled"], met=compiled >= TARGETS["cpu_compiled"]))
        out.append(dict(what="path evals/s, eager, float32 (best size)", measured=best("eager"),
                        target=TARGETS["cpu_eager"], met=best("eager") >= TARGETS["cpu_eager"]))
        if any(r["mode"] == "fused" for r in rows):
            out.append(dict(what="path evals/s, fused kernel, float32 (best size)",
                            measured=best("fused"), target=TARGETS["cpu_fused"],
                            met=best("fused") >= TARGETS["cpu_fused"]))
    else:
        top = max(compiled, best("eager"), best("fused"))
        out.append(dict(what="path evals/s on CUDA, float32 (best)", measured=top,
                        target=TARGETS["cuda_paths"], met=top >= TARGETS["cuda_paths"]))
    iso = [r for r in result["iso_generation"] if r["n"] == 1_000_000]
    if iso:
        t = iso[0]["median_s"]
        out.append(dict(what="one ISO generation, 10^6 x 30 (s)", measured=t,
                        target=TARGETS["iso_1e6_s"], met=t <= TARGETS["iso_1e6_s"]))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=None, help="JSON file to write")
    ap.add_argument("--quick", action="store_true", help="smaller sizes, no protocols")
    ap.add_argument("--sections", default="fitness,iso,protocols,memory")
    ap.add_argument("--probe", nargs=3, metavar=("KIND", "N", "EXTRA"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    device = torch.device(args.device)
    if args.probe:  # one memory measurement in this fresh process (see bench_memory)
        kind, n, extra = args.probe[0], int(args.probe[1]), args.probe[2]
        r = (fitness_peak(n, device, getattr(torch, extra)) if kind == "fitness"
             else planner_peak(n, device, int(extra)))
        print(json.dumps(r))
        return

    def log(line: str) -> None:
        print(line, flush=True)

    meta = dict(
        device=str(device), torch=torch.__version__, python=platform.python_version(),
        threads=torch.get_num_threads(), cpus=os.cpu_count(), quick=args.quick,
        loadavg_before=os.getloadavg(), started=time.strftime("%Y-%m-%d %H:%M:%S"),
        command=" ".join(["python", "experiments/speed/run.py", *sys.argv[1:]]),
    )
    if device.type == "cuda":
        meta["gpu"] = torch.cuda.get_device_name(device)
    log(f"torchiso speed benchmark on {device} ({meta.get('gpu', platform.processor() or 'cpu')}), "
        f"torch {torch.__version__}, {meta['threads']} threads, load {meta['loadavg_before']}")
    result: dict[str, Any] = {"meta": meta}
    sections = args.sections.split(",")
    t_all = time.perf_counter()
    if "fitness" in sections:
        result["fitness"] = bench_fitness(device, args.quick, log)
    if "iso" in sections:
        result["iso_generation"] = bench_iso(device, args.quick, log)
    if "protocols" in sections:
        result["protocols"] = bench_protocols(device, args.quick, log)
    if "memory" in sections:
        result["memory"] = bench_memory(device, args.quick, log)
    if "fitness" in result and "iso_generation" in result:
        result["targets"] = targets(result, device)
        log("")
        log(f"{'what':<48} {'measured':>12} {'target':>10}  met")
        for r in result["targets"]:
            log(f"{r['what']:<48} {r['measured']:12.4g} {r['target']:10.3g}  "
                f"{'yes' if r['met'] else 'no'}")
    meta["loadavg_after"] = os.getloadavg()
    meta["seconds"] = time.perf_counter() - t_all
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=1)
        log(f"wrote {args.out}")


if __name__ == "__main__":
    main()
