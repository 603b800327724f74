"""``torchiso mission``: bad input refused in one line before any work, the summary, the
recording on one mission timeline, the mission updates read back with pymavlink, SIGTERM and
resuming from the checkpoint bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from torchiso.cli.main import main

QUICK = ["--replan-budget", "2", "--replan-iters", "4", "--pop", "8", "--iters", "15", "--quiet"]


def _toml(value) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(value)


def _write(path: Path, data: dict) -> Path:
    lines = []
    for k, v in data.items():
        if isinstance(v, list) and v and isinstance(v[0], dict):
            for t in v:
                lines.append(f"[[{k}]]")
                lines += [f"{a} = {_toml(b)}" for a, b in t.items()]
        elif isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{a} = {_toml(b)}" for a, b in v.items()]
        else:
            lines.insert(0, f"{k} = {_toml(v)}")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def files(tmp_path, scenario_dict, events_dict):
    return (_write(tmp_path / "small.toml", scenario_dict), _write(tmp_path / "events.toml", events_dict))


@pytest.mark.parametrize("edit, message", [
    (lambda e: e["events"][1].update(uav=7), "events[1].uav: no such UAV: the fleet has UAVs 1 to 3, got 7"),
    (lambda e: e["events"][0].update(at_s=-3.0),
     "events[0].at_s: is before the mission's start (0 s), got -3"),
    (lambda e: e.update(end_s=50.0),
     "events[1].at_s: is after the mission's end (50.0 s; set end_s), got 60"),
])
def test_bad_events_exit_2_before_any_work(tmp_path, capsys, scenario_dict, events_dict, edit, message):
    raw = json.loads(json.dumps(events_dict))
    edit(raw)
    sc = _write(tmp_path / "small.toml", scenario_dict)
    ev = _write(tmp_path / "events.toml", raw)
    out = tmp_path / "out.json"
    assert main(["mission", str(sc), "--events", str(ev), "--out", str(out), *QUICK]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_bad_options_exit_2(tmp_path, capsys, files):
    sc, ev = files
    assert main(["mission", str(sc), "--case", "3", "--events", str(ev)]) == 2
    assert "give a SCENARIO file or --case" in capsys.readouterr().err
    assert main(["mission", str(sc)]) == 2
    assert "--events EVENTS.toml is required" in capsys.readouterr().err
    assert main(["mission", "--case", "3", "--events", str(ev), "--export-dir", str(tmp_path / "x")]) == 2
    assert "has no [origin]" in capsys.readouterr().err
    assert main(["mission", str(sc), "--events", str(tmp_path / "nope.toml")]) == 2
    assert "the file does not exist" in capsys.readouterr().err


def test_the_mission_its_recording_and_its_updates(tmp_path, capsys, files):
    mavwp = pytest.importorskip("pymavlink.mavwp")
    pytest.importorskip("pymap3d")
    from torchiso.uav.recording import read_rows

    sc, ev = files
    out, rrd, updates = tmp_path / "mission.json", tmp_path / "mission.rrd", tmp_path / "updates"
    assert main(["mission", str(sc), "--events", str(ev), "--out", str(out), "--rrd", str(rrd),
                 "--export-dir", str(updates), *QUICK]) == 0
    text = capsys.readouterr().out
    assert "Re-plan latency: median" in text and "Arrival spread of the survivors" in text
    summary = json.loads(out.read_text())
    decisions = summary["decisions"]
    assert len(decisions) == 4 and summary["lost"] == {"3": pytest.approx(60.0)}

    # the updates, in upload order, read back by pymavlink
    manifest = json.loads((updates / "manifest.json").read_text())["updates"]
    names = [m["name"] for m in manifest]
    assert names == sorted(names) and names[0] == "00-t0000.0s" and len(manifest) == 1 + sum(
        d["status"] != "kept" for d in decisions)
    homes = {}
    for m in manifest:
        for u in m["uavs"]:
            w = mavwp.MAVWPLoader()
            w.load(str(updates / m["name"] / f"uav{u}.waypoints"))
            cmds = [w.wp(k).command for k in range(1, w.count())]
            home = (w.wp(0).x, w.wp(0).y)
            homes.setdefault(u, home)
            assert home == pytest.approx(homes[u], abs=1e-9)  # always the launch site
            assert cmds[-1] == 21  # lands
            if m["update"] == 0:
                assert cmds[0] == 22  # the first plan takes off
            else:
                assert 22 not in cmds and cmds[0] == 178  # an update in the air: its speed first
            assert (updates / m["name"] / f"uav{u}.plan").exists()
    last = manifest[-1]
    assert 3 not in last["uavs"]  # the lost UAV gets no update after its loss

    # one recording: events and decisions on mission_time, each re-plan's cost on generation
    times, texts = read_rows(rrd, "events", "TextLog:text", timeline="mission_time")
    flat = [t[0] for t in texts]
    assert any("UAV 3 lost" in t for t in flat) and any("decision 1" in t for t in flat)
    assert times[0] == pytest.approx(40e9)  # durations in nanoseconds: the zone appears at 40 s
    gens, costs = read_rows(rrd, "replan/1/cost", "Scalars:scalars", timeline="generation")
    assert list(gens) == list(range(1, len(gens) + 1)) and len(gens) == decisions[0]["generations"]
    plans, _ = read_rows(rrd, "world/plan", "LineStrips3D:strips", timeline="mission_time")
    assert len(plans) == len(manifest)
    flown, _ = read_rows(rrd, "world/flown/uav1", "Points3D:positions", timeline="mission_time")
    assert flown[-1] / 1e9 == pytest.approx(summary["arrivals_s"]["1"], abs=1.0)


def _run(args, **kw):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    return subprocess.Popen([sys.executable, "-m", "torchiso", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_sigterm_ends_with_the_result_so_far_and_resume_continues_bit_for_bit(tmp_path, files):
    sc, ev = files
    whole = tmp_path / "whole.json"
    p = _run(["mission", str(sc), "--events", str(ev), "--out", str(whole), *QUICK])
    assert p.wait(timeout=600) == 0, p.stderr.read()
    ck, part, rest = tmp_path / "m.ckpt", tmp_path / "part.json", tmp_path / "rest.json"
    p = _run(["mission", str(sc), "--events", str(ev), "--out", str(part),
              "--checkpoint", str(ck), *QUICK])
    deadline = time.monotonic() + 300
    while not ck.exists() and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    code = p.wait(timeout=600)
    if code == 0:
        pytest.skip("the mission ended before the signal came")
    assert code == 143, p.stderr.read()
    stopped = json.loads(part.read_text())
    assert stopped["stopped"] is True and stopped["time_s"] < json.loads(whole.read_text())["time_s"]
    p = _run(["mission", "--resume", str(ck), "--out", str(rest), "--quiet"])
    assert p.wait(timeout=600) == 0, p.stderr.read()
    a, b = json.loads(whole.read_text()), json.loads(rest.read_text())
    for s in (a, b):
        s.pop("replan_wall_s"), s.pop("first_plan"), s.pop("scenario")
        for d in s["decisions"]:
            d.pop("wall_s", None)
    assert a == b


def test_an_update_holds_every_per_uav_format_of_the_registry():
    from torchiso.uav.closedloop.updates import update_formats
    from torchiso.uav.mission import registry

    assert update_formats() == ["qgc-plan", "wpl"]  # not the fleet's GeoJSON
    registry.register(registry.Format("csv", "{uav}.csv", lambda mission, uav: "", "a test format"))
    try:
        assert update_formats() == ["qgc-plan", "wpl", "csv"]
    finally:
        del registry.FORMATS["csv"]
