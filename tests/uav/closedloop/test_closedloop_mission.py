"""The closed-loop mission: events checked before any work, re-plans from the fleet's state with
the envelope held across the switch, fallbacks reported, the past left as flown, determinism,
resuming bit for bit, and a stretch of flight continued from where another left off."""

from __future__ import annotations

import dataclasses
import io
import math

import pytest
import torch

from torchiso.core.stop import StopFlag
from torchiso.uav.closedloop import EventError, Mission, World, events_from_dict, replan
from torchiso.uav.flight.pointmass import airframes
from torchiso.uav.flight.simulate import simulate


def _event(**kw):
    return {"events": [kw]}


@pytest.mark.parametrize("raw, message", [
    (_event(kind="lose_uav", uav=1, at_s=-1.0), "events[0].at_s: is before the mission's start"),
    (_event(kind="lose_uav", uav=1, at_s=5.0, known_s=-2.0), "events[0].known_s: is before"),
    (_event(kind="lose_uav", uav=4, at_s=5.0), "events[0].uav: no such UAV: the fleet has UAVs 1 to 3"),
    (_event(kind="lose_uav", uav=0, at_s=5.0), "events[0].uav: must be >= 1"),
    (_event(kind="lose_uav", uav=1, at_s=1e6), "events[0].at_s: is after the mission's end"),
    (_event(kind="no_fly", at_s=5.0, center=[90000.0, 5000.0], radius_m=500.0),
     "events[0]: lies 77.5 km outside the planning area"),
    (_event(kind="no_fly", at_s=5.0, center=[11000.0, 6000.0], radius_m=300.0),
     "lies in no-fly zone"),
    (_event(kind="move_target", uav=2, at_s=5.0, target=[20000.0, 6000.0, 100.0]),
     "events[0]: uavs[1].target[0]: x outside the planning space"),
    (_event(kind="wind", at_s=5.0, speed_mps=3.0, from_deg=400.0), "events[0].from_deg: must be in [0, 360)"),
    (_event(kind="storm", at_s=5.0), "events[0].kind: must be one of"),
    (_event(kind="lose_uav", uav=1, at_s=5.0, colour="red"), "events[0].colour: unknown key"),
    ({"events": [{"kind": "lose_uav", "uav": 2, "at_s": 5.0}, {"kind": "lose_uav", "uav": 2, "at_s": 9.0}]},
     "events[1].uav: UAV 2 is lost at 5 s (events[0])"),
])
def test_bad_events_are_one_line_naming_the_field(scenario, raw, message):
    with pytest.raises(EventError) as err:
        events_from_dict(raw, scenario)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_events_in_metres_and_lat_lon_and_their_times(scenario, events):
    assert [e.kind for e in events] == ["no_fly", "lose_uav", "move_target", "wind"]
    assert events.times_s() == [40.0, 45.0, 60.0, 70.0, 80.0, 90.0]
    assert events.events[1].uav == 2 and events.events[2].target_m == (11000.0, 1500.0, 100.0)
    lat, lon, _ = scenario.origin.to_geodetic(6500.0, 6000.0, 0.0)
    square = [[lat - 0.005, lon - 0.005], [lat - 0.005, lon + 0.005], [lat + 0.005, lon + 0.005],
              [lat + 0.005, lon - 0.005]]
    geo = events_from_dict(_event(kind="threat", at_s=3.0, polygon_geo=square), scenario)
    (zone,) = [e.zone for e in geo]
    xs = [p[0] for p in zone.outer_m]
    assert zone.kind == "threat" and min(xs) < 6500.0 < max(xs)
    assert abs((max(xs) - min(xs)) - 2 * 0.005 * 111320 * math.cos(math.radians(lat))) < 20.0


