"""Speed of this checkout against another commit, side by side: the same measurements run
alternately in both (a git worktree of the other commit in a temporary folder), so that a loaded
or drifting machine slows both alike; the report gives per measurement the best of the repeats of
each and their ratio.

    python experiments/speed/ab.py --base 0aad4fa [--repeats 5] [--threads 1] [--out FILE.md]

Measured (public API only, which both sides have): one ISO generation of 10^4 x 30; the
co-evolution fitness of case 3 (eager, 10^4 individuals per UAV); the case 3 default plan
(ISO, 50 x 100); the Table 3 protocol on f1 (4 algorithms, 30 runs x 500 generations, D = 30).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PROBE = textwrap.dedent("""
    import json, sys, time, torch
    import torchiso
    from torchiso.uav import Scenario
    from torchiso.uav.planner import plan

    def best(fn, repeats=3):
        fn()
        times = []
        for _ in range(repeats):
            t = time.perf_counter(); fn(); times.append(time.perf_counter() - t)
        return min(times)

    out = {}
    opt = torchiso.ISO(-100.0, 100.0, 10_000, iters=1000, dim=30, seed=0)
    sphere = lambda x: (x * x).sum(-1)
    opt.step(sphere)
    out["iso_generation_1e4x30_s"] = best(lambda: opt.step(sphere), 10)

    sc = Scenario.paper_case(3)
    try:
        from torchiso.uav import PlanningProblem
        pb = PlanningProblem(sc)
        fitness, enc = pb.fleet_fitness, pb.encoding
    except ImportError:
        enc = sc.encoding()
        fitness = sc.fleet_fitness
    lo, hi = enc.bounds()
    g = torch.Generator().manual_seed(0)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand((6, 10_000, lo.shape[-1]), generator=g)
    reps = x[:, 0]
    with torch.no_grad():
        out["fleet_fitness_case3_1e4_s"] = best(lambda: fitness(x, reps))
    out["case3_plan_s"] = best(lambda: plan(sc, "iso", 50, 100, seed=0), 2)
    def table3():
        for alg in ("iso", "so", "gwo", "pso"):
            torchiso.minimize(sphere, -100.0, 100.0, alg, 30, 500, dim=30, batch_shape=(30,), seed=0)
    out["table3_f1_protocol_s"] = best(table3, 1)
    print(json.dumps(out))
""")


def measure(tree: Path, threads: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", PROBE], cwd=tree, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the other commit")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=None, help="write the table (markdown) here too")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base], cwd=ROOT,
                       check=True)
        try:
            runs: dict[str, list[dict[str, float]]] = {"this": [], "base": []}
            for i in range(args.repeats):
                for side, tree in ((("this", ROOT), ("base", base)) if i % 2 == 0
                                   else (("base", base), ("this", ROOT))):
                    runs[side].append(measure(tree, args.threads))
                    print(f"repeat {i + 1} {side}: {runs[side][-1]}", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()
    lines = [f"this ({head}) against {args.base}: best of {args.repeats} alternating repeats each, "
             f"OMP_NUM_THREADS={args.threads}", "",
             "| measurement | this s | base s | this / base |", "|---|---|---|---|"]
    for key in runs["this"][0]:
        a = min(r[key] for r in runs["this"])
        b = min(r[key] for r in runs["base"])
        lines.append(f"| {key} | {a:.4g} | {b:.4g} | {a / b:.3f} |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
