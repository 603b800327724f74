"""Rerun recordings: written, read back, crash-safe, and never imported by ``import torchiso``."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import torchiso
from torchiso.problems.benchmarks import sphere
from torchiso.algorithms.sheep.iso import ISO
from torchiso.algorithms.swarm.pso import PSO

rr = pytest.importorskip("rerun")

from torchiso.uav.recording import (  # noqa: E402
    RerunRecorder,
    partial_path,
    read_properties,
    read_rows,
    read_static,
)

ROOT = Path(__file__).resolve().parents[1]
SCALARS = "Scalars:scalars"


def run_script(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], env=env,
                          capture_output=True, text=True, timeout=120)


def has_footer(path: Path) -> bool:
    try:
        rr.chunk.RrdReader(str(path)).store()
    except Exception:
        return False
    return True


def test_import_torchiso_does_not_import_rerun():
    out = run_script("""
        import sys
        import torchiso, torchiso.recording
        print("rerun" in sys.modules, any(m.startswith("rerun") for m in sys.modules))
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


def test_plan_without_recorder_does_not_import_rerun(tmp_path):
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


def test_minimize_run_is_recorded(tmp_path):
    path = tmp_path / "sphere.rrd"
    with RerunRecorder(path, recording_name="sphere", properties={"study": "test"}) as rec:
        res = torchiso.minimize(sphere, -100.0, 100.0, "iso", 20, 20, dim=5, batch_shape=(3,),
                                seed=4, callback=rec.hook())
    assert path.exists() and not partial_path(path).exists()
    assert has_footer(path)

    gens, rows = read_rows(path, "fitness/iso", SCALARS)
    assert gens.tolist() == list(range(1, 21))
    np.testing.assert_array_equal(np.array(rows), res.history.double().numpy())
    assert read_static(path, "fitness/iso", "SeriesLines:names") == ["best[0]", "best[1]", "best[2]"]

    gens_a, a = read_rows(path, "params/iso", SCALARS)
    assert gens_a.tolist() == list(range(1, 21))
    a = np.array(a)[:, 0]
    # the value the next generation's lead move uses: 2 after generation 1, then decreasing
    assert a[0] == 2.0 and np.all(np.diff(a) < 0)

    t_ns, _ = read_rows(path, "fitness/iso", SCALARS, timeline="elapsed")
    assert np.all(np.diff(t_ns) >= 0) and t_ns[-1] < 60e9

    _, events = read_rows(path, "events", "TextLog:text")
    assert any("new best" in e[0] for e in events)

    props = read_properties(path)
    assert props["iso.run"]["algorithm"] == "iso"
    assert props["iso.run"]["seed"] == 4
    assert props["iso.params"]["levy_scale"] == 0.01
    assert props["iso.params"]["interaction"] == "snapshot"
    assert props["torchiso"]["version"] == torchiso.__version__
    assert props["user"]["study"] == "test"
    assert rr.chunk.RrdReader(str(path)).blueprints()


def test_every_and_attach_on_pso(tmp_path):
    path = tmp_path / "pso.rrd"
    opt = PSO(-5.0, 5.0, 10, iters=20, dim=3, seed=0)
    with RerunRecorder(path, every=3) as rec:
        handle = rec.attach(opt, params_fn=lambda o: {"evals": o.evaluations})
        while opt.generation < 20:
            opt.step(sphere)
        handle.remove()
    gens, rows = read_rows(path, "fitness/pso", SCALARS)
    assert gens.tolist() == [1, 3, 6, 9, 12, 15, 18, 20]
    hist = opt.history.double().numpy()
    np.testing.assert_array_equal(np.array(rows)[:, 0], hist[gens - 1])
    assert read_static(path, "params/pso", "SeriesLines:names") == ["w", "evals"]
    _, params = read_rows(path, "params/pso", SCALARS)
    assert params[-1][1] == opt.evaluations


def test_close_is_idempotent_and_final(tmp_path):
    path = tmp_path / "c.rrd"
    rec = RerunRecorder(path)
    opt = ISO(-1.0, 1.0, 6, iters=5, dim=2)
    rec.attach(opt)
    opt.step(sphere)
    rec.close()
    rec.close()
    assert rec.closed and path.exists()
    opt.step(sphere)  # the hook is inert once the recorder is closed
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_curves("x", {"a": [1.0, 2.0]})
    gens, _ = read_rows(path, "fitness/iso", SCALARS)
    assert gens.tolist() == [1]


