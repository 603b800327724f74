"""``torchiso recover``: the recording of a ``plan`` killed with SIGKILL is recovered to a file
that ``rerun rrd verify`` accepts, holding every generation written before the kill; bad input is
one line, exit 2, and nothing is written."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

pytest.importorskip("rerun")

from torchiso.cli import main  # noqa: E402
from torchiso.monitors.rerun import RerunRecorder, partial_path, read_rows, timeline_values  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCALARS = "Scalars:scalars"


def generations_written(partial: Path) -> list[int]:
    """The generations a growing ``.partial`` holds now (none while it has no whole message)."""
    if not partial.exists():
        return []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return timeline_values(partial).tolist()
    except RuntimeError:  # no stream header yet
        return []


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_a_plan_killed_with_sigkill_is_recovered(tmp_path, rrd_verify):
    rrd = tmp_path / "run.rrd"
    partial = partial_path(rrd)
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}  # as a user runs it
    env.update(PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "torchiso", "plan", "--case", "3", "--iters", "100000", "--rrd",
         str(rrd), "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        flushed: list[int] = []
        while len(flushed) < 3:  # wait until a few generations are in the file
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "no generation was written in 120 s"
            time.sleep(0.1)
            flushed = generations_written(partial)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not rrd.exists()

    refused = rrd_verify(partial)  # as it stands: whole messages, no footer
    assert refused.returncode != 0 and "footer" in (refused.stdout + refused.stderr).lower()
    _, cost_rows = read_rows(partial, "cost/uav", SCALARS)
    # Each entity's rows of a generation go out in one send; a kill between two entities' sends
    # leaves some entities a send behind (the events of gen 90, the costs of gen 25 only), so the
    # generations of the file need not be contiguous: the recovered file holds the same ones.
    held = generations_written(partial)
    out = subprocess.run([sys.executable, "-m", "torchiso", "recover", str(partial)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""  # no leaked warning or log line
    line, = out.stdout.splitlines()
    assert line.startswith(f"wrote {rrd}: generations 1 to ") and "accepted by rerun rrd verify" in line
    assert not partial.exists()

    accepted = rrd_verify(rrd)
    assert accepted.returncode == 0, accepted.stderr
    gens = timeline_values(rrd).tolist()
    assert gens == held and set(flushed) <= set(gens) and gens[0] == 1
    assert f"generations 1 to {gens[-1]} ({len(gens)} logged)" in line
    g_cost, rows = read_rows(rrd, "cost/uav", SCALARS)
    assert rows == cost_rows and g_cost.tolist() == list(range(1, len(rows) + 1))


def one_line_error(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and captured.out == ""
    return err


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    partial = tmp_path / "r.rrd.partial"
    assert "'" + str(partial) + "': no such file" in one_line_error(["recover", str(partial)], capsys)
    partial.write_text("not a recording")
    err = one_line_error(["recover", str(partial)], capsys)
    assert err.startswith("error: torchiso recover: ") and "is not a readable RRD stream" in err
    (tmp_path / "r.rrd").write_text("a user's file")
    err = one_line_error(["recover", str(partial)], capsys)
    assert "r.rrd' exists: it is never overwritten" in err
    assert (tmp_path / "r.rrd").read_text() == "a user's file"
    err = one_line_error(["recover", str(tmp_path / "r.rrd")], capsys)
    assert "does not end with '.partial': name the output" in err
    with RerunRecorder(tmp_path / "live.rrd") as rec:
        rec.flush()
        err = one_line_error(["recover", str(partial_path(tmp_path / "live.rrd"))], capsys)
        assert "live.rrd.partial' is being written by a running recording" in err
    assert partial.read_text() == "not a recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["live.rrd", "r.rrd", "r.rrd.partial"]
