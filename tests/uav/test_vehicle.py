"""Vehicle envelopes: the records and file tables, their one-line errors, the segments' ground
speeds against hand computations, the cost's envelope penalty and windows, the dense check and
the report (docs/MODEL.md, "Vehicle envelopes")."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from torchiso.cli.main import main
from torchiso.uav import PlanningProblem, Scenario, ScenarioError, check_plan
from torchiso.uav.vehicle import (
    Envelope,
    Limit,
    VehicleError,
    envelope_depth,
    flown_margins,
    schedule,
    segment_speeds,
    turn_lead_shortfall,
    vehicle_params,
)

F64 = torch.float64


def one(env: Envelope | None, v_min: float = 12.0, v_max: float = 18.0):
    return vehicle_params([env], v_min, v_max).for_batch(0)


def leg(dx: float, dz: float, dy: float = 0.0) -> torch.Tensor:
    return torch.tensor([[0.0, 0.0, 100.0], [dx, dy, 100.0 + dz]], dtype=F64)


# --- records and file tables ------------------------------------------------------------------
def test_a_file_table_reads_back_equal():
    raw = {"kind": "fixed_wing", "stall_speed_mps": 9, "max_airspeed_mps": 26, "max_bank_deg": 30,
           "climb": 15, "descent": {"speeds_mps": [12, 18], "angle_deg": [3.3, 4.6]},
           "wind_speed_mps": 4, "wind_from_deg": 270, "source": "test"}
    env = Envelope.from_dict(raw)
    assert env.lowest_airspeed_mps == pytest.approx(11.7)
    assert env.wind_mps == pytest.approx((4.0, 0.0))  # from the west: the air moves east
    assert Envelope.from_dict(env.to_dict()) == env
    assert env.descent.angle_rad([15.0]) == pytest.approx([math.radians(3.95)])


@pytest.mark.parametrize(("raw", "message"), [
    ({"stall_speed_mps": -1}, "stall_speed_mps: must be > 0, got -1"),
    ({"kind": "blimp"}, "kind: must be one of fixed_wing, multirotor, got 'blimp'"),
    ({"climb": {"angle_deg": 95}}, "climb.angle_deg: must be in (0, 90) degrees, got 95.0"),
    ({"descent": {"angle_deg": [3, 4]}}, "descent.angle_deg: a table of angles needs speeds_mps"),
    ({"wind_speed_mps": 3}, "wind_from_deg: give it with wind_speed_mps"),
    ({"stall_speed_mps": 9, "min_airspeed_mps": 8}, "min_airspeed_mps: must be > stall_speed_mps"),
    ({"bank": 30}, "bank: unknown key"),
])
def test_bad_tables_are_one_line(raw, message):
    with pytest.raises(VehicleError) as err:
        Envelope.from_dict(raw)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


# --- scenario files ---------------------------------------------------------------------------
def _data(**vehicle):
    sc = Scenario.make([(0.0, 0.0, 100.0), (0.0, 2000.0, 100.0)], [(20000.0, 0.0, 150.0),
                       (20000.0, 2000.0, 150.0)], [100.0, 100.0], space=(30000.0, 30000.0, 1000.0),
                       v_min=12.0, v_max=18.0, n_waypoints=4, name="two")
    data = sc.to_dict()
    if vehicle:
        data["vehicle"] = vehicle
    return data


def test_the_fleet_table_and_a_uavs_keys_merge_and_round_trip():
    data = _data(stall_speed_mps=9.0, descent=4.0)
    data["uavs"][1]["vehicle"] = {"descent": 6.0, "max_bank_deg": 30.0}
    sc = Scenario.from_dict(data)
    a, b = (u.vehicle for u in sc.uavs)
    assert a == Envelope(stall_speed_mps=9.0, descent=Limit((4.0,)))
    assert b == Envelope(stall_speed_mps=9.0, descent=Limit((6.0,)), max_bank_deg=30.0)
    assert Scenario.from_dict(sc.to_dict()) == sc
    same = Scenario.from_dict(_data(stall_speed_mps=9.0))
    assert same.to_dict()["vehicle"] == {"kind": "fixed_wing", "stall_speed_mps": 9.0}
    assert Scenario.from_dict(same.to_dict()) == same
    assert Scenario.from_dict(_data()).envelopes is None


@pytest.mark.parametrize(("fleet", "uav", "message"), [
    ({"stall_speed_mps": "x"}, None, "vehicle.stall_speed_mps: must be a number"),
    ({}, {"max_bank_deg": 100}, "uavs[1].vehicle.max_bank_deg: must be in (0, 90) degrees"),
    ({"stall_speed_mps": 10.0}, None, "uavs[0].vehicle: v_min: below the lowest safe airspeed 13 m/s"),
    ({"max_airspeed_mps": 16.0}, None, "uavs[0].vehicle: v_max: above max_airspeed_mps = 16.0"),
    ({"wind_speed_mps": 12.0, "wind_from_deg": 90.0}, None,
     "uavs[0].vehicle.wind_speed_mps: must be below the lowest airspeed commanded, 12.0 m/s"),
    # 50 m of climb over at most 5 legs of the space's diagonal (212 km) at 0.01 degrees: 37 m
    ({"climb": 0.01}, None, "uavs[0].vehicle.climb: the target lies 50.0 m above its start, more "
                            "than the 37.0 m the limit allows"),
])
def test_an_envelope_no_plan_can_satisfy_is_refused(fleet, uav, message):
    data = _data(**fleet) if fleet else _data()
    if uav is not None:
        data["uavs"][1]["vehicle"] = uav
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(data)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


BAD_TOML = """
v_min = 12.0
v_max = 18.0
space = [30000.0, 30000.0, 1000.0]
n_waypoints = 4

