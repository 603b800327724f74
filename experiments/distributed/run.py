"""One planner run in 1 process against the same run sharded over 2 torchrun processes, on the
CPU: seconds per generation, the speed-up, each process's peak memory, and whether the plans are
bit for bit the same.

    python experiments/distributed/run.py                        # case 3, 10^5 per UAV, 3 x 2 runs
    python experiments/distributed/run.py --pop 2000 --reps 1    # a quick look

Every process has OMP_NUM_THREADS=1. The configurations are measured interleaved (1, 2, 1, 2, ...)
so that a change of the machine's load falls on both; the 1-minute load average is recorded before
each. Each run times ``--gens`` generations after a first one (the initial population, and the
warm-up). Writes experiments/distributed/results.json.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import resource
import socket
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parents[1]


def worker(args: argparse.Namespace) -> None:
    import torch

    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner
    from torchiso.workflows import distributed

    torch.set_num_threads(1)
    distributed.init("cpu", timeout=600)
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, args.gens + 1, seed=0)
    planner.step()
    start = time.perf_counter()
    for _ in range(args.gens):
        planner.step()
    seconds = (time.perf_counter() - start) / args.gens
    digest = hashlib.sha256(planner.best_x.numpy().tobytes()).hexdigest()[:16]
    record = {"rank": distributed.rank(), "world": distributed.world_size(),
              "seconds_per_generation": seconds,
              "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
              "best_x_sha256": digest, "total": planner.cost.total.item()}
    Path(args.out, f"rank{distributed.rank()}.json").write_text(json.dumps(record))
    distributed.shutdown()


def breakdown(args: argparse.Namespace) -> dict:
    """In this process: seconds per generation of the optimizer's ask and tell (run on every
    rank) against the planner's fitness (the part that is sharded)."""
    import torch

    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    torch.set_num_threads(1)
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, args.gens + 1, seed=0)
    planner.step()
    opt, parts = planner.optimizer, {"ask": 0.0, "fitness": 0.0, "tell": 0.0}
    for _ in range(args.gens):
        t0 = time.perf_counter()
        x = opt.ask()
        t1 = time.perf_counter()
        f, fresh = planner.fitness(x)
        t2 = time.perf_counter()
        opt.rescore_best(fresh)
        opt.tell(f)
        t3 = time.perf_counter()
        for k, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            parts[k] += dt / args.gens
    return parts


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(procs: int, args: argparse.Namespace, out: Path) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    for f in out.glob("rank*.json"):
        f.unlink()
    me = [__file__, "--worker", "--out", str(out), "--pop", str(args.pop), "--gens", str(args.gens),
          "--algorithm", args.algorithm]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    if procs == 1:
        cmd = [sys.executable, *me]
    else:
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", str(procs),
               "--master_addr", "127.0.0.1", "--master_port", str(free_port()), *me]
    subprocess.run(cmd, env=env, check=True)
    return [json.loads((out / f"rank{r}.json").read_text()) for r in range(procs)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pop", type=int, default=100_000, help="individuals per UAV")
    p.add_argument("--gens", type=int, default=3, help="timed generations per run")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--algorithm", default="iso")
    p.add_argument("--breakdown", action="store_true",
                   help="only time ask, fitness and tell in this process")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args)
        return
    if args.breakdown:
        parts = breakdown(args) | {"load": os.getloadavg()[0]}
        print(json.dumps(parts))
        with open(HERE / "breakdown.jsonl", "a") as fh:
            fh.write(json.dumps(parts | {"pop_per_uav": args.pop, "algorithm": args.algorithm}) + "\n")
        return
    runs = []
    for rep in range(args.reps):
        for procs in (1, 2):
            load = os.getloadavg()[0]
            ranks = launch(procs, args, Path("/tmp") / f"torchiso-dist-{os.getpid()}")
            runs.append({"rep": rep, "processes": procs, "load_before": load, "ranks": ranks})
            rss = ", ".join(f"{r['peak_rss_mib']:.0f}" for r in ranks)
            print(f"rep {rep} P={procs}: {ranks[0]['seconds_per_generation']:.2f} s/gen, peak RSS "
                  f"{rss} MiB, load {load:.2f}, "
                  f"plan {ranks[0]['best_x_sha256']}", flush=True)
    one = sorted(r["ranks"][0]["seconds_per_generation"] for r in runs if r["processes"] == 1)
    two = sorted(r["ranks"][0]["seconds_per_generation"] for r in runs if r["processes"] == 2)
    median = lambda v: v[len(v) // 2]  # noqa: E731
    summary = {"seconds_per_generation_1": median(one), "seconds_per_generation_2": median(two),
               "speedup_median": median(one) / median(two), "speedup_best": one[0] / two[0],
               "same_plan": len({rk["best_x_sha256"] for r in runs for rk in r["ranks"]}) == 1}
    print(json.dumps(summary))
    import torch

    (HERE / "results.json").write_text(json.dumps(
        {"settings": {"case": 3, "algorithm": args.algorithm, "pop_per_uav": args.pop, "gens": args.gens,
                      "reps": args.reps, "cpus": os.cpu_count(), "torch": torch.__version__,
                      "machine": platform.machine()},
         "summary": summary, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
