"""What two processes on one machine cost each other: a rank's share of a generation, alone and with
the other rank's share running at the same time, and the speed-up that leaves for 2 processes.

A child process builds the planner of ``run.py`` (case 3, GWO by default, 10^5 per UAV, seed 0,
one thread), steps it twice, then times, in CPU seconds, a rank's share of the update (its rows
of the split moves and the exchange's copies, ``run.OneRank``: no barrier) and of the fitness (its
half of the candidates). Alone, it also times the whole update, the whole fitness and ``tell``.
Two children for ranks 0 and 1 are then started together and time their shares at once (a file
holds them until both are ready). The ceiling for 2 processes is the one-process generation over
the slower rank's contended shares plus ``tell``: what the split would give with an exchange that
cost nothing but the copies.

    python experiments/distributed/contention.py [--rounds 3] [--algorithm gwo] [--pop 100000]

Prints each round and the medians; ``--json FILE`` keeps them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]


def child(args: argparse.Namespace) -> None:
    import torchiso  # noqa: F401  (first, as the CLI: huge pages before torch's first allocation)

    # isort: split
    import torch

    sys.path.insert(0, str(HERE.parent))
    from run import OneRank

    from torchiso.core import blocks
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    torch.set_num_threads(1)
    planner = Planner(Scenario.paper_case(3), args.algorithm, args.pop, 4, seed=0)
    planner.step()
    planner.step()
    opt = planner.optimizer
    cls = type(opt)
    x = opt.ask()
    f, _ = planner.fitness(x)
    mine = torch.tensor_split(x, 2, dim=-2)[args.rank]

    def update(exchange) -> None:
        blocks.set_row_exchange(exchange)
        cls.propose(opt.state, opt.params, opt.context())

    def cpu(fn, *a) -> float:
        c0 = time.process_time()
        fn(*a)
        return time.process_time() - c0

    share = {"update": lambda: update(OneRank(2, args.rank)), "fitness": lambda: planner.fitness(mine)}
    whole = {"update": lambda: update(None), "fitness": lambda: planner.fitness(x),
             "tell": lambda: cls.accept(opt.state, opt.params, opt.context(), x, f)}
    calls = {f"{k}_share": fn for k, fn in share.items()}
    if args.whole:
        calls |= whole
    for fn in calls.values():
        fn()
    hold = Path(args.hold)
    Path(f"{hold}.ready{args.rank}").touch()
    while hold.exists():
        time.sleep(0.001)
    times: dict[str, list[float]] = {k: [] for k in calls}
    for _ in range(args.reps):
        for k, fn in calls.items():
            times[k].append(cpu(fn))
    blocks.set_row_exchange(None)
    print(json.dumps({"rank": args.rank, **{k: statistics.median(v) for k, v in times.items()}}))


def spawn(args: argparse.Namespace, rank: int, whole: bool, hold: Path) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, str(HERE), "--child", "--rank", str(rank), "--hold", str(hold),
           "--algorithm", args.algorithm, "--pop", str(args.pop), "--reps", str(args.reps)]
    return subprocess.Popen(cmd + (["--whole"] if whole else []), env=env, stdout=subprocess.PIPE,
                            text=True)


def together(args: argparse.Namespace, specs: list[tuple[int, bool]]) -> list[dict]:
    """Run children ``(rank, whole)`` released at once; their lines."""
    with tempfile.TemporaryDirectory() as tmp:
        hold = Path(tmp, "hold")
        hold.touch()
        procs = [spawn(args, rank, whole, hold) for rank, whole in specs]
        # released when every child is built and warm
        while not all(Path(f"{hold}.ready{rank}").exists() for rank, _ in specs):
            if any(p.poll() is not None for p in procs):
                break
            time.sleep(0.05)
        hold.unlink()
        outs = [p.communicate()[0] for p in procs]
        if any(p.returncode for p in procs):
            raise SystemExit("a child failed")
    return [json.loads(o.strip().splitlines()[-1]) for o in outs]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--algorithm", default="gwo")
    ap.add_argument("--pop", type=int, default=100_000, help="individuals per UAV")
    ap.add_argument("--reps", type=int, default=8, help="timed calls of each part in a child")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--whole", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--rank", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--hold", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args)
        return
    rounds = []
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)
    for i in range(args.rounds):
        alone = together(args, [(0, True)])[0] | {"rank1": together(args, [(1, False)])[0]}
        pair = together(args, [(0, False), (1, False)])
        row = {"alone": alone, "together": pair, "load": os.getloadavg()[0]}
        one = alone["update"] + alone["fitness"] + alone["tell"]
        slower = max(p["update_share"] + p["fitness_share"] for p in pair)
        row["ceiling"] = one / (slower + alone["tell"])
        row["slowdown"] = {k: max(p[k] for p in pair) / max(alone[k], alone["rank1"][k])
                           for k in ("update_share", "fitness_share")}
        rounds.append(row)
        pair_u = "/".join(f"{1e3 * p['update_share']:.0f}" for p in pair)
        pair_f = "/".join(f"{1e3 * p['fitness_share']:.0f}" for p in pair)
        print(f"round {i}: whole update {1e3 * alone['update']:.0f} ms, fitness "
              f"{1e3 * alone['fitness']:.0f} ms, tell {1e3 * alone['tell']:.1f} ms; shares alone "
              f"{1e3 * alone['update_share']:.0f}/{1e3 * alone['rank1']['update_share']:.0f} and "
              f"{1e3 * alone['fitness_share']:.0f}/{1e3 * alone['rank1']['fitness_share']:.0f} ms, "
              f"together {pair_u} and {pair_f} ms; slowdown "
              f"update {row['slowdown']['update_share']:.2f}x, "
              f"fitness {row['slowdown']['fitness_share']:.2f}x; "
              f"ceiling {row['ceiling']:.2f}x (load {row['load']:.2f})", flush=True)
    med = {"ceiling": statistics.median(r["ceiling"] for r in rounds),
           **{f"slowdown_{k}": statistics.median(r["slowdown"][k] for r in rounds)
              for k in ("update_share", "fitness_share")}}
    print("medians: " + ", ".join(f"{k} {v:.2f}x" for k, v in med.items()))
    if args.json:
        args.json.write_text(json.dumps({"settings": {k: v for k, v in vars(args).items() if k not in
                                                      ("json", "child", "whole", "rank", "hold")},
                                         "rounds": rounds, "medians": med}, indent=1))


if __name__ == "__main__":
    main()
