"""One planner run in 1 process against the same run over 2 torchrun processes, on the CPU:
seconds per generation and their parts (the optimizer's ask and tell, the fitness), the speed-up,
each process's peak memory, and whether the plans are bit for bit the same.

    python experiments/distributed/run.py                        # case 3, 10^5 per UAV, GWO and ISO
    python experiments/distributed/run.py --pop 2000 --reps 1    # a quick look

Three configurations: ``1`` (one process), ``2-eval`` (2 ranks, only the evaluation sharded, the
update run whole on both) and ``2`` (2 ranks, the update's rows split too). Every process has
OMP_NUM_THREADS=1. They are measured interleaved (1, 2-eval, 2, 1, ...) so that a change of the
machine's load falls on all; the 1-minute load average is recorded before each. Each run times
``--gens`` generations after the initial population and ``--warm`` whole generations (2: the first
two updates, in which the split makes its two shared buffers, are left out of the timing; GWO's
update exchanges its rows once, so its second update makes the second buffer, ISO's twice). The
projection for an evaluation ``--faster`` times faster divides each run's measured fitness part by it.
Writes experiments/distributed/results.json (``--results``). Every process runs with
``THP_MEM_ALLOC_ENABLE=1`` unless the caller's environment sets it (the worker imports torch
first, so torchiso's own default would come too late).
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
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, args.gens + 1 + args.warm,
                      seed=0)
    for _ in range(1 + args.warm):  # the initial population, then whole generations untimed
        planner.step()
    parts = timed_generations(planner, args.gens)
    digest = hashlib.sha256(planner.best_x.numpy().tobytes()).hexdigest()[:16]
    record = {"rank": distributed.rank(), "world": distributed.world_size(),
              "seconds_per_generation": parts["ask"] + parts["fitness"] + parts["tell"], "parts": parts,
              "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
              "best_x_sha256": digest, "total": planner.cost.total.item()}
    Path(args.out, f"rank{distributed.rank()}.json").write_text(json.dumps(record))
    distributed.shutdown()


def timed_generations(planner, gens: int) -> dict[str, float]:
    """Seconds per generation of the optimizer's ask, the planner's fitness and the tell, over
    ``gens`` generations (the planner's step, timed in its parts)."""
    names = ("ask", "fitness", "tell")
    opt, parts = planner.optimizer, dict.fromkeys(names + tuple(f"{k}_cpu" for k in names), 0.0)
    for _ in range(gens):
        t0, c0 = time.perf_counter(), time.process_time()
        x = opt.ask()
        t1, c1 = time.perf_counter(), time.process_time()
        f, fresh = planner.fitness(x)
        t2, c2 = time.perf_counter(), time.process_time()
        if fresh is not None:
            opt.rescore_best(fresh)
        opt.tell(f)
        t3, c3 = time.perf_counter(), time.process_time()
        for k, dt, dc in zip(names, (t1 - t0, t2 - t1, t3 - t2), (c1 - c0, c2 - c1, c3 - c2), strict=True):
            parts[k] += dt / gens
            parts[f"{k}_cpu"] += dc / gens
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


class OneRank:
    """The exchange of one rank of ``parts``, in this process: it copies this rank's rows into a
    buffer and the other rows back, as the shared-memory exchange does, without the other ranks
    (their rows are left as they were)."""

    def __init__(self, parts: int, rank: int) -> None:
        self.parts, self.rank, self.buffers = parts, rank, {}

    def share(self, outs, dims, bounds) -> None:
        lo, hi = bounds[self.rank], bounds[self.rank + 1]
        for o, dim in zip(outs, dims, strict=True):
            key = (tuple(o.shape), o.dtype)  # kept, as the shared buffers are
            if key not in self.buffers:
                self.buffers[key] = torch_empty_like(o)
            buf = self.buffers[key]
            buf.narrow(dim, lo, hi - lo).copy_(o.narrow(dim, lo, hi - lo))
            for r in range(self.parts):
                a, b = bounds[r], bounds[r + 1]
                if r != self.rank:
                    o.narrow(dim, a, b - a).copy_(buf.narrow(dim, a, b - a))


def torch_empty_like(t):
    import torch

    return torch.empty_like(t)


def in_process(args: argparse.Namespace) -> dict:
    """In this process, alternating: the whole update against each rank's share of it for
    ``--parts`` ranks (:class:`OneRank`), and the whole fitness against one rank's share
    (``tensor_split``). Ratios taken side by side, so a load of other work falls on both; what it
    leaves out is the barrier's wait and the fitness's gather (small)."""
    import torch

    from torchiso.core import blocks
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    torch.set_num_threads(1)
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, args.gens + 2, seed=0)
    planner.step()
    planner.step()
    opt = planner.optimizer
    cls, times = type(opt), {"step": [], "fitness": [], "tell": []}
    times |= {f"step_rank{r}": [] for r in range(args.parts)} | {"fitness_share": []}
    x = opt.ask()
    f, fresh = planner.fitness(x)
    share = torch.tensor_split(x, args.parts, dim=-2)[-1]
    for _ in range(args.gens):
        for r in (None, *range(args.parts)):
            blocks.set_row_exchange(None if r is None else OneRank(args.parts, r))
            t0 = time.perf_counter()
            cls.propose(opt.state, opt.params, opt.context())
            times["step" if r is None else f"step_rank{r}"].append(time.perf_counter() - t0)
        blocks.set_row_exchange(None)
        t0 = time.perf_counter()
        planner.fitness(x)
        t1 = time.perf_counter()
        planner.fitness(share)
        t2 = time.perf_counter()
        state = opt.state
        cls.accept(state, opt.params, opt.context(), x, f)
        t3 = time.perf_counter()
        for k, dt in zip(("fitness", "fitness_share", "tell"), (t1 - t0, t2 - t1, t3 - t2), strict=True):
            times[k].append(dt)
    med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
    split_step = max(med[f"step_rank{r}"] for r in range(args.parts))
    whole = med["step"] + med["tell"] + med["fitness"]
    out = {"algorithm": args.algorithm, "pop_per_uav": args.pop, "parts": args.parts, "medians": med,
           "step_speedup": med["step"] / split_step,
           "step_share_of_generation": (med["step"] + med["tell"]) / whole}
    for faster in (1.0, args.faster):
        one = med["step"] + med["tell"] + med["fitness"] / faster
        evaluation_only = med["step"] + med["tell"] + med["fitness_share"] / faster
        split = split_step + med["tell"] + med["fitness_share"] / faster
        out[f"evaluation_{faster:g}x"] = {"speedup_evaluation_sharded": one / evaluation_only,
                                          "speedup_step_split": one / split}
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(procs: int, args: argparse.Namespace, out: Path, algorithm: str, eval_only: bool) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    for f in out.glob("rank*.json"):
        f.unlink()
    me = [__file__, "--worker", "--out", str(out), "--pop", str(args.pop), "--gens", str(args.gens),
          "--warm", str(args.warm), "--algorithm", algorithm, *(["--eval-only"] if eval_only else [])]
    # the worker imports torch before torchiso: the huge-page switch is set here, as torchiso sets it
    env = {"THP_MEM_ALLOC_ENABLE": "1", **os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    if procs == 1:
        cmd = [sys.executable, *me]
    else:
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", str(procs),
               "--master_addr", "127.0.0.1", "--master_port", str(free_port()), *me]
    subprocess.run(cmd, env=env, check=True)
    return [json.loads((out / f"rank{r}.json").read_text()) for r in range(procs)]


