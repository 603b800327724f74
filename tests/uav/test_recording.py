"""Planning recordings (torchiso.uav.recording): the scene and plan rows logged from arrays, real
Planner runs recorded through ``RerunRecorder.attach(planner)``, the ``plan --rrd`` command, and
the 0.1 recorder paths kept with a DeprecationWarning."""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

rr = pytest.importorskip("rerun")

from torchiso.core.hooks import Observable  # noqa: E402
from torchiso.monitors.rerun import (  # noqa: E402
    RerunRecorder,
    partial_path,
    read_properties,
    read_rows,
    read_static,
)
from torchiso.uav import Scenario  # noqa: E402
from torchiso.uav.planner import Planner  # noqa: E402
from torchiso.uav.recording import PlanRows, scene  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCALARS = "Scalars:scalars"


def test_import_uav_recording_does_not_import_rerun(run_script):
    out = run_script("""
        import sys
        import torchiso, torchiso.uav, torchiso.uav.recording, torchiso.uav.planner
        print("rerun" in sys.modules, any(m.startswith("rerun") for m in sys.modules))
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


def test_plan_without_recorder_does_not_import_rerun(tmp_path, run_script):
    out = run_script("""
        import sys
        from torchiso.cli import main
        from torchiso.uav import Scenario
        from torchiso.uav.planner import plan

        plan(Scenario.paper_case(1), pop_size=6, iters=3)
        main(["plan", "--case", "1", "--pop", "6", "--iters", "3", "--quiet",
              "--out", sys.argv[1]])
        print(any(m == "rerun" or m.startswith("rerun.") for m in sys.modules))
    """, str(tmp_path / "r.json"))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1] == "False"


def synthetic_terrain(x, y):
    return 20.0 + 300.0 * torch.exp(-((x - 50_000) / 12_000) ** 2 - ((y - 45_000) / 12_000) ** 2)


def test_planning_sequence(tmp_path, has_footer):
    path = tmp_path / "plan.rrd"
    g = torch.Generator().manual_seed(0)
    u, n2, s, gens = 3, 12, 20, 5
    starts = torch.tensor([[1_000.0, 1_000.0, 0.0], [1_000.0, 40_000.0, 0.0], [5_000.0, 90_000.0, 0.0]])
    targets = torch.tensor([[100_000.0, 30_000.0, 70.0], [95_000.0, 60_000.0, 50.0],
                            [90_000.0, 95_000.0, 40.0]])
    peaks = torch.tensor([[50_000.0, 45_000.0, 300.0, 12.0, 12.0], [22_000.0, 20_000.0, 100.0, 8.0, 8.0]])
    logged = []
    with RerunRecorder(path, population_sample=16, vertical_exaggeration=40.0) as rec:
        scene(rec).log_scene(synthetic_terrain, starts=starts, targets=targets, peaks=peaks,
                      uav_names=["A", "B", "C"])
        for gen in range(1, gens + 1):
            t = torch.linspace(0, 1, n2)[None, :, None]
            best = starts[:, None] + t * (targets - starts)[:, None] + 100 * torch.rand(u, n2, 3, generator=g)
            pop = best[:, None] + 500 * torch.rand(u, s, n2, 3, generator=g)
            costs = 10.0 / gen + torch.rand(u, generator=g)
            breakdown = {"fuel": 1.0 / gen, "angle": 0.5, "height": 0.2, "threat": 0.0, "coop": 0.1}
            events = ["new fleet best"] if gen % 2 else []
            assert scene(rec).log_plan_generation(gen, 0.1 * gen, best, pop, costs,
                                                  float(costs.sum()), breakdown,
                                                  {"a": 2.0 - 0.4 * gen}, events)
            logged.append((best, costs))

    assert has_footer(path)
    g_cost, rows = read_rows(path, "cost/uav", SCALARS)
    assert g_cost.tolist() == list(range(1, gens + 1))
    for (_, costs), row in zip(logged, rows, strict=True):
        np.testing.assert_allclose(row[:u], costs.double().numpy(), rtol=0, atol=0)
        assert row[u] == pytest.approx(float(costs.sum()))
    assert read_static(path, "cost/uav", "SeriesLines:names") == ["A", "B", "C", "fleet total"]

    g_terms, terms = read_rows(path, "cost/terms", SCALARS)
    assert g_terms.tolist() == list(range(1, gens + 1)) and len(terms[0]) == 5
    names = read_static(path, "cost/terms", "SeriesLines:names")
    assert names == ["fuel", "angle", "height", "threat", "coop"]

    g_paths, strips = read_rows(path, "world/paths/best", "LineStrips3D:strips")
    assert g_paths.tolist() == list(range(1, gens + 1))
    expected = logged[-1][0].double().numpy() * np.array([1e-3, 1e-3, 40e-3])
    np.testing.assert_allclose(np.array(strips[-1]), expected, rtol=1e-6)
    _, pop_strips = read_rows(path, "world/paths/population", "LineStrips3D:strips")
    assert len(pop_strips[0]) == u * 16

    vertices = np.array(read_static(path, "world/terrain", "Mesh3D:vertex_positions"))
    assert vertices.shape == (120 * 120, 3)
    assert vertices[:, 2].max() == pytest.approx(320.0 * 40e-3, rel=1e-2)
    assert vertices[:, :2].max() == pytest.approx(100.0)
    assert len(read_static(path, "world/terrain", "Mesh3D:vertex_colors")) == 120 * 120
    assert len(read_static(path, "world/peaks", "Points3D:positions")) == 2
    _, events = read_rows(path, "events", "TextLog:text")
    assert len(events) == 3


def test_planning_every_skips_but_keeps_events(tmp_path):
    path = tmp_path / "plan2.rrd"
    best = torch.zeros(2, 4, 3)
    with RerunRecorder(path, every=2) as rec:
        flags = [scene(rec).log_plan_generation(g, g, best, None, torch.ones(2), 2.0,
                                                events=[f"e{g}"], final=g == 5)
                 for g in range(1, 6)]
    assert flags == [True, True, False, True, True]
    gens, _ = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2, 4, 5]
    gens_e, _ = read_rows(path, "events", "TextLog:text")
    assert gens_e.tolist() == [1, 2, 3, 4, 5]
    with RerunRecorder(tmp_path / "bad.rrd") as rec, pytest.raises(ValueError, match="uav_costs"):
        scene(rec).log_plan_generation(1, 0.0, best, None, torch.ones(3), 3.0)


# --- planning recordings of a real Planner run ------------------------------------------------
def rerun_cli() -> str:
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        pytest.skip("rerun CLI not installed")
    return exe


def verify(path: Path) -> None:
    out = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr


def recorded_plan(path: Path, every: int = 1, iters: int = 6):
    planner = Planner(Scenario.paper_case(1), pop_size=8, iters=iters, seed=3)
    with RerunRecorder(path, every=every, population_sample=4) as rec:
        rec.attach(planner)
        planner.run()
    return planner


def test_planner_run_is_recorded(tmp_path, has_footer):
    path = tmp_path / "planner.rrd"
    planner = recorded_plan(path)
    u = planner.scenario.n_uavs
    assert has_footer(path) and not partial_path(path).exists()

    gens, rows = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == list(range(1, 7))
    rows = np.array(rows)
    assert rows.shape == (6, u + 1)
    np.testing.assert_allclose(rows[:, u], planner.history.double().numpy(), rtol=1e-6)
    np.testing.assert_allclose(rows[:, :u], planner.uav_history.double().numpy(), rtol=1e-6)
    names = read_static(path, "cost/uav", "SeriesLines:names")
    assert names == [f"UAV {i + 1}" for i in range(u)] + ["fleet total"]

    g_paths, strips = read_rows(path, "world/paths/best", "LineStrips3D:strips")
    assert g_paths.tolist() == list(range(1, 7))
    assert all(len(s) == u for s in strips)
    rec = RerunRecorder(tmp_path / "scale.rrd", blueprint=False)
    expected = rec.to_display(planner.best_paths())
    rec.close()
    np.testing.assert_allclose(np.array(strips[-1]), expected, rtol=1e-6)
    _, pop = read_rows(path, "world/paths/population", "LineStrips3D:strips")
    assert len(pop) == 6 and all(len(s) == u * 4 for s in pop)
    # styles are static, sent once; the rows carry only the strips
    assert len(read_static(path, "world/paths/best", "LineStrips3D:colors")) == u
    assert read_static(path, "world/paths/best", "LineStrips3D:labels") == names[:u]
    assert len(read_static(path, "world/paths/population", "LineStrips3D:colors")) == u * 4
    t_ns, _ = read_rows(path, "cost/uav", SCALARS, timeline="elapsed")
    assert len(t_ns) == 6 and np.all(np.diff(t_ns) >= 0)

    g_terms, terms = read_rows(path, "cost/terms", SCALARS)
    assert g_terms.tolist() == list(range(1, 7))
    np.testing.assert_allclose(np.array(terms).sum(axis=1), rows[:, u], rtol=1e-5)

    assert len(read_static(path, "world/terrain", "Mesh3D:vertex_positions")) == 120 * 120
    assert len(read_static(path, "world/starts", "Points3D:positions")) == u
    assert len(read_static(path, "world/targets", "Points3D:positions")) == u
    assert len(read_static(path, "world/peaks", "Points3D:positions")) == len(planner.scenario.terrain.peaks)

    props = read_properties(path)
    assert props["plan"]["algorithm"] == "iso"
    assert props["plan"]["seed"] == 3
    assert props["plan"]["uavs"] == u and props["plan"]["iters"] == 6
    assert "levy_scale" in props["plan.params"]
    _, events = read_rows(path, "events", "TextLog:text")
    assert any("new fleet best" in e[0] for e in events)
    verify(path)


def test_planner_recording_every(tmp_path):
    path = tmp_path / "every.rrd"
    planner = recorded_plan(path, every=3)
    gens, rows = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 3, 6]
    np.testing.assert_allclose(np.array(rows)[:, -1], planner.history.double().numpy()[gens - 1],
                               rtol=1e-6)
    for entity, component in (("world/paths/best", "LineStrips3D:strips"),
                              ("world/paths/population", "LineStrips3D:strips"),
                              ("cost/terms", SCALARS)):
        assert read_rows(path, entity, component)[0].tolist() == [1, 3, 6]
    recorded_plan(tmp_path / "e7.rrd", every=3, iters=7)
    gens7, _ = read_rows(tmp_path / "e7.rrd", "cost/uav", SCALARS)
    assert gens7.tolist() == [1, 3, 6, 7]  # the last generation is always logged


def test_planner_recording_of_one_run_of_a_batch(tmp_path):
    path = tmp_path / "batch.rrd"
    planner = Planner(Scenario.paper_case(1), pop_size=6, iters=4, runs=2, seed=5)
    with RerunRecorder(path, population_sample=2) as rec:
        rec.attach(planner, run=1)
        planner.run()
    _, rows = read_rows(path, "cost/uav", SCALARS)
    np.testing.assert_allclose(np.array(rows)[:, -1], planner.history[:, 1].double().numpy(),
                               rtol=1e-6)
    _, strips = read_rows(path, "world/paths/best", "LineStrips3D:strips")
    expected = planner.best_paths()[1].double().numpy() * np.array([1e-3, 1e-3, 50e-3])
    np.testing.assert_allclose(np.array(strips[-1]), expected, rtol=1e-6)


class NamedRowsPlanner(Planner):
    """A planner that offers rows under the attribute name the recorder once looked up."""

    def rerun_rows(self, recorder, **options):
        raise AssertionError("the recorder asked the planner for its rows by name")


def test_planner_rows_are_chosen_by_class_not_by_name(tmp_path):
    assert not hasattr(Planner, "rerun_rows")
    planner = NamedRowsPlanner(Scenario.paper_case(1), pop_size=6, iters=2, seed=2)
    path = tmp_path / "named.rrd"
    with RerunRecorder(path, population_sample=0) as rec:
        rec.attach(planner)  # a Planner: the rows registered for the class, not rerun_rows
        planner.run()
    gens, rows = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2]
    np.testing.assert_allclose(np.array(rows)[:, -1], planner.history.double().numpy(), rtol=1e-6)

    class Run(Observable):  # a run with a rerun_rows attribute, no rows registered
        rerun_rows = NamedRowsPlanner.rerun_rows

    with RerunRecorder(tmp_path / "none.rrd") as rec:
        with pytest.raises(TypeError, match=r"no rows are registered for a Run: name them, "
                                            r"recorder.attach\(run, rows=...\)"):
            rec.attach(Run())


def test_named_rows_are_made_with_the_options(tmp_path):
    planner = Planner(Scenario.paper_case(1), pop_size=6, iters=3, runs=2, seed=5)
    made = []

    def rows(recorder, run_, /, **options):
        made.append((recorder, run_, options))
        return PlanRows(recorder, run_, **options)

    path = tmp_path / "named.rrd"
    with RerunRecorder(path, population_sample=0) as rec:
        handle = rec.attach(planner, rows=rows, run=1)
        planner.step()
        handle.remove()  # detached: the rest of the run is not recorded
        planner.run()
    assert made == [(rec, planner, {"run": 1})]
    gens, rows_ = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1]
    assert rows_[0][-1] == pytest.approx(planner.history[0, 1].item(), rel=1e-6)


def test_plan_rows_refuse_a_run_the_planner_does_not_have(tmp_path):
    single = Planner(Scenario.paper_case(1), pop_size=6, iters=2, seed=2)
    batch = Planner(Scenario.paper_case(1), pop_size=6, iters=2, runs=2, seed=2)
    with RerunRecorder(tmp_path / "r.rrd") as rec:
        with pytest.raises(ValueError, match=r"run must be an index of the planner's 2 run\(s\), "
                                             r"0 to 1, got 2"):
            rec.attach(batch, run=2)
        with pytest.raises(ValueError, match=r"planner's 1 run\(s\), 0 to 0, got 1"):
            rec.attach(single, rows=PlanRows, run=1)
        with pytest.raises(ValueError, match="made for another planner"):
            batch.attach(PlanRows(rec, single))


class EvenGenerations(RerunRecorder):
    """A recorder whose rule logs the even generations and the last one only."""

    def should_log(self, generation: int, last: bool) -> bool:
        return last or generation % 2 == 0


def test_planner_rows_follow_the_recorders_every_rule(tmp_path):
    path = tmp_path / "even.rrd"
    planner = Planner(Scenario.paper_case(1), pop_size=6, iters=5, seed=4)
    with EvenGenerations(path, population_sample=2) as rec:
        rec.attach(planner)
        planner.run()
    for entity, component in (("cost/uav", SCALARS), ("cost/terms", SCALARS),
                              ("world/paths/best", "LineStrips3D:strips"),
                              ("world/paths/population", "LineStrips3D:strips")):
        assert read_rows(path, entity, component)[0].tolist() == [2, 4, 5], entity
    _, rows = read_rows(path, "cost/uav", SCALARS)
    np.testing.assert_allclose(np.array(rows)[:, -1], planner.history.double().numpy()[[1, 3, 4]],
                               rtol=1e-6)
    # events are of every generation: the first is always a new fleet best
    gens, events = read_rows(path, "events", "TextLog:text")
    assert gens[0] == 1 and events[0][0].startswith("generation 1: new fleet best")


PLAN_KILLED = """
    import os, sys
    from torchiso.monitors.rerun import RerunRecorder
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    planner = Planner(Scenario.paper_case(1), pop_size=6, iters=50)
    rec = RerunRecorder(sys.argv[1], sync=True)
    rec.attach(planner)
    planner.register_generation_hook(lambda p: os._exit(9) if p.generation == 4 else None)
    planner.run()
"""


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_planner_hard_kill_keeps_partial_with_sync(tmp_path, run_script):
    path = tmp_path / "kill.rrd"
    out = run_script(PLAN_KILLED, str(path))
    assert out.returncode == 9, out.stderr
    assert not path.exists()
    gens, _ = read_rows(partial_path(path), "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2, 3, 4]


def test_cli_plan_rrd_verifies(tmp_path, capsys):
    from torchiso.cli import main

    path = tmp_path / "cli.rrd"
    code = main(["plan", "--case", "1", "--pop", "6", "--iters", "4", "--rrd", str(path), "--quiet"])
    assert code in (0, 1)  # 1: a 4-generation plan may still violate a constraint
    assert str(path) in capsys.readouterr().out
    verify(path)
    gens, rows = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2, 3, 4]
    props = read_properties(path)
    assert props["user"]["case"] == 1 and props["user"]["iters"] == 4


def test_cli_plan_sigint_keeps_recording_and_result(tmp_path, sigint_default):
    rrd, out = tmp_path / "R.rrd", tmp_path / "J.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "torchiso", "plan", "--case", "3", "--iters", "100000", "--rrd",
         str(rrd), "--out", str(out), "--quiet"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)
    try:
        deadline = time.monotonic() + 60  # wait until a few generations are in the file
        while time.monotonic() < deadline and (
                not partial_path(rrd).exists() or partial_path(rrd).stat().st_size < 100_000):
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "INTERRUPTED" in stdout
    verify(rrd)
    assert not partial_path(rrd).exists()
    record = json.loads(out.read_text())
    assert record["interrupted"] is True and "error" not in record
    gens, rows = read_rows(rrd, "cost/uav", SCALARS)
    assert len(gens) > 0 and gens.tolist() == list(range(1, len(gens) + 1))
    assert record["generations"] == len(gens) == len(record["history"]["best_total"])
    np.testing.assert_allclose(np.array(rows)[:, -1], record["history"]["best_total"], rtol=1e-6)
    for entity, component in (("world/paths/best", "LineStrips3D:strips"), ("cost/terms", SCALARS)):
        assert len(read_rows(rrd, entity, component)[0]) == len(gens)


def test_cli_plan_failure_mid_run_keeps_recording_and_result(tmp_path, capsys, monkeypatch):
    from torchiso.cli import main
    from torchiso.workflows.coevolution import CoEvolution

    step = CoEvolution.step  # the generation the planner's run is made of

    def failing_step(self):
        if self.generation == 3:
            raise RuntimeError("device lost\nsecond line")
        return step(self)

    monkeypatch.setattr(CoEvolution, "step", failing_step)
    rrd, out = tmp_path / "fail.rrd", tmp_path / "fail.json"
    code = main(["plan", "--case", "1", "--pop", "6", "--iters", "10", "--rrd", str(rrd), "--out",
                 str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 1
    err = captured.err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert err == "error: the run failed at generation 3: RuntimeError: device lost"
    record = json.loads(out.read_text())
    assert record["interrupted"] is True
    assert record["error"] == "RuntimeError: device lost"
    assert record["generations"] == 3 and len(record["history"]["best_total"]) == 3
    verify(rrd)
    gens, rows = read_rows(rrd, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2, 3]
    np.testing.assert_allclose(np.array(rows)[:, -1], record["history"]["best_total"], rtol=1e-6)


COMPAT = """
    import sys, warnings
    warnings.simplefilter("error", DeprecationWarning)
    import torchiso
    try:
        import torchiso.recording
    except DeprecationWarning as w:
        print("warned:", w)
    warnings.simplefilter("ignore", DeprecationWarning)
    import torchiso.recording
    import torchiso.monitors.rerun
    import torchiso.uav.recording
    old, new, rec = torchiso.recording, torchiso.uav.recording, torchiso.monitors.rerun
    print(old.scene is new.scene, old.PlanRows is new.PlanRows, old.read_rows is rec.read_rows,
          old.to_numpy is rec.to_numpy, old.PlanRecorder is old.RerunRecorder,
          issubclass(old.RerunRecorder, rec.RerunRecorder), old.RerunRecorder is not rec.RerunRecorder)
"""


def test_the_0_2_planning_recorder_warns_and_is_the_0_1_one():
    import torchiso.uav.recording as new

    with pytest.warns(DeprecationWarning, match=r"^torchiso.uav.recording.RerunRecorder moved to "
                                                r"torchiso.monitors.rerun"):
        old = new.RerunRecorder
    with pytest.warns(DeprecationWarning, match="torchiso.uav.recording.PlanRecorder moved"):
        assert new.PlanRecorder is old
    assert issubclass(old, RerunRecorder) and old is not RerunRecorder
    assert callable(old.log_scene) and callable(old.attach_planner)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from torchiso.uav.recording import RerunRecorder as imported
    assert imported is old
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        new.nothing  # noqa: B018


def test_old_recording_path_warns_and_still_records(tmp_path, run_script):
    # a fresh interpreter: the warning is given when the old module is first imported
    out = run_script(COMPAT)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("warned: torchiso.recording moved to torchiso.uav.recording")
    assert lines[-1].split() == ["True"] * 7
    # and in this process, with the old name removed from sys.modules
    saved = sys.modules.pop("torchiso.recording", None)
    try:
        with pytest.warns(DeprecationWarning, match="torchiso.uav.recording"):
            old = importlib.import_module("torchiso.recording")
        planner = Planner(Scenario.paper_case(1), pop_size=6, iters=3, runs=2, seed=1)
        path = tmp_path / "compat.rrd"
        with old.RerunRecorder(path, population_sample=2) as rec:
            assert isinstance(rec, RerunRecorder)
            rec.attach_planner(planner, run=1)  # the 0.1 method
            planner.run()
        with old.RerunRecorder(tmp_path / "compat_scene.rrd") as rec:
            rec.log_scene(synthetic_terrain, starts=np.zeros((1, 3)), targets=np.ones((1, 3)))
            assert rec.log_plan_generation(1, 0.0, torch.zeros(1, 4, 3), None, torch.ones(1), 1.0)
    finally:
        sys.modules.pop("torchiso.recording", None)
        if saved is not None:
            sys.modules["torchiso.recording"] = saved
    gens, rows = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2, 3]
    np.testing.assert_allclose(np.array(rows)[:, -1], planner.history[:, 1].double().numpy(),
                               rtol=1e-6)
    assert len(read_static(tmp_path / "compat_scene.rrd", "world/starts", "Points3D:positions")) == 1
    assert read_rows(tmp_path / "compat_scene.rrd", "cost/uav", SCALARS)[0].tolist() == [1]

