"""Long runs: SIGINT/SIGTERM stop at the end of a generation, checkpoints, --resume bit for bit."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch

from torchiso.cli import main, signals
from torchiso.core.hooks import Observable
from torchiso.uav import Scenario

PLAN = ["plan", "--case", "1", "--pop", "12", "--quiet"]


def record(path: Path) -> dict:
    data = json.loads(path.read_text())
    data.pop("seconds")  # wall time: the one thing a resumed run cannot repeat
    return data


def rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    if not exe.exists():
        pytest.skip("rerun CLI not installed")
    return str(exe)


def verify(path: Path) -> None:
    out = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr


def stop_at(monkeypatch, generation: int, signum: int = signal.SIGTERM, nth: int = 1) -> None:
    """Deliver ``signum`` to the running command's handler as a signal would, right after the
    ``nth`` time a run completes ``generation`` (its hooks, the recorder and the checkpoint, run)."""
    handlers = []
    stopping = signals.stopping

    @contextlib.contextmanager
    def watched(*args, **kwargs):
        with stopping(*args, **kwargs) as stop:
            handlers.append(stop)
            yield stop

    run_hooks = Observable._run_generation_hooks
    seen, depth = [], [0]

    def at(self):
        depth[0] += 1
        try:
            run_hooks(self)
        finally:
            depth[0] -= 1
        if depth[0] == 0 and self.generation == generation:  # the outermost run's hooks
            seen.append(self)
            if len(seen) == nth:
                handlers[-1].handle(signum, None)

    monkeypatch.setattr(signals, "stopping", watched)
    for module in ("plan", "compare", "bench"):
        monkeypatch.setattr(f"torchiso.cli.{module}.stopping", watched)
    monkeypatch.setattr(Observable, "_run_generation_hooks", at)


def test_stopped_and_resumed_plan_is_bit_for_bit_the_uninterrupted_one(tmp_path, monkeypatch, capsys):
    full, part, resumed, ck = (tmp_path / n for n in ("full.json", "part.json", "res.json", "ck.pt"))
    assert main([*PLAN, "--iters", "20", "--out", str(full)]) == 0
    with monkeypatch.context() as m:
        stop_at(m, 10)
        assert main([*PLAN, "--iters", "20", "--out", str(part), "--checkpoint", str(ck)]) == 143
    assert "stopped by SIGTERM at generation 10" in capsys.readouterr().err
    stopped = json.loads(part.read_text())
    assert stopped["interrupted"] is True and stopped["generations"] == 10
    data = torch.load(ck, weights_only=True)  # plain tensors and Python values
    assert data["kind"] == "plan" and data["settings"]["iters"] == 20
    assert data["state"]["planner"]["optimizer"]["generation"] == 10
    assert data["state"]["scenario"] == Scenario.paper_case(1).to_dict()
    assert main(["plan", "--resume", str(ck), "--quiet", "--out", str(resumed)]) == 0
    assert record(resumed) == record(full)


def test_sigint_still_exits_130(tmp_path, monkeypatch):
    stop_at(monkeypatch, 3, signal.SIGINT)
    out = tmp_path / "r.json"
    assert main([*PLAN, "--iters", "20", "--out", str(out)]) == 130
    assert json.loads(out.read_text())["generations"] == 3


def test_periodic_checkpoint_holds_the_generation_it_was_written_at(tmp_path, monkeypatch):
    ck = tmp_path / "ck.pt"
    seen = []
    from torchiso.workflows import checkpoint

    save = checkpoint.save_checkpoint
    monkeypatch.setattr("torchiso.cli.plan.save_checkpoint",
                        lambda p, k, s, st: seen.append(st["planner"]["optimizer"]["generation"])
                        or save(p, k, s, st))
    assert main([*PLAN, "--iters", "7", "--checkpoint", str(ck), "--checkpoint-every", "3"]) in (0, 1)
    assert seen == [3, 6, 7]  # every 3 generations, and when the run ends


def child_env() -> dict:
    # the same intra-op threads as this process, so that both compute the same floats
    return {**os.environ, "OMP_NUM_THREADS": str(torch.get_num_threads()),
            "PYTHONPATH": str(Path(__file__).resolve().parents[2])}


def start(argv, cwd) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "torchiso", *argv], cwd=cwd, env=child_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, f"the run ended before {path.name} appeared: {proc.stderr.read()}"
        assert time.monotonic() < end
        time.sleep(0.01)


LONG = [*PLAN, "--iters", "200", "--checkpoint", "ck.pt", "--checkpoint-every", "2"]


@pytest.fixture(scope="module")
def long_run(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("full") / "full.json"
    assert main([*PLAN, "--iters", "200", "--quiet", "--out", str(out)]) == 0
    return record(out)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_a_killed_run_resumes_from_its_checkpoint(tmp_path, signum, long_run, capsys):
    proc = start([*LONG, "--out", "part.json", "--rrd", "run.rrd"], tmp_path)
    wait_for(tmp_path / "ck.pt", proc)
    proc.send_signal(signum)
    rc = proc.wait(timeout=60)
    if signum == signal.SIGTERM:
        assert rc == 143, proc.stderr.read()
        assert json.loads((tmp_path / "part.json").read_text())["interrupted"] is True
        verify(tmp_path / "run.rrd")
        assert not (tmp_path / "run.rrd.partial").exists()
    else:
        assert rc == -signal.SIGKILL
        assert not (tmp_path / "part.json").exists()
        assert (tmp_path / "run.rrd.partial").exists()
    assert [p.name for p in tmp_path.glob(".*.tmp")] == []  # no half-written file
    capsys.readouterr()
    # the first part of the recording is never overwritten: a resumed run records to a new file
    assert main(["plan", "--resume", str(tmp_path / "ck.pt"), "--rrd", str(tmp_path / "run.rrd")]) == 2
    assert "a resumed run records to a new file" in capsys.readouterr().err
    again = ["plan", "--resume", str(tmp_path / "ck.pt"), "--quiet", "--out", str(tmp_path / "res.json"),
             "--rrd", str(tmp_path / "run2.rrd")]
    assert main(again) == 0
    assert record(tmp_path / "res.json") == long_run
    verify(tmp_path / "run2.rrd")


@pytest.fixture
def checkpoint(tmp_path) -> Path:
    ck = tmp_path / "ck.pt"
    assert main([*PLAN, "--iters", "3", "--checkpoint", str(ck)]) in (0, 1)
    return ck


def one_line_error(argv, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_bad_checkpoints_are_one_line_errors_before_any_work(checkpoint, tmp_path, capsys):
    capsys.readouterr()
    missing = tmp_path / "nope.pt"
    assert "does not exist" in one_line_error(["plan", "--resume", str(missing)], capsys)
    truncated = tmp_path / "cut.pt"
    truncated.write_bytes(checkpoint.read_bytes()[:2000])
    assert "truncated or corrupt" in one_line_error(["plan", "--resume", str(truncated)], capsys)
    other = tmp_path / "r.json"
    other.write_text("{}")
    assert "cut.pt" in one_line_error(["plan", "--resume", str(truncated)], capsys)
    assert "not a torchiso checkpoint" in one_line_error(["plan", "--resume", str(other)], capsys)
    assert "not 'compare'" in one_line_error(["compare", "--resume", str(checkpoint)], capsys)
    # a checkpoint whose planner state is for another scenario than the one it names
    data = torch.load(checkpoint, weights_only=True)
    data["state"]["scenario"] = Scenario.paper_case(2).to_dict()
    foreign = tmp_path / "foreign.pt"
    torch.save(data, foreign)
    assert "another scenario" in one_line_error(["plan", "--resume", str(foreign)], capsys)
    data = torch.load(checkpoint, weights_only=True)
    data["version"] = 99
    torch.save(data, foreign)
    assert "format version 99" in one_line_error(["plan", "--resume", str(foreign)], capsys)


@pytest.mark.parametrize(("flags", "needle"), [
    (["--pop", "13"], "--pop 13 contradicts"),
    (["--case", "2"], "--case 2 contradicts"),
    (["--algorithm", "pso"], "--algorithm 'pso' contradicts"),
    (["--dtype", "float64"], "--dtype"),
    (["--seed", "0"], None),  # the checkpoint's own value: no conflict
])
def test_resume_takes_its_settings_from_the_checkpoint(checkpoint, flags, needle, capsys):
    argv = ["plan", "--resume", str(checkpoint), "--quiet", *flags]
    if needle is None:
        assert main(argv) in (0, 1)
    else:
        assert needle in one_line_error(argv, capsys)


def test_an_existing_checkpoint_of_another_run_is_not_overwritten(checkpoint, capsys):
    before = checkpoint.read_bytes()
    err = one_line_error([*PLAN, "--iters", "3", "--checkpoint", str(checkpoint)], capsys)
    assert "--checkpoint" in err and "exists" in err
    assert checkpoint.read_bytes() == before


# --- the studies ------------------------------------------------------------------------------
def without_seconds(study):
    if isinstance(study, list):
        return [{k: v for k, v in r.items() if k != "seconds"} for r in study]
    for r in study["algorithms"].values():
        r.pop("seconds")
    return study


COMPARE = ["compare", "--case", "1", "--algorithms", "iso,gwo,pso", "--runs", "2", "--iters", "6",
           "--pop", "8", "--quiet"]


def test_a_stopped_comparison_resumes_inside_the_running_algorithm(tmp_path, monkeypatch, capsys):
    full, part, res, ck = (tmp_path / n for n in ("full.json", "part.json", "res.json", "ck.pt"))
    assert main([*COMPARE, "--out", str(full)]) == 0
    with monkeypatch.context() as m:
        stop_at(m, 3, nth=2)  # generation 3 of GWO, the second algorithm
        assert main([*COMPARE, "--out", str(part), "--checkpoint", str(ck)]) == 143
    stopped = json.loads(part.read_text())
    assert stopped["interrupted"] is True and list(stopped["algorithms"]) == ["iso", "gwo"]
    assert stopped["algorithms"]["gwo"]["interrupted"] is True
    state = torch.load(ck, weights_only=True)["state"]
    assert list(state["done"]) == ["iso"] and state["running"]["algorithm"] == "gwo"
    assert state["running"]["planner"]["optimizer"]["generation"] == 3
    capsys.readouterr()
    assert "--runs 3 contradicts" in one_line_error(["compare", "--resume", str(ck), "--runs", "3"],
                                                    capsys)
    assert main(["compare", "--resume", str(ck), "--quiet", "--out", str(res)]) == 0
    assert without_seconds(json.loads(res.read_text())) == without_seconds(json.loads(full.read_text()))


BENCH = ["bench", "--runs", "2", "--iters", "8", "--dim", "3", "--functions", "f1,f3",
         "--algorithms", "iso,gwo", "--quiet"]


def test_a_stopped_benchmark_resumes_without_repeating_finished_records(tmp_path, monkeypatch):
    full, part, res, ck = (tmp_path / n for n in ("full.json", "part.json", "res.json", "ck.pt"))
    assert main([*BENCH, "--out", str(full)]) == 0
    with monkeypatch.context() as m:
        stop_at(m, 4, nth=3)  # during the third record (f3, iso)
        assert main([*BENCH, "--out", str(part), "--checkpoint", str(ck)]) == 143
    stopped = json.loads(part.read_text())
    assert [(r["function"], r["algorithm"], r["rank"]) for r in stopped] == [
        ("f1", "iso", stopped[0]["rank"]), ("f1", "gwo", stopped[1]["rank"])]
    assert len(torch.load(ck, weights_only=True)["state"]["done"]) == 2
    ran = []
    import torchiso.studies.table3 as table3

    minimize = table3.minimize
    monkeypatch.setattr(table3, "minimize", lambda *a, **k: ran.append(a[3]) or minimize(*a, **k))
    assert main(["bench", "--resume", str(ck), "--quiet", "--out", str(res)]) == 0
    assert ran == ["iso", "gwo"]  # only the records of f3
    assert without_seconds(json.loads(res.read_text())) == without_seconds(json.loads(full.read_text()))


# --- the signal helper ------------------------------------------------------------------------
def test_a_second_signal_aborts_at_once_but_not_inside_a_shielded_section():
    stop = signals.Stop()
    stop.handle(signal.SIGTERM, None)
    assert stop.requested and stop.exit_code == 143
    assert stop.flag.requested and stop.flag.reason == "SIGTERM"  # the loops read it
    with pytest.raises(signals.Abort) as caught:
        with stop.shielded():
            stop.handle(signal.SIGINT, None)  # deferred to the end of the section
            done = True
    assert done and caught.value.exit_code == 130
    with pytest.raises(signals.Abort):
        stop.handle(signal.SIGTERM, None)


def test_handlers_only_in_the_main_thread_and_restored():
    before = {s: signal.getsignal(s) for s in signals.SIGNALS}
    with signals.stopping() as stop:
        assert signal.getsignal(signal.SIGTERM) == stop.handle
    assert {s: signal.getsignal(s) for s in signals.SIGNALS} == before
    seen = []

    def in_thread():
        with signals.stopping():
            seen.append(signal.getsignal(signal.SIGTERM))

    t = threading.Thread(target=in_thread)
    t.start()
    t.join()
    assert seen == [before[signal.SIGTERM]]


def test_a_resumed_recording_continues_the_generation_timeline(tmp_path, monkeypatch):
    from torchiso.monitors.rerun.read import read_rows

    ck, first, second = tmp_path / "ck.pt", tmp_path / "a.rrd", tmp_path / "b.rrd"
    with monkeypatch.context() as m:
        stop_at(m, 4)
        assert main([*PLAN, "--iters", "8", "--checkpoint", str(ck), "--rrd", str(first)]) == 143
    assert main(["plan", "--resume", str(ck), "--quiet", "--rrd", str(second)]) in (0, 1)
    verify(first)
    verify(second)
    gens = [read_rows(p, "cost/uav", "Scalars:scalars")[0] for p in (first, second)]
    assert list(gens[0]) == [1, 2, 3, 4] and list(gens[1]) == [5, 6, 7, 8]