[vehicle]
stall_speed_mps = 10.0

[[uavs]]
start = [0.0, 0.0, 100.0]
target = [20000.0, 0.0, 150.0]
"""


def test_the_cli_refuses_it_in_one_line_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD_TOML)
    out = tmp_path / "r.json"
    assert main(["plan", "--scenario", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "v_min: below the lowest safe airspeed 13 m/s" in err
    assert not out.exists()


# --- segments against hand computations ---------------------------------------------------------
def test_calm_air_ground_speed_is_the_horizontal_part():
    s = segment_speeds(leg(1000.0, 50.0), one(None))
    cos = 1000.0 / math.hypot(1000.0, 50.0)
    assert s.g_lo.item() == pytest.approx(12.0 * cos) and s.g_hi.item() == pytest.approx(18.0 * cos)
    assert s.excess_rad.item() == 0.0


@pytest.mark.parametrize("towards", [1.0, -1.0])
def test_tailwind_and_headwind_add_along_the_leg(towards):
    env = Envelope(wind_speed_mps=4.0, wind_from_deg=270.0)  # the air moves east at 4 m/s
    s = segment_speeds(leg(towards * 1000.0, 0.0), one(env))
    assert s.g_lo.item() == pytest.approx(12.0 + towards * 4.0)
    assert s.g_hi.item() == pytest.approx(18.0 + towards * 4.0)


def test_crosswind_and_slope_solve_eq_v1():
    env = Envelope(wind_speed_mps=5.0, wind_from_deg=180.0)  # blowing north, across an east leg
    s = segment_speeds(leg(1000.0, 100.0), one(env))
    a, slope = 18.0, 0.1
    g = math.sqrt((a * a - 25.0) / (1.0 + slope * slope))  # a^2 = g^2 + w_perp^2 + (s g)^2
    assert s.g_hi.item() == pytest.approx(g)


def test_the_descent_limit_is_refined_where_the_margin_crosses_zero():
    # descent limit 3 deg at 12 m/s rising to 6 deg at 18: a 4.5 deg descent is flyable from 15 m/s
    env = Envelope(descent=Limit((3.0, 6.0), (12.0, 18.0)))
    dz = -1000.0 * math.tan(math.radians(4.5))
    s = segment_speeds(leg(1000.0, dz), one(env))
    assert s.a_lo.item() == pytest.approx(15.0, abs=1e-6) and s.a_hi.item() == pytest.approx(18.0)
    assert s.excess_rad.item() == 0.0
    steep = segment_speeds(leg(1000.0, -1000.0 * math.tan(math.radians(8.0))), one(env))
    assert steep.excess_rad.item() == pytest.approx(math.radians(2.0), abs=1e-9)
    depth, _ = envelope_depth(leg(1000.0, -1000.0 * math.tan(math.radians(8.0))), one(env))
    assert depth.item() == pytest.approx(1000.0 * math.radians(2.0), rel=1e-9)


def test_a_turn_needs_its_lead_within_half_the_shorter_leg():
    env = Envelope(max_bank_deg=30.0)
    vp = one(env)
    path = torch.tensor([[0.0, 0.0, 100.0], [100.0, 0.0, 100.0], [100.0, 1000.0, 100.0]], dtype=F64)
    radius = 18.0 ** 2 / (9.80665 * math.tan(math.radians(30.0)))
    short = turn_lead_shortfall(path, segment_speeds(path, vp), vp)
    assert short.item() == pytest.approx(radius * math.tan(math.radians(45.0)) - 50.0)
    flown = flown_margins(path, env, torch.full((2,), 18.0))
    assert flown.turn_margin_m.item() == pytest.approx(-short.item())


def test_the_schedule_arrives_together_and_sums_to_the_arrival():
    env = Envelope(descent=Limit((3.0, 6.0), (12.0, 18.0)))
    paths = torch.tensor([[[0, 0, 300], [2000, 0, 250], [4000, 0, 100]],
                          [[0, 500, 300], [2000, 700, 300], [4500, 500, 100]]], dtype=F64)
    vp = vehicle_params([env, env], 12.0, 18.0)
    plan = schedule(paths, vp)
    assert plan.common
    torch.testing.assert_close(plan.leg_time_s.sum(-1), torch.full((2,), plan.arrival_s, dtype=F64))
    # the paper's vehicle: one 3-D speed per UAV, each leg's ground speed its horizontal part
    calm = schedule(paths, vehicle_params([None, None], 12.0, 18.0), 300.0)
    d = paths[:, 1:] - paths[:, :-1]
    speed = torch.linalg.vector_norm(d, dim=-1).sum(-1, keepdim=True) / 300.0
    torch.testing.assert_close(calm.ground_speed_mps,
                               speed * torch.linalg.vector_norm(d[..., :2], dim=-1)
                               / torch.linalg.vector_norm(d, dim=-1))


# --- the cost -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fleet():
    base = Scenario.make([(0.0, 0.0, 700.0), (0.0, 3000.0, 700.0)], [(20000.0, 0.0, 100.0),
                         (20000.0, 3000.0, 100.0)], [100.0, 100.0], space=(30000.0, 30000.0, 1000.0),
                         v_min=12.0, v_max=18.0, n_waypoints=4, name="two", cone_slope_deg=45.0,
                         d_t_min=0.0)
    env = Envelope(stall_speed_mps=9.0, descent=Limit((3.3, 4.6), (12.0, 18.0)), max_bank_deg=30.0)
    with_env = dataclasses.replace(base, uavs=tuple(dataclasses.replace(u, vehicle=env)
                                                    for u in base.uavs))
    return base, with_env


def _straight(sc, drop_at: float) -> torch.Tensor:
    """Straight paths holding the start's height until ``drop_at`` of the way, then descending."""
    f = torch.linspace(0.0, 1.0, sc.n_points, dtype=F64)
    out = []
    for u in sc.uavs:
        s, e = torch.tensor(u.start, dtype=F64), torch.tensor(u.target, dtype=F64)
        p = s + f[:, None] * (e - s)
        z = torch.where(f <= drop_at, s[2], s[2] + (e[2] - s[2]) * (f - drop_at) / (1.0 - drop_at))
        out.append(torch.cat([p[:, :2], z[:, None]], -1))
    return torch.stack(out)


