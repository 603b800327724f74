"""Generic Rerun recordings (torchiso.monitors.rerun): optimizer rows, curves, properties, read
back, crash-safe, and never imported by ``import torchiso``. The planning scene and planner
recordings are in tests/uav/test_recording.py."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import torchiso
from torchiso.algorithms.sheep.iso import ISO
from torchiso.algorithms.swarm.pso import PSO
from torchiso.problems.benchmarks import sphere

rr = pytest.importorskip("rerun")

from torchiso.monitors.rerun import (  # noqa: E402
    RerunRecorder,
    partial_path,
    read_properties,
    read_rows,
    read_static,
)

ROOT = Path(__file__).resolve().parents[2]
SCALARS = "Scalars:scalars"


def test_import_torchiso_does_not_import_rerun(run_script):
    out = run_script("""
        import sys
        import torchiso, torchiso.monitors.rerun
        print("rerun" in sys.modules, any(m.startswith("rerun") for m in sys.modules))
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


def test_minimize_run_is_recorded(tmp_path, has_footer):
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


def test_attach_is_through_the_recorder(tmp_path):
    opt = ISO(-1.0, 1.0, 6, iters=5, dim=2, seed=1)
    with RerunRecorder(tmp_path / "a.rrd") as rec:
        # the recorder is not a monitor to hand to run.attach: it makes the rows itself
        with pytest.raises(TypeError, match="recorder.attach"):
            opt.attach(rec)
        with pytest.raises(TypeError, match="unexpected options"):
            rec.attach(opt, every=2)  # options are for runs with rows of their own (a planner)
        rec.attach(opt, prefix="mine")
        opt.step(sphere)
        opt.step(sphere)
    gens, rows = read_rows(tmp_path / "a.rrd", "fitness/mine", SCALARS)
    assert gens.tolist() == [1, 2]
    np.testing.assert_array_equal(np.array(rows)[:, 0], opt.history.double().numpy())
    _, params = read_rows(tmp_path / "a.rrd", "params/mine", SCALARS)
    assert read_static(tmp_path / "a.rrd", "params/mine", "SeriesLines:names") == list(opt.dynamic_params())
    assert params[-1] == pytest.approx([float(v) for v in opt.dynamic_params().values()])


def test_rows_registered_for_a_class_serve_its_subclasses(tmp_path):
    from torchiso.monitors.rerun.optimizer import OptimizerRows
    from torchiso.monitors.rerun.rows import register_rows, registered_rows

    class Tagged(ISO):
        pass

    class Child(Tagged):
        pass

    made = []

    def rows(recorder, optimizer, /, **options):
        made.append((type(optimizer).__name__, options))
        return OptimizerRows(recorder, "tagged", None)

    assert registered_rows(Child) is registered_rows(ISO)  # the optimizers' rows
    register_rows(Tagged, rows)
    assert registered_rows(Child) is rows and registered_rows(ISO) is not rows
    path = tmp_path / "tagged.rrd"
    with RerunRecorder(path) as rec:
        rec.attach(Child(-1.0, 1.0, 6, iters=2, dim=2, seed=0), note=1)
        rec.attach(ISO(-1.0, 1.0, 6, iters=2, dim=2, seed=0), prefix="plain")
    assert made == [("Child", {"note": 1})]
    with pytest.raises(TypeError, match="run_type must be a class, got 3"):
        register_rows(3, rows)
    with pytest.raises(TypeError, match="rows must be a row maker"):
        register_rows(Tagged, None)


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
    from torchiso.monitors.rerun import RerunRecorder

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
def test_keyboard_interrupt_leaves_valid_file(tmp_path, mode, run_script, has_footer):
    path = tmp_path / "int.rrd"
    out = run_script(INTERRUPTED, str(path), mode, "7")
    assert out.returncode != 0 and "KeyboardInterrupt" in out.stderr
    assert path.exists() and not partial_path(path).exists()
    assert has_footer(path)
    gens, rows = read_rows(path, "fitness/iso", SCALARS)
    assert gens.tolist() == list(range(1, 8))
    assert all(math.isfinite(r[0]) for r in rows)


def test_sigint_mid_run_leaves_valid_file(tmp_path, has_footer, sigint_default):
    path = tmp_path / "sig.rrd"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(INTERRUPTED), str(path), "wait", "5"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)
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
def test_hard_kill_keeps_partial_with_sync(tmp_path, run_script):
    path = tmp_path / "kill.rrd"
    out = run_script(INTERRUPTED, str(path), "kill", "6")
    assert out.returncode == 9
    assert not path.exists() and partial_path(path).exists()
    gens, _ = read_rows(partial_path(path), "fitness/iso", SCALARS)
    assert gens.tolist() == list(range(1, 7))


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
