"""Which decision-vector encoding should the UAV planner use? Measure it.

Usage: python experiments/encoding/run.py [--runs 10] [--iters 100]
       [--pop 50] [--cases 1 3] [--json out.json]

Encodings (torchiso.uav.encoding):
  free3d     FreeEncoding: D = 3n free waypoints in the planning-space box, absolute z
  plane-abs  PlaneEncoding(altitude="absolute"): D = 2n lateral offset + absolute altitude
  plane-agl  PlaneEncoding(altitude="agl"): D = 2n lateral offset + height above terrain

Each encoding is optimised jointly for the whole fleet (one vector of U * D numbers, the
fleet total of eq. 4 as objective) by two optimizers with the paper's budget (50
individuals, 100 iterations):
  de   a translation-invariant DE/rand/1/bin (F = 0.5, CR = 0.9) written inline below;
  iso  torchiso.minimize(..., algorithm="iso") (the core's ISO; its bellwether move is
       biased toward the origin, which favours encodings whose origin is a good path).
Reported per (case, encoding, optimizer): mean / std / best of the final fleet total over
``runs`` seeds, and the fraction of final plans that pass the dense feasibility check.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

import torchiso
from torchiso.uav import FreeEncoding, PlaneEncoding, PlanningProblem, Scenario, check_plan


def de_minimize(objective, lower, upper, pop, iters, runs, seed, f_w=0.5, cr=0.9):
    """DE/rand/1/bin with greedy selection, vectorised over ``runs``; box by clamping."""
    g = torch.Generator().manual_seed(seed)
    d = lower.shape[-1]
    span = upper - lower
    x = lower + span * torch.rand((runs, pop, d), generator=g, dtype=lower.dtype)
    fx = objective(x)
    idx = torch.arange(pop)
    for _ in range(iters - 1):
        # three distinct partners != i
        r = torch.rand((runs, pop, pop), generator=g).argsort(-1)
        r = r[r != idx[None, :, None]].reshape(runs, pop, pop - 1)[..., :3]
        a, b, c = (torch.gather(x, 1, r[..., k : k + 1].expand(-1, -1, d)) for k in range(3))
        mutant = torch.minimum(torch.maximum(a + f_w * (b - c), lower), upper)
        cross = torch.rand((runs, pop, d), generator=g) < cr
        jrand = torch.randint(d, (runs, pop, 1), generator=g)
        cross |= torch.arange(d) == jrand
        trial = torch.where(cross, mutant, x)
        ft = objective(trial)
        better = ft <= fx
        x = torch.where(better[..., None], trial, x)
        fx = torch.where(better, ft, fx)
    best = fx.argmin(-1)
    return x[torch.arange(runs), best], fx[torch.arange(runs), best]


def iso_minimize(objective, lower, upper, pop, iters, runs, seed):
    res = torchiso.minimize(
        objective, lower, upper, algorithm="iso", pop_size=pop, iters=iters,
        batch_shape=(runs,), seed=seed,
    )
    return res.best_x, res.best_f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--pop", type=int, default=50)
    ap.add_argument("--cases", type=int, nargs="+", default=[1, 3])
    ap.add_argument("--optimizers", nargs="+", default=["de", "iso"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.manual_seed(0)
    rows = []
    for case in args.cases:
        sc = Scenario.paper_case(case)
        encs = {
            "free3d": FreeEncoding(sc),
            "plane-abs": PlaneEncoding(sc, altitude="absolute"),
            "plane-agl": PlaneEncoding(sc, altitude="agl"),
        }
        for name, enc in encs.items():
            problem = PlanningProblem(sc, encoding=enc, dtype=torch.float32)
            lo, hi = problem.bounds()
            u, d = lo.shape
            lower, upper = lo.reshape(-1), hi.reshape(-1)

            def objective(x, problem=problem, u=u, d=d):
                return problem.objective(x.reshape(x.shape[:-1] + (u, d)))

            for opt in args.optimizers:
                fn = de_minimize if opt == "de" else iso_minimize
                t0 = time.perf_counter()
                bx, bf = fn(objective, lower, upper, args.pop, args.iters, args.runs, seed=case)
                secs = time.perf_counter() - t0
                plans = enc.decode(bx.reshape(args.runs, u, d))
                feas = [check_plan(sc, p)["feasible"] for p in plans]
                br = problem.evaluate(plans)
                row = {
                    "case": case,
                    "encoding": name,
                    "optimizer": opt,
                    "D": u * d,
                    "mean": bf.mean().item(),
                    "std": bf.std().item(),
                    "best": bf.min().item(),
                    "threat_mean": br.threat.mean().item(),
                    "feasible": sum(feas) / len(feas),
                    "seconds": secs,
                }
                rows.append(row)
                print(
                    f"case {case} {name:9s} {opt:3s} D={u * d:3d} total "
                    f"{row['mean']:.4f} +- {row['std']:.4f} (best {row['best']:.4f}) "
                    f"threat {row['threat_mean']:9.0f} m  feasible {row['feasible']:.0%}  "
                    f"{secs:5.1f} s",
                    flush=True,
                )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
