"""Multi-population co-evolution planner and the plan command."""

import dataclasses
import json

import pytest
import torch

import torchiso
from torchiso.cli import main
from torchiso.core.stop import StopFlag
from torchiso.uav import PlanningProblem, Scenario, check_plan
from torchiso.uav.planner import Planner, plan, polish_plan
from torchiso.uav.report import GUARD_OUTCOMES, format_plan, plan_record


@pytest.fixture(scope="module")
def case1():
    return Scenario.paper_case(1)


def test_coevolution_shapes(case1, device):
    p = Planner(case1, "iso", 8, 5, runs=2, seed=0, device=device)
    r = p.run()
    u, d = case1.n_uavs, p.problem.encoding.bounds()[0].shape[-1]
    assert d == p.problem.dim
    assert p.optimizer.ask().shape == (2, u, 8, d)
    assert r.best_x.shape == (2, u, d)
    assert r.paths.shape == (2, u, case1.n_points, 3)
    assert r.history.shape == (5, 2) and r.uav_history.shape == (5, 2, u)
    assert r.cost.total.shape == (2,)
    # the runs are independent
    assert not torch.equal(r.best_x[0], r.best_x[1])
    assert r.problem is p.problem and r.scenario is case1
    assert p.population().shape == (2, u, 8, d)
    assert torch.equal(p.population(3), p.optimizer.state.x[..., :3, :])
    assert p.population_paths(3).shape == (2, u, 3, case1.n_points, 3)


def test_paths_start_and_end_at_the_fixed_points(case1, device):
    r = plan(case1, "iso", 8, 4, seed=1, device=device)
    assert r.paths.device.type == device.type and r.cost.total.device.type == device.type
    paths = r.paths.cpu().double()
    for u, uav in enumerate(case1.uavs):
        torch.testing.assert_close(paths[u, 0], torch.tensor(uav.start).double())
        torch.testing.assert_close(paths[u, -1], torch.tensor(uav.target).double())


def test_fitness_is_the_fleet_cost_with_the_representatives(case1, device):
    p = Planner(case1, "gwo", 6, 3, seed=0, dtype=torch.float64, device=device)
    p.run()
    reps = p.best_x
    # the stored best of each sub-population is the fleet cost of the representatives' fleet
    pr = p.problem
    assert pr.dtype == torch.float64 and pr.device.type == device.type
    fleet = pr.evaluate(pr.encoding.decode(reps)).total
    torch.testing.assert_close(p.cost.total, fleet)
    fresh = pr.fleet_fitness(reps.unsqueeze(-2), reps).squeeze(-1)
    torch.testing.assert_close(fresh, fleet.expand_as(fresh))


def test_contributions_add_up_to_the_total(case1, device):
    p = Planner(case1, "iso", 6, 3, seed=0, dtype=torch.float64, device=device)
    p.run()
    parts = p.problem.contributions(p.cost)
    assert set(parts) == {"fuel", "angle", "height", "threat", "coop"}
    assert all(torch.equal(a, b) for a, b in zip(p.contributions().values(), parts.values(),
                                                 strict=True))
    torch.testing.assert_close(sum(parts.values()), p.cost.total)


@pytest.mark.parametrize("alg", sorted(torchiso.ALGORITHMS))
def test_every_algorithm_drives_the_planner(case1, alg):
    r = plan(case1, alg, 6, 4, seed=0)
    assert torch.isfinite(r.cost.total).all()
    assert r.history.shape == (4,)


def test_planner_takes_a_problem(case1, device):
    pr = PlanningProblem(case1, dtype=torch.float64, device=device)
    p = Planner(pr, "iso", 6, 3, seed=2)
    assert p.problem is pr and p.scenario is case1
    r = p.run()
    assert r.problem is pr and r.paths.dtype == torch.float64
    # the same run from the scenario builds an equal problem
    q = plan(case1, "iso", 6, 3, seed=2, dtype=torch.float64, device=device)
    assert torch.equal(r.best_x, q.best_x)
    torch.testing.assert_close(r.cost.total, pr.evaluate(pr.decode(r.best_x)).total)
    with pytest.raises(ValueError, match="dtype"):
        Planner(pr, "iso", 6, 3, dtype=torch.float32)