def test_a_stretch_continues_where_the_last_left_off_bit_for_bit():
    paths = torch.tensor([[[0.0, 0.0, 200.0], [800.0, 300.0, 250.0], [2500.0, 0.0, 220.0]]],
                         dtype=torch.float64)
    frame = airframes([None], 12.0, 18.0)
    g = torch.full((1, 2), 15.0, dtype=torch.float64)
    whole = simulate(paths, frame, g, max_time_s=60.0, wind_mps=(2.0, -1.0))
    first = simulate(paths, frame, g, max_time_s=25.0, wind_mps=(2.0, -1.0))
    rest = simulate(paths, frame, g, max_time_s=35.0, wind_mps=(2.0, -1.0), start=first.end)
    assert first.steps + rest.steps == whole.steps
    for a, b in zip(whole.end.state, rest.end.state, strict=True):
        assert torch.equal(a, b)
    assert torch.equal(whole.end.leg, rest.end.leg) and int(whole.end.leg) == 1
    assert torch.equal(whole.end.integral_mps, rest.end.integral_mps)


#: A re-plan that ends at its generation cap, well inside its deadline: a deterministic mission.
QUICK = {"replan_budget_s": 2.0, "replan_iters": 4, "pop": 8, "plan_iters": 15}


def _run(scenario, events, **kw):
    m = Mission(scenario, events, **{**QUICK, **kw})
    m.run()
    return m


def _same(a: Mission, b: Mission) -> None:
    sa, sb = a.summary(), b.summary()
    for s in (sa, sb):
        s.pop("replan_wall_s"), s.pop("first_plan")
        for d in s["decisions"]:
            d.pop("wall_s", None)
    assert sa == sb
    assert len(a.stretches) == len(b.stretches)
    for x, y in zip(a.stretches, b.stretches, strict=True):
        assert torch.equal(x["track_m"], y["track_m"]) and torch.equal(x["times_s"], y["times_s"])


def test_the_mission_reacts_to_each_event_and_is_deterministic(scenario, events):
    m = _run(scenario, events)
    s = m.summary()
    assert [d["labels"] for d in s["decisions"]] == [
        ["no-fly zone 'pop-up' appears"], ["UAV 3 lost"], ["UAV 1's target moves"],
        ["the wind turns: 5 m/s from 270 deg"]]
    assert all(d["status"] in ("replanned", "fallback", "kept") for d in s["decisions"])
    assert s["decisions"][1]["uavs"] == [1, 2]  # the lost UAV is planned for no more
    assert s["lost"] == {"3": pytest.approx(60.0)}
    assert set(s["arrivals_s"]) == {"1", "2"} and s["all_survivors_arrived"]
    # UAV 1 lands at its moved target
    t, p = m.tracks()[0]
    assert torch.linalg.vector_norm(p[-1, :2] - torch.tensor([11000.0, 1500.0], dtype=p.dtype)) < 60.0
    assert s["zone_entries_total"] == s["no_fly_entries"] == 0
    assert s["min_separation_m"] > 1000.0 and s["min_clearance_m"] > 0.0
    # each decision's plan starts from where the aircraft were at its switch
    for plan in m.plans[1:]:
        stretch = next(x for x in m.stretches if x["plan"] == plan.index)
        assert torch.allclose(plan.paths[:, 0], stretch["track_m"][0], atol=1e-9)
    _same(m, _run(scenario, events))


def test_the_new_plan_leaves_along_the_present_track(scenario, events):
    m = Mission(scenario, events, **QUICK)
    m.step()
    m.fly(45.0)
    m.learned.add(0)
    st, world = m.state, m.world()
    out = replan(world, st, m.plan.paths, [m._route(u, i) for i, u in enumerate(st.uavs)],
                 wind_mps=m.wind_mps(), budget_s=2.0, iters=3, pop=8, seed=1)
    ground = st.ground_velocity(torch.tensor(m.wind_mps()))
    first = out.paths[:, 1] - out.paths[:, 0]
    cos = (first[:, :2] * ground[:, :2]).sum(-1) / (first[:, :2].norm(dim=-1) * ground[:, :2].norm(dim=-1))
    assert torch.all(cos > 1 - 1e-9)  # the lead leg: the aircraft's own track over the ground
    assert torch.equal(out.paths[:, 0], st.position_m.double())
    # the past is as flown: up to the first switch, a re-planning mission flies as one that never does
    warm, none = _run(scenario, events), _run(scenario, events, policy="none")
    switch = warm.decisions[0]["switch_s"]
    for u in range(3):
        (ta, pa), (tb, pb) = warm.tracks()[u], none.tracks()[u]
        assert torch.equal(ta[ta < switch], tb[tb < switch]) and len(ta[ta < switch]) > 50
        assert torch.equal(pa[ta < switch], pb[tb < switch])


