"""Warm starts of the planner: decision vectors, the straight lines, and paths encoded back."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav.planner import Planner


def test_encode_inverts_decode_where_the_altitude_is_not_capped():
    sc = Scenario.paper_case(3)
    pb = PlanningProblem(sc, dtype=torch.float64)
    lo, hi = pb.bounds()
    hi = hi.clone()
    hi[:, sc.n_waypoints:] = 150.0  # below the ceiling: decode's cap at Z does not bite
    g = torch.Generator().manual_seed(0)
    x = lo + (hi - lo) * torch.rand((4, *lo.shape), generator=g, dtype=torch.float64)
    torch.testing.assert_close(pb.encoding.encode(pb.decode(x)), x, rtol=0, atol=1e-8)


def test_encode_of_a_denser_path_lands_on_the_planes_and_in_the_box():
    sc = Scenario.paper_case(1)
    pb = PlanningProblem(sc, dtype=torch.float64)
    plan = pb.decode(pb.encoding.straight_lines(dtype=torch.float64))  # (U, n+2, 3)
    # the same polylines with a vertex added in the middle of every segment
    mid = 0.5 * (plan[:, 1:] + plan[:, :-1])
    dense = torch.stack([plan[:, :-1], mid], dim=2).flatten(1, 2)
    dense = torch.cat([dense, plan[:, -1:]], dim=1)
    x = pb.encoding.encode(dense)
    lo, hi = pb.bounds()
    assert ((x >= lo) & (x <= hi)).all()
    torch.testing.assert_close(pb.decode(x), plan, rtol=0, atol=1e-6)


def test_straight_lines_seed_is_in_the_first_population():
    sc = Scenario.paper_case(1)
    planner = Planner(sc, "gwo", 10, 3, seed=0, x0="straight")
    seeds = planner.problem.encoding.straight_lines()
    planner.step()
    # after generation 1 the state is the evaluated first population: row 0 of every UAV's
    # sub-population is its straight line
    assert torch.equal(planner.optimizer.state.x[:, 0], seeds)


def test_replanning_from_the_last_plan_after_a_target_moved():
    sc = Scenario.paper_case(1)
    old = Planner(sc, "iso", 30, 40, seed=0).run()
    moved = dataclasses.replace(sc, uavs=(sc.uavs[0], sc.uavs[1], dataclasses.replace(
        sc.uavs[2], target=(100_000.0, 52_000.0, 70.0))))
    warm = Planner(moved, "iso", 30, 5, seed=1, init_paths=old.paths).run()
    cold = Planner(moved, "iso", 30, 5, seed=1).run()
    # five generations from the last plan beat five from scratch
    assert warm.cost.total.item() < cold.cost.total.item()


def test_bad_warm_starts_are_one_line_errors():
    sc = Scenario.paper_case(1)
    with pytest.raises(ValueError, match="x0 must be decision vectors or 'straight', got 'curvy'"):
        Planner(sc, "iso", 10, 3, x0="curvy")
    with pytest.raises(ValueError, match="x0 must have shape"):
        Planner(sc, "iso", 10, 3, x0=torch.zeros(2, 5))
    with pytest.raises(ValueError, match="either x0 or init_paths"):
        Planner(sc, "iso", 10, 3, x0="straight", init_paths=torch.zeros(3, 12, 3))