def test_without_an_envelope_the_cost_is_the_papers(fleet):
    base, _ = fleet
    pb = PlanningProblem(base, dtype=F64)
    assert pb.params.vehicle is None
    cost = pb.evaluate(_straight(base, 0.8))
    lengths = cost.fuel
    assert torch.equal(cost.t_lo, (lengths / 18.0).amax(-1))
    assert torch.equal(cost.t_hi, (lengths / 12.0).amin(-1))
    assert torch.equal(cost.envelope, torch.zeros_like(cost.envelope))


def test_a_path_beyond_the_envelope_ranks_below_a_clear_one(fleet):
    base, with_env = fleet
    pb = PlanningProblem(with_env, dtype=F64)
    steep, gentle = _straight(with_env, 0.8), _straight(with_env, 0.0)  # 600 m in 4 km, or in 20
    c_steep, c_gentle = pb.evaluate(steep), pb.evaluate(gentle)
    assert (c_steep.envelope > 0).all() and (c_gentle.envelope == 0).all()
    assert c_steep.total > c_gentle.total + 1.0  # the penalty's step
    paper = PlanningProblem(base, dtype=F64)
    assert paper.evaluate(steep).total < paper.evaluate(gentle).total + 1.0
    # the windows of the speeds each segment holds: the descent slows the slowest arrival
    assert (c_gentle.t_lo >= paper.evaluate(gentle).t_lo - 1e-9).all()