CONFIGS = {"1": (1, False), "2-eval": (2, True), "2": (2, False)}


def summarize(runs: list[dict], faster: float) -> dict:
    """Medians per configuration (rank 0's wall time; the busiest rank's CPU time, which a load of
    other work on the machine inflates less), the speed-ups over one process, and the projection
    for an evaluation ``faster`` times faster (each run's fitness part divided by it)."""
    median = lambda v: sorted(v)[len(v) // 2]  # noqa: E731
    wall = lambda p: p["ask"] + p["fitness"] + p["tell"]  # noqa: E731
    cpu = lambda p: p["ask_cpu"] + p["fitness_cpu"] + p["tell_cpu"]  # noqa: E731
    out = {}
    for name in CONFIGS:
        mine = [r["ranks"] for r in runs if r["config"] == name]
        if not mine:
            continue
        parts = {k: median([ranks[0]["parts"][k] for ranks in mine]) for k in mine[0][0]["parts"]}
        busiest = [max(ranks, key=lambda rk: cpu(rk["parts"]))["parts"] for ranks in mine]
        out[name] = {"seconds_per_generation": median([wall(ranks[0]["parts"]) for ranks in mine]),
                     "best": min(wall(ranks[0]["parts"]) for ranks in mine),
                     "cpu_seconds_per_generation": median([cpu(p) for p in busiest]), "parts": parts,
                     "step_share": (parts["ask"] + parts["tell"]) / wall(parts),
                     "projected": parts["ask"] + parts["tell"] + parts["fitness"] / faster,
                     "projected_cpu": median([p["ask_cpu"] + p["tell_cpu"] + p["fitness_cpu"] / faster
                                              for p in busiest])}
    for name in ("2-eval", "2"):
        if name in out and "1" in out:
            one, this = out["1"], out[name]
            this |= {"speedup_median": one["seconds_per_generation"] / this["seconds_per_generation"],
                     "speedup_best": one["best"] / this["best"],
                     "speedup_cpu": one["cpu_seconds_per_generation"] / this["cpu_seconds_per_generation"],
                     f"projected_speedup_{faster:g}x": one["projected"] / this["projected"],
                     f"projected_speedup_{faster:g}x_cpu": one["projected_cpu"] / this["projected_cpu"]}
    out["same_plan"] = len({rk["best_x_sha256"] for r in runs for rk in r["ranks"]}) == 1
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pop", type=int, default=100_000, help="individuals per UAV")
    p.add_argument("--gens", type=int, default=3, help="timed generations per run")
    p.add_argument("--warm", type=int, default=2,
                   help="untimed generations after the initial population (the first two updates "
                        "make the exchange's two buffers)")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--algorithms", nargs="+", default=["gwo", "iso"])
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--faster", type=float, default=5.0, help="evaluation speed-up to project for")
    p.add_argument("--breakdown", action="store_true",
                   help="only time ask, fitness and tell in this process")
    p.add_argument("--in-process", action="store_true",
                   help="only the ratios in this process: the whole update against each rank's share")
    p.add_argument("--parts", type=int, default=2, help="ranks for --in-process")
    p.add_argument("--results", default="results.json", help="file in this folder for the series")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--algorithm", default="iso", help=argparse.SUPPRESS)
    p.add_argument("--eval-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args)
        return
    if args.in_process:
        for alg in args.algorithms:
            args.algorithm = alg
            got = in_process(args) | {"load": os.getloadavg()[0]}
            print(json.dumps(got, indent=1), flush=True)
            with open(HERE / "in_process.jsonl", "a") as fh:
                fh.write(json.dumps(got) + "\n")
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
                part = ", ".join(f"{k} {v:.3f}" for k, v in ranks[-1]["parts"].items())
                rss = ", ".join(f"{r['peak_rss_mib']:.0f}" for r in ranks)
                print(f"{alg} rep {rep} {name:>6}: {ranks[0]['seconds_per_generation']:.3f} s/gen ({part}), "
                      f"peak RSS {rss} MiB, load {load:.2f}, plan {ranks[0]['best_x_sha256']}", flush=True)
        summary[alg] = summarize([r for r in runs if r["algorithm"] == alg], args.faster)
        print(json.dumps({alg: summary[alg]}, indent=1), flush=True)
    (HERE / args.results).write_text(json.dumps(
        {"settings": {"case": 3, "algorithms": args.algorithms, "pop_per_uav": args.pop, "gens": args.gens,
                      "warm": args.warm,
                      "reps": args.reps, "faster": args.faster, "cpus": os.cpu_count(),
                      "torch": torch.__version__, "machine": platform.machine(),
                      "cpu_capability": torch.backends.cpu.get_cpu_capability()},
         "summary": summary, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
