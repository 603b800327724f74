"""How steady this machine is: the same work, timed in fresh processes one after another.

Each process (one torch thread, as a torchrun rank has) builds the same population (case 3, GWO,
``--pop`` per UAV, seed 0, two generations in), then times the planner's fitness of the same
candidates again and again for ``--seconds`` of CPU time and reports the median CPU seconds of a
call. The processes run one at a time, in turn on each CPU of ``--cpus`` (pinned with
``os.sched_setaffinity``), so a slow CPU shows as a column and a slow spell of the machine as a
row. Nothing changes between the processes but the moment and the CPU; the spread of their
medians is the noise floor under any ratio measured here (``experiments/distributed/run.py``
alternates its configurations for that reason, and needs more repetitions the wider it is).

    python experiments/speed/steadiness.py --rounds 6 [--cpus 0 1] [--json steadiness.json]

Prints one line a process, then the median, the spread (largest over smallest median) and the
median of each CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]


def child(pop: int, seconds: float) -> None:
    import torchiso  # noqa: F401  (first, as the CLI: its process settings precede torch's load)

    # isort: split
    import torch

    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    torch.set_num_threads(1)
    planner = Planner(Scenario.paper_case(3), "gwo", pop, 3, seed=0)
    planner.step()
    planner.step()
    x = planner.optimizer.ask()
    planner.fitness(x)  # the kernels loaded, the heap grown
    calls: list[float] = []
    start = time.process_time()
    while time.process_time() - start < seconds or len(calls) < 3:
        t = time.process_time()
        planner.fitness(x)
        calls.append(time.process_time() - t)
    print(json.dumps({"median_s": statistics.median(calls), "calls": len(calls)}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=6, help="processes on each CPU")
    p.add_argument("--cpus", type=int, nargs="+", default=sorted(os.sched_getaffinity(0)))
    p.add_argument("--pop", type=int, default=50_000, help="individuals per UAV")
    p.add_argument("--seconds", type=float, default=4.0, help="CPU seconds of calls a process")
    p.add_argument("--json", default=None, help="file in this folder for the results")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        child(args.pop, args.seconds)
        return
    if args.rounds < 1 or args.seconds <= 0 or args.pop < 1:
        p.error(f"--rounds, --seconds and --pop must be positive, got {args.rounds}, {args.seconds}, "
                f"{args.pop}")
    unknown = sorted(set(args.cpus) - os.sched_getaffinity(0))
    if unknown:
        p.error(f"--cpus: not available to this process: {unknown}")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, str(HERE), "--child", "--pop", str(args.pop), "--seconds", str(args.seconds)]
    rows = []
    for r in range(args.rounds):
        for cpu in args.cpus:
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True,
                                 preexec_fn=lambda c=cpu: os.sched_setaffinity(0, {c}))
            got = json.loads(out.stdout.strip().splitlines()[-1])
            row = {"round": r, "cpu": cpu, "at": time.strftime("%H:%M:%S"), "load_1min": os.getloadavg()[0],
                   **got}
            rows.append(row)
            print(f"round {r} cpu {cpu} {row['at']}: {got['median_s']:.4f} s a fitness call "
                  f"({got['calls']} calls), load {row['load_1min']:.2f}", flush=True)
    medians = [r["median_s"] for r in rows]
    summary = {"median_s": statistics.median(medians), "spread": max(medians) / min(medians),
               "per_cpu_median_s": {str(c): statistics.median(r["median_s"] for r in rows if r["cpu"] == c)
                                    for c in args.cpus}}
    print(f"median {summary['median_s']:.4f} s, spread {summary['spread']:.2f}x (largest over smallest "
          f"median), per CPU: " + ", ".join(f"{c}: {v:.4f}" for c, v in summary["per_cpu_median_s"].items()))
    if args.json:
        settings = {"pop_per_uav": args.pop, "seconds": args.seconds, "cpus": args.cpus,
                    "cpu_capability": __import__("torch").backends.cpu.get_cpu_capability()}
        (HERE.parent / args.json).write_text(json.dumps({"settings": settings, "summary": summary,
                                                         "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
