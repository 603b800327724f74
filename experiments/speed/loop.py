"""The generation loop of ``torchiso plan``, before and after a change, side by side.

Each measurement is a fresh process (the code of one tree on ``PYTHONPATH``), run alternately
for the two trees, so that the load of the machine falls on both alike. A process imports
torchiso, then times the work of one run: ``torchiso plan --case 3`` (the CLI, its report
included; ``--mode cli``) or ``Planner.run`` alone (``--mode planner``, for large populations).
The candidates' single-path terms (``path_terms`` over a population, what a fused kernel
replaces) are timed inside the run; the rest of a generation is everything else, of which the
optimizer's ``ask`` and ``tell`` (its step and best tracking), the decoding of the candidates and
the planner's history (the representatives' cost) are timed too. Threads: as the CLI runs
(torch's default) unless ``--threads`` sets ``OMP_NUM_THREADS``.

    python experiments/speed/loop.py --before /work/main --repeats 7
    python experiments/speed/loop.py --before /work/main --mode planner --pop 100000 --iters 3

Prints one line per process and the medians (and the best run of each tree), with the ratio before / after.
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


def child(args: argparse.Namespace) -> None:
    import contextlib
    import io

    import torch

    import torchiso.uav.problem as problem_module
    from torchiso.cli.main import main
    from torchiso.core.optimizer import Optimizer
    from torchiso.uav.planner import Planner
    from torchiso.uav.scenario import Scenario

    spent = {"fitness": 0.0, "calls": 0}
    terms = problem_module.path_terms

    def timed(paths, *a, **k):  # type: ignore[no-untyped-def]
        if k.get("uav_dim", -1) != -2:
            return terms(paths, *a, **k)
        start = time.perf_counter()
        out = terms(paths, *a, **k)
        spent["fitness"] += time.perf_counter() - start
        spent["calls"] += 1
        return out

    problem_module.path_terms = timed
    # where the rest goes: the optimizer's step, the decoding, the planner's history
    parts = {"ask_s": (Optimizer, "ask"), "tell_s": (Optimizer, "tell"),
             "decode_s": (problem_module.PlanningProblem, "_decoded"),
             "history_s": (Planner, "_after_generation")}
    for key, (owner, name) in parts.items():
        spent[key] = 0.0
        inner = getattr(owner, name)

        def wrapped(*a, _inner=inner, _key=key, **k):  # type: ignore[no-untyped-def]
            start = time.perf_counter()
            try:
                return _inner(*a, **k)
            finally:
                spent[_key] += time.perf_counter() - start

        setattr(owner, name, wrapped)
    start = time.perf_counter()
    if args.mode == "cli":
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            try:
                main(["plan", "--case", str(args.case), "--pop", str(args.pop),
                      "--iters", str(args.iters), "--algorithm", args.algorithm])
            except SystemExit:
                pass
    else:
        Planner(Scenario.paper_case(args.case), args.algorithm, args.pop, args.iters, seed=0).run()
    seconds = time.perf_counter() - start
    spent["tell_s"] -= spent["history_s"]  # the planner's history runs as a hook of tell
    row = {"seconds": seconds, "fitness_s": spent["fitness"], "population_calls": spent["calls"],
           "threads": torch.get_num_threads(), **{k: v for k, v in spent.items() if k.endswith("_s")}}
    warm = []  # the same plan again in this process: the steady state, without first-call costs
    for _ in range(args.warm):
        t = time.perf_counter()
        Planner(Scenario.paper_case(args.case), args.algorithm, args.pop, args.iters, seed=0).run()
        warm.append(time.perf_counter() - t)
    print(json.dumps({**row, "warm_s": min(warm) if warm else float("nan")}))


def measure(tree: str, args: argparse.Namespace) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": tree}
    if args.threads is not None:
        env["OMP_NUM_THREADS"] = str(args.threads)
    cmd = [sys.executable, str(HERE), "--child", "--mode", args.mode, "--case", str(args.case),
           "--pop", str(args.pop), "--iters", str(args.iters), "--algorithm", args.algorithm,
           "--warm", str(args.warm)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="/work/main", help="the tree to compare with")
    ap.add_argument("--after", default=str(ROOT), help="the tree measured (default this one)")
    ap.add_argument("--mode", choices=["cli", "planner"], default="cli")
    ap.add_argument("--case", type=int, default=3)
    ap.add_argument("--pop", type=int, default=50)
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--algorithm", default="gwo")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--warm", type=int, default=0,
                    help="plans run again in each process after the timed one (Planner.run); "
                         "the best of them is reported as the warm time")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args)
        return
    rows: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
    for _ in range(args.repeats):
        for name in ("before", "after"):
            r = measure(getattr(args, name), args)
            rows[name].append(r)
            print(f"{name:6s} {r['seconds']:.3f} s (fitness {r['fitness_s']:.3f} s, "
                  f"{r['population_calls']} population calls, {r['threads']} threads)", flush=True)
    gens = args.iters
    med = {}
    for name, rs in rows.items():
        total = statistics.median(r["seconds"] for r in rs)
        fit = statistics.median(r["fitness_s"] for r in rs)
        rest = statistics.median(r["seconds"] - r["fitness_s"] for r in rs)
        med[name] = (total, fit, rest)
        split = ", ".join(f"{k[:-2]} {1e3 * statistics.median(r[k] for r in rs) / gens:.2f}"
                          for k in ("ask_s", "tell_s", "decode_s", "history_s"))
        best = min(r["seconds"] for r in rs)  # the least disturbed run, on a VM whose speed drifts
        warm = ""
        if args.warm:
            warm = f"; warm plans median {statistics.median(r['warm_s'] for r in rs):.3f} s"
        print(f"{name:6s} median {total:.3f} s (best {best:.3f}): {1e3 * total / gens:.2f} ms/generation = "
              f"fitness {1e3 * fit / gens:.2f} + rest {1e3 * rest / gens:.2f} (of which {split}){warm}")
    b, a = med["before"], med["after"]
    print(f"before / after: whole {b[0] / a[0]:.2f}x, fitness {b[1] / a[1]:.2f}x, "
          f"rest {b[2] / a[2]:.2f}x ({args.mode}, case {args.case}, {args.pop} x {args.iters}, "
          f"{args.algorithm}, OMP_NUM_THREADS={args.threads or 'unset'})")


if __name__ == "__main__":
    main()