def test_the_coevolution_fitness_equals_the_fleet_total_with_an_envelope(fleet):
    _, with_env = fleet
    pb = PlanningProblem(with_env, dtype=F64)
    lo, hi = pb.bounds()
    u01 = torch.rand(2, 3, pb.dim, dtype=F64, generator=torch.Generator().manual_seed(0))
    x = lo.unsqueeze(1) + u01 * (hi - lo).unsqueeze(1)
    reps = x[:, 0]
    fit, _ = pb.fitness(x, reps)
    for u in range(2):
        for i in range(3):
            fleet_x = reps.clone()
            fleet_x[u] = x[u, i]
            torch.testing.assert_close(fit[u, i], pb.objective(fleet_x))


def test_gradients_flow_through_the_penalty_and_the_windows(fleet):
    _, with_env = fleet
    pb = PlanningProblem(with_env, dtype=F64)
    paths = _straight(with_env, 0.8).requires_grad_(True)
    cost = pb.evaluate(paths, smooth=True)
    (g_env,) = torch.autograd.grad(cost.envelope.sum(), paths, retain_graph=True)
    (g_win,) = torch.autograd.grad(cost.t_lo, paths)
    assert torch.isfinite(g_env).all() and g_env[:, 1:-1].abs().sum() > 0
    assert torch.isfinite(g_win).all() and g_win[:, 1:-1].abs().sum() > 0


# --- the dense check and the report ---------------------------------------------------------------
def test_check_plan_flags_the_envelope_and_gives_the_schedule(fleet):
    base, with_env = fleet
    steep = _straight(with_env, 0.8)
    report = check_plan(with_env, steep)
    assert any("beyond its envelope" in v for v in report["violations"])
    worst = report["uavs"][0]["envelope"]
    assert worst["angle_margin_deg"] < 0 and worst["airspeed_margin_mps"] >= 0
    gentle = check_plan(with_env, _straight(with_env, 0.0))
    assert not any("envelope" in v for v in gentle["violations"])
    for u in gentle["uavs"]:
        assert sum(u["leg_times_s"]) == pytest.approx(gentle["arrival_time_s"])
    paper = check_plan(base, steep)
    for u in paper["uavs"]:
        assert "envelope" not in u
        assert sum(u["leg_times_s"]) == pytest.approx(paper["arrival_time_s"])
        assert len(u["leg_speeds_mps"]) == base.n_points - 1