def test_no_plan_in_time_is_a_reported_fallback(scenario, events):
    m = Mission(scenario, events, **QUICK)
    m.step()
    m.fly(45.0)
    m.learned.add(0)
    st, world = m.state, m.world()
    routes = [m._route(u, i) for i, u in enumerate(st.uavs)]
    out = replan(world, st, m.plan.paths, routes, budget_s=1e-9, iters=3, pop=8)
    assert out.status == "fallback" and not out.feasible and out.violations == ["no generation ran"]
    assert len(out.actions) == 3 and set(out.actions) <= {"continue", "return", "hold"}
    # UAV 2 flies at the pop-up zone: it does not carry on into it
    assert out.actions[1] in ("return", "hold") and out.actions[0] == out.actions[2] == "continue"
    hold = replan(World(world.base, world.zones, world.targets), st, m.plan.paths,
                  [r[-1:].expand(2, 3) for r in routes], budget_s=1e-9, iters=3, pop=8)
    assert hold.actions[1] in ("return", "hold")


def test_a_stopped_mission_resumes_bit_for_bit(scenario, events):
    straight = _run(scenario, events)
    flag = StopFlag()
    m = Mission(scenario, events, **QUICK)

    def after(mission):
        if len(mission.decisions) == 2:
            flag.request("SIGTERM")

    assert m.run(flag, after) is True
    buffer = io.BytesIO()
    torch.save(m.state_dict(), buffer)
    buffer.seek(0)
    again = Mission(scenario, events, **QUICK)
    again.load_state_dict(torch.load(buffer, weights_only=True))
    assert again.t_s == m.t_s and len(again.decisions) == 2
    assert again.run() is False
    _same(straight, again)


def test_a_stop_inside_a_re_plan_undoes_the_step(scenario, events):
    m = Mission(scenario, events, **QUICK)
    m.step()
    m.step()  # to 40 s: the zone appears, unknown yet
    before = m.state_dict()
    flag = StopFlag()
    flag.request("SIGTERM")
    assert m.step(flag) is False  # to 45 s, where it becomes known: the re-plan stops
    after = m.state_dict()
    assert after["t_s"] == before["t_s"] == pytest.approx(40.0)
    assert after["decisions"] == before["decisions"] == []
    assert len(after["stretches"]) == len(before["stretches"])
    m.step()
    assert len(m.decisions) == 1


def test_a_policy_that_never_re_plans_flies_into_the_zone(scenario, events):
    # UAV 2's first plan crosses the pop-up zone: without re-plans it enters it after knowing
    s = _run(scenario, dataclasses.replace(events, events=events.events[:1]), policy="none").summary()
    assert s["decisions"][0]["status"] == "kept"
    assert [(z["uav"], z["kind"]) for z in s["zone_entries_after_known"]] == [(2, "no_fly")]
    assert s["no_fly_entries"] == 1
    warm = _run(scenario, dataclasses.replace(events, events=events.events[:1])).summary()
    assert warm["zone_entries_total"] == 0


def test_bad_mission_settings(scenario, events, events_dict):
    with pytest.raises(ValueError, match="policy: must be one of warm, cold, none"):
        Mission(scenario, events, policy="hope")
    with pytest.raises(ValueError, match="replan_budget_s: must be a number > 0"):
        Mission(scenario, events, replan_budget_s=0.0)
    assert events_dict["events"][0]["kind"] == "no_fly"