def test_unwritable_paths(tmp_path):
    missing = tmp_path / "no" / "such" / "run.rrd"
    with pytest.raises(OSError, match="does not exist") as e:
        RerunRecorder(missing)
    assert str(missing) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ValueError, match="is a directory") as e:
        RerunRecorder(tmp_path)
    assert str(tmp_path) in str(e.value)
    afile = tmp_path / "file"
    afile.write_text("")
    with pytest.raises(ValueError, match="not a directory"):
        RerunRecorder(afile / "run.rrd")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(OSError, match="cannot record to"):
            RerunRecorder(ro / "run.rrd")
    with pytest.raises(ValueError, match="every"):
        RerunRecorder(tmp_path / "x.rrd", every=0)


INTERRUPTED = """
    import os, sys, time
    import torchiso
    from torchiso.problems.benchmarks import sphere
    from torchiso.uav.recording import RerunRecorder

    path, mode, k = sys.argv[1], sys.argv[2], int(sys.argv[3])

    def stop(opt):
        if opt.generation == k:
            if mode == "wait":
                print("ready", flush=True)
                time.sleep(60)
            if mode == "kill":
                os._exit(9)
            raise KeyboardInterrupt

    def run(rec):
        opt = torchiso.ISO(-10.0, 10.0, 8, iters=10_000, dim=4)
        rec.attach(opt)
        opt.register_generation_hook(stop)
        while True:
            opt.step(sphere)

    if mode in ("no_context", "kill"):
        run(RerunRecorder(path, sync=True))
    else:
        with RerunRecorder(path) as rec:
            run(rec)
"""


@pytest.mark.parametrize("mode", ["context", "no_context"])
def test_keyboard_interrupt_leaves_valid_file(tmp_path, mode):
    path = tmp_path / "int.rrd"
    out = run_script(INTERRUPTED, str(path), mode, "7")
    assert out.returncode != 0 and "KeyboardInterrupt" in out.stderr
    assert path.exists() and not partial_path(path).exists()
    assert has_footer(path)
    gens, rows = read_rows(path, "fitness/iso", SCALARS)
    assert gens.tolist() == list(range(1, 8))
    assert all(math.isfinite(r[0]) for r in rows)


def test_sigint_mid_run_leaves_valid_file(tmp_path):
    path = tmp_path / "sig.rrd"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(INTERRUPTED), str(path), "wait", "5"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    assert has_footer(path)
    gens, _ = read_rows(path, "fitness/iso", SCALARS)
    assert gens.tolist() == [1, 2, 3, 4, 5]


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_hard_kill_keeps_partial_with_sync(tmp_path):
    path = tmp_path / "kill.rrd"
    out = run_script(INTERRUPTED, str(path), "kill", "6")
    assert out.returncode == 9
    assert not path.exists() and partial_path(path).exists()
    gens, _ = read_rows(partial_path(path), "fitness/iso", SCALARS)
    assert gens.tolist() == list(range(1, 7))


def synthetic_terrain(x, y):
    return 20.0 + 300.0 * torch.exp(-((x - 50_000) / 12_000) ** 2 - ((y - 45_000) / 12_000) ** 2)


def test_planning_sequence(tmp_path):
    path = tmp_path / "plan.rrd"
    g = torch.Generator().manual_seed(0)
    u, n2, s, gens = 3, 12, 20, 5
    starts = torch.tensor([[1_000.0, 1_000.0, 0.0], [1_000.0, 40_000.0, 0.0], [5_000.0, 90_000.0, 0.0]])
    targets = torch.tensor([[100_000.0, 30_000.0, 70.0], [95_000.0, 60_000.0, 50.0],
                            [90_000.0, 95_000.0, 40.0]])
    peaks = torch.tensor([[50_000.0, 45_000.0, 300.0, 12.0, 12.0], [22_000.0, 20_000.0, 100.0, 8.0, 8.0]])
    logged = []
    with RerunRecorder(path, population_sample=16, vertical_exaggeration=40.0) as rec:
        rec.log_scene(synthetic_terrain, starts=starts, targets=targets, peaks=peaks,
                      uav_names=["A", "B", "C"])
        for gen in range(1, gens + 1):
            t = torch.linspace(0, 1, n2)[None, :, None]
            best = starts[:, None] + t * (targets - starts)[:, None] + 100 * torch.rand(u, n2, 3, generator=g)
            pop = best[:, None] + 500 * torch.rand(u, s, n2, 3, generator=g)
            costs = 10.0 / gen + torch.rand(u, generator=g)
            breakdown = {"fuel": 1.0 / gen, "angle": 0.5, "height": 0.2, "threat": 0.0, "coop": 0.1}
            events = ["new fleet best"] if gen % 2 else []
            assert rec.log_plan_generation(gen, 0.1 * gen, best, pop, costs, float(costs.sum()),
                                           breakdown, {"a": 2.0 - 0.4 * gen}, events)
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
        flags = [rec.log_plan_generation(g, g, best, None, torch.ones(2), 2.0, events=[f"e{g}"],
                                         final=g == 5) for g in range(1, 6)]
    assert flags == [True, True, False, True, True]
    gens, _ = read_rows(path, "cost/uav", SCALARS)
    assert gens.tolist() == [1, 2, 4, 5]
    gens_e, _ = read_rows(path, "events", "TextLog:text")
    assert gens_e.tolist() == [1, 2, 3, 4, 5]
    with RerunRecorder(tmp_path / "bad.rrd") as rec, pytest.raises(ValueError, match="uav_costs"):
        rec.log_plan_generation(1, 0.0, best, None, torch.ones(3), 3.0)