def test_the_report_and_result_json_carry_the_margins_and_the_depth(fleet):
    from torchiso.uav.planner import plan
    from torchiso.uav.report import format_plan, plan_record

    base, with_env = fleet
    result = plan(with_env, "gwo", 8, 3, seed=0)
    rec = plan_record(result)
    for u, checked in zip(rec["uavs"], rec["feasibility"]["uavs"], strict=True):
        assert u["cost"]["envelope_m"] >= 0.0
        assert u["envelope"] == checked["envelope"]
        assert u["time_window_s"] == checked["window_s"]
        assert set(u["envelope"]) >= {"angle_margin_deg", "turn_margin_m", "airspeed_margin_mps"}
    text = format_plan(rec)
    assert "Vehicle envelope, worst margins" in text
    first = rec["uavs"][0]["envelope"]
    assert f"UAV 1: {first['angle_margin_deg']:+.2f} deg, {first['turn_margin_m']:+.1f} m" in text
    paper = plan_record(plan(base, "gwo", 8, 3, seed=0))
    assert "envelope" not in paper["uavs"][0] and paper["uavs"][0]["cost"]["envelope_m"] == 0.0
    assert "Vehicle envelope" not in format_plan(paper)


def test_a_rounds_scores_are_the_fleets_with_envelopes(fleet):
    """The round scores each candidate against what the other UAVs' representatives bring
    (``fleet_others``, made once a round): with envelopes their narrowest window, the fleet
    total of the assembled fleet."""
    for sc in fleet:
        pr = PlanningProblem(sc, dtype=F64)
        lo, hi = pr.bounds()
        g = torch.Generator().manual_seed(3)
        x = lo[:, None] + (hi - lo)[:, None] * torch.rand(pr.n_uavs, 5, lo.shape[-1], generator=g,
                                                          dtype=F64)
        reps = x[:, 0].clone()
        f, f_reps = pr.fitness(x, reps)
        want = torch.empty_like(f)
        for u in range(pr.n_uavs):
            for i in range(x.shape[1]):
                fleet_x = reps.clone()
                fleet_x[u] = x[u, i]
                want[u, i] = pr.objective(fleet_x)
        torch.testing.assert_close(f, want, rtol=1e-12, atol=0.0)
        torch.testing.assert_close(f_reps, pr.objective(reps).expand(pr.n_uavs), rtol=1e-12, atol=0.0)


def test_a_round_with_envelopes_makes_no_tensor_from_host_data():
    """The cost of a scenario with vehicle envelopes (Jacksboro's) makes every constant on the
    candidates' device: a round has no ``lift_fresh`` (a tensor from Python data, on a GPU a
    host-to-device copy that blocks the host), on the torch path the GPU takes."""
    import collections
    from pathlib import Path

    from torch.utils._python_dispatch import TorchDispatchMode

    from torchiso.uav.problem import PlanningProblem
    from torchiso.uav.scenario import Scenario

    class Ops(TorchDispatchMode):
        def __init__(self):
            super().__init__()
            self.count = collections.Counter()

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            self.count[str(func)] += 1
            return func(*args, **(kwargs or {}))

    sc = Scenario.from_file(Path(__file__).resolve().parents[2] / "examples" / "jacksboro.toml")
    assert sc.envelopes is not None
    problem = PlanningProblem(sc)
    problem.fused = False  # the route a GPU takes
    lo, hi = problem.bounds()
    g = torch.Generator().manual_seed(0)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand(sc.n_uavs, 40, lo.shape[-1], generator=g)
    problem.fitness(x, None)
    problem.fitness(x, x[:, 0])
    with Ops() as ops:
        problem.fitness(x.clone(), x[:, 1].clone())
    assert ops.count["aten.where.self"] > 0  # the envelopes' margins were computed
    assert ops.count["aten.lift_fresh.default"] == 0
