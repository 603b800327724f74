"""The price of the vehicle envelope in the Jacksboro plan: the example planned with and without
its ``[vehicle]`` table (GWO, 50 x 100, the CLI's defaults), and for each plan, judged against the
envelope: the cost, the steepest descent over the ground, the segments beyond the envelope and how
far (the penalty depth), and the common arrival of the envelope's schedule with the spread of the
windows' ends that it leaves (0 where they meet).

    OMP_NUM_THREADS=1 python experiments/flight/envelope_price.py [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import torch

from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav.feasibility import check_plan
from torchiso.uav.planner import plan
from torchiso.uav.vehicle import flown_margins, schedule, vehicle_params

ROOT = Path(__file__).resolve().parents[2]


def steepest_descent_deg(paths: torch.Tensor) -> float:
    d = paths[:, 1:] - paths[:, :-1]
    return math.degrees(float(torch.atan2(d[..., 2], torch.linalg.vector_norm(d[..., :2], dim=-1)).min()))


def against_envelope(paths: torch.Tensor, sc: Scenario) -> tuple[int, float, float, float]:
    """Segments beyond the envelope at the scheduled speeds, the penalty depth (m), the
    schedule's common arrival (s) and the spread its windows leave (s, 0 where they meet)."""
    plan_ = schedule(paths, vehicle_params(sc.envelopes, sc.v_min, sc.v_max))
    beyond = sum(int((flown_margins(paths[u], env, plan_.ground_speed_mps[u]).angle_margin_rad
                      < -math.radians(0.05)).sum()) for u, env in enumerate(sc.envelopes))
    depth = float(PlanningProblem(sc, dtype=torch.float64).evaluate(paths).envelope.sum())
    spread = max(0.0, float(plan_.t_early_s.max() - plan_.t_late_s.min()))
    return beyond, depth, plan_.arrival_s, spread


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = ap.parse_args()
    with_env = Scenario.from_file(ROOT / "examples" / "jacksboro.toml")
    without = dataclasses.replace(with_env, uavs=tuple(dataclasses.replace(u, vehicle=None)
                                                      for u in with_env.uavs))
    print("| seed | planned with | total cost | fuel km | height m | steepest descent deg | "
          "segments beyond the envelope | envelope depth m | schedule's arrival s | windows' "
          "spread s | dense check (its own scenario) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        for name, sc in (("none", without), ("[vehicle]", with_env)):
            r = plan(sc, "gwo", 50, 100, seed=seed)
            paths = r.paths.detach().double()
            c = r.cost
            feas = check_plan(sc, paths, min_clearance=0.0)
            beyond, depth, arrival, spread = against_envelope(paths, with_env)
            print(f"| {seed} | {name} | {c.total.item():.4f} | {c.fuel.sum().item() / 1000:.1f} | "
                  f"{c.height.sum().item():.0f} | {steepest_descent_deg(paths):.1f} | {beyond} | "
                  f"{depth:.0f} | {arrival:.1f} | {spread:.1f} | "
                  f"{'OK' if feas['feasible'] else '; '.join(feas['violations'])} |")


if __name__ == "__main__":
    main()