def test_hook_handles(case1):
    p = Planner(case1, "iso", 6, 5, seed=0)
    seen = []
    handle = p.register_generation_hook(lambda planner: seen.append(planner.generation))
    p.step()
    p.step()
    handle.remove()
    p.step()
    assert seen == [1, 2]
    # calling the handle (the 0.1 API) still removes it, with a DeprecationWarning
    again = p.register_generation_hook(lambda planner: seen.append(planner.generation))
    with pytest.warns(DeprecationWarning, match="remove"):
        again()
    p.step()
    assert seen == [1, 2]


def test_same_seed_same_plan(case1, device):
    a = plan(case1, "iso", 8, 6, seed=3, device=device)
    b = plan(case1, "iso", 8, 6, seed=3, device=device)
    c = plan(case1, "iso", 8, 6, seed=4, device=device)
    assert torch.equal(a.best_x, b.best_x)
    assert not torch.equal(a.best_x, c.best_x)


def test_ctrl_c_returns_the_partial_plan_marked(case1):
    p = Planner(case1, "iso", 6, 50, seed=0)

    def stop(planner):
        if planner.generation == 4:
            raise KeyboardInterrupt

    handle = p.register_generation_hook(stop)
    r = p.run()
    assert r.interrupted and r.history.shape == (4,)
    handle.remove()  # the hook is gone: the run goes on to the end
    assert p.run().history.shape == (50,)
    rec = plan_record(r, case=1)
    assert rec["interrupted"] is True and rec["generations"] == 4
    assert "INTERRUPTED" in format_plan(rec)


def test_a_stop_request_ends_the_plan_after_the_running_generation(case1):
    flag = StopFlag()
    p = Planner(case1, "iso", 6, 50, seed=0, stop=flag, polish=5)
    assert p.stop is flag
    p.register_generation_hook(lambda pl: flag.request("enough") if pl.generation == 3 else None)
    r = p.run()
    assert r.interrupted and r.history.shape == (3,) and r.polished is None
    full = Planner(case1, "iso", 6, 50, seed=0).run()
    assert torch.equal(r.history, full.history[:3])  # the run so far, bit for bit


def test_the_problem_call_of_a_round_is_the_planners_former_calls(case1):
    pr = PlanningProblem(case1)
    lo, hi = pr.bounds()
    g = torch.Generator().manual_seed(1)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand((2, case1.n_uavs, 9, lo.shape[-1]), generator=g)
    reps = x[..., 0, :].clone()
    alone, none = pr.fitness(x, None)
    assert none is None and torch.equal(alone, pr.single_costs(x))
    f, f_reps = pr.fitness(x, reps)
    rep = pr.representative_terms(reps)
    assert torch.equal(f, pr.fleet_fitness(x, reps, rep_terms=rep))
    assert torch.equal(f_reps, pr.representatives_fitness(rep))
    # a chunk of the same round reuses the representatives' terms; moved ones are evaluated anew
    assert torch.equal(pr.fitness(x[..., :4, :], reps)[0], f[..., :4])
    reps.add_(1.0)
    assert not torch.equal(pr.fitness(x, reps)[1], f_reps)
    assert torch.equal(pr.fitness(x, reps)[1], pr.representatives_fitness(pr.representative_terms(reps)))


def test_record_schema(case1):
    r = plan(case1, "iso", 8, 5, seed=0)
    rec = plan_record(r, case=1)
    json.dumps(rec)  # JSON-ready
    assert rec["case"] == 1 and rec["algorithm"] == "iso" and rec["seed"] == 0
    assert [u["id"] for u in rec["uavs"]] == [1, 2, 3]
    for u, uav in zip(rec["uavs"], case1.uavs, strict=True):
        assert u["waypoints_m"][0] == pytest.approx(list(uav.start))
        assert u["waypoints_m"][-1] == pytest.approx(list(uav.target))
        lo, hi = u["time_window_s"]
        assert lo == pytest.approx(u["range_km"] * 1000 / 60) and hi == pytest.approx(
            u["range_km"] * 1000 / 40)
    assert set(rec["cost"]) >= {"total", "fuel", "angle", "height", "threat", "coop"}
    assert len(rec["history"]["best_total"]) == 5
    assert "feasible" in rec["feasibility"]