def test_log_curves(tmp_path):
    path = tmp_path / "curves.rrd"
    runs = np.abs(np.random.default_rng(0).normal(size=(4, 30))).cumsum(axis=1)[:, ::-1].copy()
    with RerunRecorder(path) as rec:
        rec.log_curves("f1 sphere", {"ISO": runs, "GWO": runs * 2}, runs=True)
        rec.log_curves("f3", {"ISO": runs[0]}, log10=True)
    gens, mean = read_rows(path, "curves/f1 sphere/ISO", SCALARS)
    assert gens.tolist() == list(range(1, 31))
    np.testing.assert_allclose(np.array(mean)[:, 0], runs.mean(axis=0))
    _, each = read_rows(path, "curves/f1 sphere/GWO/runs", SCALARS)
    np.testing.assert_allclose(np.array(each), (runs * 2).T)
    _, logged = read_rows(path, "curves/f3/ISO", SCALARS)
    np.testing.assert_allclose(np.array(logged)[:, 0], np.log10(runs[0]))


def test_rerun_cli_verifies_recording(tmp_path):
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        pytest.skip("rerun CLI not installed")
    path = tmp_path / "v.rrd"
    with RerunRecorder(path) as rec:
        torchiso.minimize(sphere, -1.0, 1.0, "gwo", 6, 4, dim=2, callback=rec.hook())
    out = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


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
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    planner = Planner(Scenario.paper_case(1), pop_size=8, iters=iters, seed=3)
    with RerunRecorder(path, every=every, population_sample=4) as rec:
        rec.attach_planner(planner)
        planner.run()
    return planner


def test_planner_run_is_recorded(tmp_path):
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
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    path = tmp_path / "batch.rrd"
    planner = Planner(Scenario.paper_case(1), pop_size=6, iters=4, runs=2, seed=5)
    with RerunRecorder(path, population_sample=2) as rec:
        rec.attach_planner(planner, run=1)
        planner.run()
    _, rows = read_rows(path, "cost/uav", SCALARS)
    np.testing.assert_allclose(np.array(rows)[:, -1], planner.history[:, 1].double().numpy(),
                               rtol=1e-6)
    _, strips = read_rows(path, "world/paths/best", "LineStrips3D:strips")
    expected = planner.best_paths()[1].double().numpy() * np.array([1e-3, 1e-3, 50e-3])
    np.testing.assert_allclose(np.array(strips[-1]), expected, rtol=1e-6)


PLAN_KILLED = """
    import os, sys
    from torchiso.uav.recording import RerunRecorder
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    planner = Planner(Scenario.paper_case(1), pop_size=6, iters=50)
    rec = RerunRecorder(sys.argv[1], sync=True)
    rec.attach_planner(planner)
    planner.register_generation_hook(lambda p: os._exit(9) if p.generation == 4 else None)
    planner.run()
"""


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_planner_hard_kill_keeps_partial_with_sync(tmp_path):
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


def test_cli_plan_sigint_keeps_recording_and_result(tmp_path):
    import json

    rrd, out = tmp_path / "R.rrd", tmp_path / "J.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "torchiso", "plan", "--case", "3", "--iters", "100000", "--rrd",
         str(rrd), "--out", str(out), "--quiet"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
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
    import json

    from torchiso.cli import main
    from torchiso.uav.planner import Planner

    step = Planner.step

    def failing_step(self):
        if self.generation == 3:
            raise RuntimeError("device lost\nsecond line")
        return step(self)

    monkeypatch.setattr(Planner, "step", failing_step)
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
