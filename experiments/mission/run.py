"""Closed-loop missions measured: re-plan latency, quality against a cold plan given ten times the
time, and the flown outcome against two naive policies, for the Jacksboro example and case 3.

For each scenario and seed the same mission (its events file in ``examples/``) is flown three
times, one policy after the other in one process (``warm``: re-plan from what is left of the plan;
``cold``: a cold re-plan at the same deadline; ``none``: never re-plan), every re-plan under the
same wall-time deadline. At each decision of the warm mission, the same re-plan is also made cold
with ten times the deadline and ten times the generations, from the same state, and both plans'
fleet costs (eq. 4 on the re-plan's scenario) are compared. Latency: each re-plan's wall time,
search and dense checks included. Outcome: entries into the zones after the fleet knew of them
(tracks every 0.5 s), the survivors' arrival spread, the least separation and the least clearance.

    OMP_NUM_THREADS=1 python experiments/mission/run.py [--seeds 0 1 2] [--budget 0.5]

writes ``experiments/mission/results.json`` and prints the tables of README.md.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import torch

from torchiso._version import __version__
from torchiso.uav.closedloop import Mission, read_events, replan
from torchiso.uav.scenario import Scenario

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CASES = {
    "jacksboro": (lambda: Scenario.from_file(ROOT / "examples" / "jacksboro.toml"),
                  ROOT / "examples" / "jacksboro_events.toml"),
    "case3": (lambda: Scenario.paper_case(3), ROOT / "examples" / "case3_events.toml"),
}
POLICIES = ("warm", "cold", "none")


def quality_hook(records: list[dict], budget_s: float, pop: int, algorithm: str):
    """At each warm re-plan: the same re-plan made cold with ten times the deadline."""
    def hook(mission: Mission, out, inputs) -> None:
        if out.status == "kept":
            return
        ref = replan(inputs["world"], inputs["state"], inputs["current"], inputs["routes"],
                     wind_mps=inputs["wind_mps"], budget_s=10 * budget_s, iters=10 * mission.replan_iters,
                     pop=pop, algorithm=algorithm, seed=inputs["seed"] + 10_000, policy="cold")
        records.append({"decision": len(mission.decisions), "warm_status": out.status,
                        "warm_cost": out.cost, "warm_wall_s": out.wall_s, "warm_generations": out.generations,
                        "cold10_status": ref.status, "cold10_cost": ref.cost, "cold10_wall_s": ref.wall_s,
                        "cold10_generations": ref.generations})
    return hook


def fly(name: str, policy: str, seed: int, budget_s: float, pop: int, algorithm: str,
        quality: list[dict] | None) -> dict:
    make, events_file = CASES[name]
    sc = make()
    events = read_events(events_file, sc)
    m = Mission(sc, events, policy=policy, replan_budget_s=budget_s, replan_iters=100_000, pop=pop,
                algorithm=algorithm, plan_iters=100, seed=seed)
    if quality is not None:
        m.on_replan.append(quality_hook(quality, budget_s, pop, algorithm))
    t0 = time.perf_counter()
    m.run()
    s = m.summary()
    s["wall_s"] = time.perf_counter() - t0
    s["statuses"] = [d["status"] for d in s["decisions"]]
    s["actions"] = [d.get("actions") for d in s["decisions"]]
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--budget", type=float, default=0.5)
    ap.add_argument("--pop", type=int, default=30)
    ap.add_argument("--algorithm", default="gwo")
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--out", default=str(HERE / "results.json"))
    ap.add_argument("--tables", action="store_true", help="print the tables of --out and stop")
    args = ap.parse_args()
    if args.tables:
        data = json.loads(Path(args.out).read_text())
        print(tables(data["runs"], data["quality"]))
        return
    runs, quality = [], []
    for name in args.cases:
        for seed in args.seeds:
            for policy in POLICIES:  # side by side in one process, on the same machine state
                q: list[dict] = []
                s = fly(name, policy, seed, args.budget, args.pop, args.algorithm,
                        q if policy == "warm" else None)
                runs.append({"case": name, "seed": seed, "policy": policy, **s})
                quality += [{"case": name, "seed": seed, **r} for r in q]
                print(f"{name} seed {seed} {policy}: {s['statuses']} entries {s['zone_entries_total']} "
                      f"spread {s['arrival_spread_s']} sep {s['min_separation_m']:.0f} "
                      f"clear {s['min_clearance_m']:.1f} ({s['wall_s']:.0f} s)", flush=True)
    meta = {"torchiso": __version__, "torch": torch.__version__, "machine": platform.processor() or
            platform.machine(), "threads": torch.get_num_threads(), "budget_s": args.budget,
            "pop": args.pop, "algorithm": args.algorithm, "seeds": args.seeds}
    Path(args.out).write_text(json.dumps({"meta": meta, "runs": runs, "quality": quality}, indent=1,
                                         default=str) + "\n")
    print(tables(runs, quality))


def tables(runs: list[dict], quality: list[dict]) -> str:
    def num(x, fmt=".1f"):
        return "-" if x is None else format(x, fmt)

    lines = ["| case | policy | re-plans (fallbacks) | latency median / worst, s | entries after known: "
             "no-fly / threat | arrival spread, s | least separation, m | least clearance, m |",
             "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        walls = r["replan_wall_s"]
        lat = f"{statistics.median(walls):.3f} / {max(walls):.3f}" if walls else "-"
        n = sum(st != "kept" for st in r["statuses"])
        fb = sum(st == "fallback" for st in r["statuses"])
        spread = num(r["arrival_spread_s"], ".2f") + ("" if r["all_survivors_arrived"] else " (not all)")
        lines.append(f"| {r['case']} (seed {r['seed']}) | {r['policy']} | {n} ({fb}) | {lat} | "
                     f"{r['no_fly_entries']} / {r['zone_entries_total'] - r['no_fly_entries']} | {spread} | "
                     f"{num(r['min_separation_m'], '.0f')} | {num(r['min_clearance_m'])} |")
    lines += ["", "| case | decision | warm: status, cost, generations, s | cold, 10x the time: "
              "status, cost, generations, s | warm / cold cost |", "|---|---|---|---|---|"]
    for q in quality:
        ratio = (q["warm_cost"] / q["cold10_cost"]) if q["warm_cost"] and q["cold10_cost"] else None
        lines.append(f"| {q['case']} (seed {q['seed']}) | {q['decision']} | {q['warm_status']}, "
                     f"{num(q['warm_cost'], '.4f')}, {q['warm_generations']}, {q['warm_wall_s']:.2f} | "
                     f"{q['cold10_status']}, {num(q['cold10_cost'], '.4f')}, {q['cold10_generations']}, "
                     f"{q['cold10_wall_s']:.2f} | {num(ratio, '.3f')} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