def test_plan_cli_writes_result(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["plan", "--case", "2", "--pop", "10", "--iters", "5", "--quiet",
               "--out", str(out)])
    text = capsys.readouterr().out
    assert "Range/km" in text and "Time intersection" in text and "Feasibility" in text
    rec = json.loads(out.read_text())
    assert rec["case"] == 2 and len(rec["uavs"]) == 4
    assert rc == (0 if rec["feasibility"]["feasible"] else 1)


def test_plan_cli_waypoints(tmp_path):
    out = tmp_path / "r.json"
    main(["plan", "--case", "1", "--pop", "6", "--iters", "2", "--waypoints", "4", "--quiet",
          "--out", str(out)])
    assert len(json.loads(out.read_text())["uavs"][0]["waypoints_m"]) == 6


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan"], "--case"),
        (["plan", "--case", "4"], "--case"),
        (["plan", "--case", "1", "--algorithm", "abc"], "abc"),
        (["plan", "--scenario", "/nonexistent/s.toml"], "/nonexistent/s.toml"),
        (["plan", "--case", "1", "--pop", "0"], "--pop"),
        (["plan", "--case", "1", "--out", "/nonexistent/r.json"], "/nonexistent"),
    ],
)
def test_plan_cli_bad_input(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_plan_cli_bad_scenario_file_names_the_field(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"uavs": [{"start": [0, 0, 0], "target": [5000, 5000, 0]}],
                               "v_min": 70, "v_max": 60}))
    assert main(["plan", "--scenario", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "v_max" in err or "v_min" in err


def test_chunked_evaluation_equals_unchunked(case1, device):
    kw = dict(runs=2, seed=0, dtype=torch.float64, device=device)
    whole = Planner(case1, "iso", 13, 4, chunk_size=10_000, **kw)
    parts = Planner(case1, "iso", 13, 4, chunk_size=3, **kw)
    assert parts.chunk_size == 3
    for _ in range(4):
        whole.step()
        parts.step()
    assert torch.equal(whole.history, parts.history)
    assert torch.equal(whole.best_x, parts.best_x)


def test_chunk_size_from_memory_budget(case1, device):
    small = Planner(case1, "iso", 1000, 2, max_memory=1_000_000, device=device)
    big = Planner(case1, "iso", 1000, 2, max_memory=10_000_000_000, device=device)
    assert 1 <= small.chunk_size < 1000 <= big.chunk_size
    with pytest.raises(ValueError, match="chunk_size"):
        Planner(case1, "iso", 10, 2, chunk_size=0)


@pytest.mark.parametrize("case", [1, 2, 3])
def test_default_plan_per_case_is_feasible(case):
    """The default run (ISO, population 50, 100 generations, seed 0) of each paper case: every
    path from its start to its target, nothing below the terrain, intersecting time windows."""
    sc = Scenario.paper_case(case)
    r = plan(sc)
    rec = plan_record(r, case=case)
    feas = rec["feasibility"]
    assert feas["feasible"], feas["violations"]
    assert all(u["endpoints_ok"] and u["clearance_ok"] for u in feas["uavs"])
    assert rec["time_intersection_s"] is not None
    lo, hi = rec["time_intersection_s"]
    assert lo < hi
    assert r.cost.collision.sum().item() == 0.0
    # ranges are at least the straight-line distances
    for u, uav in zip(rec["uavs"], sc.uavs, strict=True):
        straight = sum((a - b) ** 2 for a, b in zip(uav.start, uav.target, strict=True)) ** 0.5
        assert u["range_km"] * 1000 >= straight - 1e-3


def test_threat_exposure_counts_cones_and_sites_apart(case1):
    rec = plan_record(plan(case1, "iso", 8, 5, seed=0), case=1)
    rec["feasibility"]["warnings"] = ["UAV 1: enters the threat cone of peak 2 by 3.0 m",
                                      "UAV 2: enters threat site 'radar east' by 3.0 m"]
    text = format_plan(rec)
    assert "Threat exposure (a cost, not a constraint): 1 cone entries, 1 threat-site entries" in text
    rec["feasibility"]["warnings"] = rec["feasibility"]["warnings"][:1]
    assert "Threat exposure (cost of eqs. 8-10, not a constraint): 1 cone entries" in format_plan(rec)


def head_on() -> Scenario:
    """Two UAVs head-on on lines 50 m apart at one safe altitude. The cost has no separation
    term, so polishing straightens both paths towards each other, into a separation fault."""
    return Scenario.make([(1000.0, 50000.0, 0.0), (99000.0, 50050.0, 0.0)],
                         [(99000.0, 50000.0, 70.0), (1000.0, 50050.0, 70.0)],
                         safe_altitudes=[200.0, 200.0], name="head-on")


def feasible_runs(sc: Scenario, paths: torch.Tensor) -> list[bool]:
    return [check_plan(sc, p)["feasible"] for p in paths]


def test_polish_keeps_feasible_plans_feasible():
    sc = head_on()
    planner = Planner(sc, "gwo", 20, 5, runs=8, seed=0)
    base = planner.run()
    x0, total0 = base.best_x.clone(), base.cost.total.clone()
    before = feasible_runs(sc, base.paths)
    unguarded = polish_plan(planner.problem, x0, 100, guard=False)
    loose = feasible_runs(sc, planner.problem.decode(unguarded.x.squeeze(-2).reshape(x0.shape)))
    # without the guard, polishing turns feasible run 6 into a separation fault (16 m < 100 m)
    broken = [k for k in range(8) if before[k] and not loose[k]]
    assert broken == [6], (before, loose)

    out = planner.polish(100)
    result = planner.result()
    after = feasible_runs(sc, result.paths)
    assert all(a for a, b in zip(after, before, strict=True) if b), (before, after)
    assert out.feasible.squeeze(-1).tolist() == after  # the guard's verdict is the report's
    held = (out.truncated | out.refused).squeeze(-1)
    assert held.nonzero().flatten().tolist() == broken
    # the runs the guard let through are the unguarded polish's, bit for bit; none got costlier
    assert torch.equal(out.x[~held], unguarded.x[~held])
    assert (result.cost.total <= total0).all()
    assert result.cost.total[6] > unguarded.f[6, 0]  # run 6 gave up some cost to stay feasible

    record = plan_record(result, run=6)
    assert record["feasibility"]["feasible"]
    assert record["polish"]["guard"] in ("truncated", "refused")
    assert f"Polish {record['polish']['guard']}: " in format_plan(record)
    assert plan_record(result, run=0)["polish"]["guard"] == "accepted"


@pytest.mark.parametrize(("feasible", "truncated", "refused", "guard"), [
    (True, False, False, "accepted"), (True, True, False, "truncated"),
    (True, False, True, "refused"), (False, False, False, "unguarded")])
def test_record_says_what_the_polish_guard_did(case1, feasible, truncated, refused, guard):
    r = plan(case1, "iso", 8, 2, seed=0, polish=2)
    assert plan_record(r)["polish"]["guard"] in ("accepted", "unguarded", "truncated", "refused")
    flags = {k: torch.tensor([[v]]) for k, v in
             (("feasible", feasible), ("truncated", truncated), ("refused", refused))}
    r = dataclasses.replace(r, polished=dataclasses.replace(r.polished, **flags))
    record = plan_record(r)
    assert record["polish"]["guard"] == guard
    assert set(record["polish"]) == {"steps", "improved", "seconds", "guard"}
    said = [line for line in format_plan(record).splitlines() if line.startswith("Polish")]
    assert said == ([f"Polish {guard}: {GUARD_OUTCOMES[guard]}"]
                    if guard in ("truncated", "refused") else [])
    # an unguarded polish adds no key
    r = dataclasses.replace(r, polished=dataclasses.replace(r.polished, feasible=None))
    assert set(plan_record(r)["polish"]) == {"steps", "improved", "seconds"}
