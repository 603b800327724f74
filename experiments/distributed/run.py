"""One planner run in 1 process against the same run over 2 torchrun processes, on the CPU:
seconds per generation and their parts (the optimizer's ask and tell, the fitness), the speed-up,
each process's peak memory, and whether the plans are bit for bit the same.

    python experiments/distributed/run.py                        # case 3, 10^5 per UAV, GWO and ISO
    python experiments/distributed/run.py --pop 2000 --reps 1    # a quick look

Three configurations: ``1`` (one process), ``2-eval`` (2 ranks, only the evaluation sharded, the
update run whole on both) and ``2`` (2 ranks, the update's rows split too). Every process has
OMP_NUM_THREADS=1. They are measured interleaved (1, 2-eval, 2, 1, ...) so that a change of the
machine's load falls on all; the 1-minute load average is recorded before each. Each run times
``--gens`` generations after a first one (the initial population, and the warm-up). The projection
for an evaluation ``--faster`` times faster divides each run's measured fitness part by it.
Writes experiments/distributed/results.json.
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

    from torchiso.core import blocks
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner
    from torchiso.workflows import distributed

    torch.set_num_threads(1)
    distributed.init("cpu", timeout=600)
    if args.eval_only:
        blocks.set_row_exchange(None)  # every rank runs the whole update
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, args.gens + 1, seed=0)
    planner.step()
    parts = timed_generations(planner, args.gens)
    digest = hashlib.sha256(planner.best_x.numpy().tobytes()).hexdigest()[:16]
    record = {"rank": distributed.rank(), "world": distributed.world_size(),
              "seconds_per_generation": sum(parts.values()), "parts": parts,
              "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
              "best_x_sha256": digest, "total": planner.cost.total.item()}
    Path(args.out, f"rank{distributed.rank()}.json").write_text(json.dumps(record))
    distributed.shutdown()


def timed_generations(planner, gens: int) -> dict[str, float]:
    """Seconds per generation of the optimizer's ask, the planner's fitness and the tell, over
    ``gens`` generations (the planner's step, timed in its parts)."""
    opt, parts = planner.optimizer, {"ask": 0.0, "fitness": 0.0, "tell": 0.0}
    for _ in range(gens):
        t0 = time.perf_counter()
        x = opt.ask()
        t1 = time.perf_counter()
        f, fresh = planner.fitness(x)
        t2 = time.perf_counter()
        if fresh is not None:
            opt.rescore_best(fresh)
        opt.tell(f)
        t3 = time.perf_counter()
        for k, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            parts[k] += dt / gens
    return parts


def breakdown(args: argparse.Namespace) -> dict:
    """In this process: seconds per generation of the optimizer's ask and tell (run on every
    rank) against the planner's fitness (the part that is sharded)."""
    import torch

    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    torch.set_num_threads(1)
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, args.gens + 1, seed=0)
    planner.step()
    return timed_generations(planner, args.gens)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(procs: int, args: argparse.Namespace, out: Path, algorithm: str, eval_only: bool) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    for f in out.glob("rank*.json"):
        f.unlink()
    me = [__file__, "--worker", "--out", str(out), "--pop", str(args.pop), "--gens", str(args.gens),
          "--algorithm", algorithm, *(["--eval-only"] if eval_only else [])]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    if procs == 1:
        cmd = [sys.executable, *me]
    else:
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", str(procs),
               "--master_addr", "127.0.0.1", "--master_port", str(free_port()), *me]
    subprocess.run(cmd, env=env, check=True)
    return [json.loads((out / f"rank{r}.json").read_text()) for r in range(procs)]


CONFIGS = {"1": (1, False), "2-eval": (2, True), "2": (2, False)}


def summarize(runs: list[dict], faster: float) -> dict:
    """Medians per configuration, the speed-ups over one process, and the projection for an
    evaluation ``faster`` times faster (each run's fitness part divided by it)."""
    median = lambda v: sorted(v)[len(v) // 2]  # noqa: E731
    out = {}
    for name in CONFIGS:
        rows = [r["ranks"][0] for r in runs if r["config"] == name]
        if not rows:
            continue
        parts = {k: median([r["parts"][k] for r in rows]) for k in rows[0]["parts"]}
        out[name] = {"seconds_per_generation": median([r["seconds_per_generation"] for r in rows]),
                     "best": min(r["seconds_per_generation"] for r in rows), "parts": parts,
                     "step_share": (parts["ask"] + parts["tell"]) / sum(parts.values()),
                     "projected": parts["ask"] + parts["tell"] + parts["fitness"] / faster}
    for name in ("2-eval", "2"):
        if name in out and "1" in out:
            one, this = out["1"]["seconds_per_generation"], out[name]["seconds_per_generation"]
            out[name] |= {"speedup_median": one / this,
                          "speedup_best": out["1"]["best"] / out[name]["best"],
                          f"projected_speedup_{faster:g}x": out["1"]["projected"] / out[name]["projected"]}
    out["same_plan"] = len({rk["best_x_sha256"] for r in runs for rk in r["ranks"]}) == 1
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pop", type=int, default=100_000, help="individuals per UAV")
    p.add_argument("--gens", type=int, default=3, help="timed generations per run")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--algorithms", nargs="+", default=["gwo", "iso"])
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--faster", type=float, default=5.0, help="evaluation speed-up to project for")
    p.add_argument("--breakdown", action="store_true",
                   help="only time ask, fitness and tell in this process")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--algorithm", default="iso", help=argparse.SUPPRESS)
    p.add_argument("--eval-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args)
        return
    if args.breakdown:
        for alg in args.algorithms:
            args.algorithm = alg
            parts = breakdown(args) | {"load": os.getloadavg()[0]}
            print(json.dumps(parts))
            with open(HERE / "breakdown.jsonl", "a") as fh:
                fh.write(json.dumps(parts | {"pop_per_uav": args.pop, "algorithm": alg}) + "\n")
        return
    import torch

    runs, summary = [], {}
    for alg in args.algorithms:
        for rep in range(args.reps):
            for name in args.configs:
                procs, eval_only = CONFIGS[name]
                load = os.getloadavg()[0]
                ranks = launch(procs, args, Path("/tmp") / f"torchiso-dist-{os.getpid()}", alg, eval_only)
                runs.append({"algorithm": alg, "rep": rep, "config": name, "load_before": load,
                             "ranks": ranks})
                part = ", ".join(f"{k} {v:.3f}" for k, v in ranks[0]["parts"].items())
                rss = ", ".join(f"{r['peak_rss_mib']:.0f}" for r in ranks)
                print(f"{alg} rep {rep} {name:>6}: {ranks[0]['seconds_per_generation']:.3f} s/gen ({part}), "
                      f"peak RSS {rss} MiB, load {load:.2f}, plan {ranks[0]['best_x_sha256']}", flush=True)
        summary[alg] = summarize([r for r in runs if r["algorithm"] == alg], args.faster)
        print(json.dumps({alg: summary[alg]}, indent=1), flush=True)
    (HERE / "results.json").write_text(json.dumps(
        {"settings": {"case": 3, "algorithms": args.algorithms, "pop_per_uav": args.pop, "gens": args.gens,
                      "reps": args.reps, "faster": args.faster, "cpus": os.cpu_count(),
                      "torch": torch.__version__, "machine": platform.machine(),
                      "cpu_capability": torch.backends.cpu.get_cpu_capability()},
         "summary": summary, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
