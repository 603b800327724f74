"""Recovering the ``.partial`` of a killed recording (torchiso.monitors.rerun.recover): it fails
``rerun rrd verify`` for want of a footer; the recovered file passes it, whole or cut anywhere,
and holds the rows up to the cut. Refusals leave every file as it was. The real ``kill -9`` of
``torchiso plan`` is in tests/cli/test_recover.py."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

pytest.importorskip("rerun")

from torchiso.monitors.rerun import (  # noqa: E402
    RerunRecorder,
    partial_path,
    read_properties,
    read_rows,
    read_static,
)

recover_module = importlib.import_module("torchiso.monitors.rerun.recover")  # the module, not the function
from torchiso.monitors.rerun.recover import RecoveryError, recover  # noqa: E402

SCALARS = "Scalars:scalars"
GENERATIONS = 6

# a run that dies with no chance to close its recording (no atexit, no finalizer), after
# generation argv[2]; sync=True: every generation is written as it is logged
KILLED = """
    import os, sys
    import torchiso
    from torchiso.problems.benchmarks import sphere
    from torchiso.monitors.rerun import RerunRecorder

    rec = RerunRecorder(sys.argv[1], sync=True, recording_name="killed")
    opt = torchiso.ISO(-10.0, 10.0, 8, iters=10_000, dim=4)
    rec.attach(opt)
    opt.register_generation_hook(lambda o: os._exit(9) if o.generation == int(sys.argv[2]) else None)
    while True:
        opt.step(sphere)
"""


@pytest.fixture
def killed(tmp_path, run_script) -> Path:
    """The ``.partial`` a killed run left, after :data:`GENERATIONS` generations."""
    out = run_script(KILLED, str(tmp_path / "k.rrd"), str(GENERATIONS))
    assert out.returncode == 9, out.stderr
    p = partial_path(tmp_path / "k.rrd")
    assert p.exists() and not (tmp_path / "k.rrd").exists()
    return p


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_a_killed_recording_fails_verify_and_recovers_whole(killed, rrd_verify):
    refused = rrd_verify(killed)
    assert refused.returncode != 0 and "footer" in (refused.stdout + refused.stderr).lower()
    gens, rows = read_rows(killed, "fitness/iso", SCALARS)
    assert gens.tolist() == list(range(1, GENERATIONS + 1))
    props = read_properties(killed)

    done = recover(killed)
    assert done.path == killed.with_name("k.rrd") and done.partial_removed and not killed.exists()
    accepted = rrd_verify(done.path)
    assert accepted.returncode == 0, accepted.stderr
    assert done.generations.tolist() == list(range(1, GENERATIONS + 1))
    gens2, rows2 = read_rows(done.path, "fitness/iso", SCALARS)
    assert gens2.tolist() == gens.tolist() and rows2 == rows
    assert read_properties(done.path) == props
    assert read_static(done.path, "__properties", "RecordingInfo:name") == ["killed"]
    assert sorted(p.name for p in killed.parent.iterdir()) == ["k.rrd"]  # no temporary left


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_a_torn_last_message_is_left_out_and_the_rest_recovered(killed, rrd_verify):
    data = killed.read_bytes()
    gens, rows = read_rows(killed, "fitness/iso", SCALARS)
    last = 0
    # cut as a kill in the middle of a write leaves the file: whole, one byte short, in the middle
    for cut in (len(data), len(data) - 1, len(data) * 3 // 4, len(data) // 2):
        torn = killed.with_name(f"cut{cut}.rrd.partial")
        torn.write_bytes(data[:cut])
        done = recover(torn, keep_partial=True)
        assert torn.read_bytes() == data[:cut] and not done.partial_removed
        assert rrd_verify(done.path).returncode == 0, cut
        got_gens, got_rows = read_rows(done.path, "fitness/iso", SCALARS)
        k = len(got_gens)
        assert got_gens.tolist() == gens.tolist()[:k] and got_rows == rows[:k]  # a prefix
        if cut == len(data):
            assert k == GENERATIONS
        else:
            assert k <= last
        last = k
    assert 0 < last < GENERATIONS  # the half file holds some generations, not all


def test_refusals_leave_every_file_as_it_was(killed, tmp_path):
    data = killed.read_bytes()
    out = tmp_path / "k.rrd"
    out.write_text("a user's file")
    with pytest.raises(FileExistsError, match="'.*k.rrd' exists: it is never overwritten"):
        recover(killed)
    assert out.read_text() == "a user's file" and killed.read_bytes() == data
    with pytest.raises(ValueError, match="does not end with '.partial': name the output"):
        recover(out)
    with pytest.raises(ValueError, match="is the file to recover"):
        recover(killed, killed)
    with pytest.raises(FileNotFoundError, match="'.*none.rrd.partial': no such file"):
        recover(tmp_path / "none.rrd.partial")
    (tmp_path / "text.rrd.partial").write_text("not a recording")
    with pytest.raises(ValueError, match="'.*text.rrd.partial' is not a readable RRD stream"):
        recover(tmp_path / "text.rrd.partial")
    header = tmp_path / "header.rrd.partial"  # killed before its first message: the stream header
    header.write_bytes(data[:12])
    with pytest.raises(ValueError, match="holds no complete message of a recording"):
        recover(header)
    assert not (tmp_path / "text.rrd").exists() and not (tmp_path / "header.rrd").exists()

    rec = RerunRecorder(tmp_path / "live.rrd")  # a run still writing its .partial
    rec.event("running")
    rec.flush()
    with pytest.raises(ValueError, match="'.*live.rrd.partial' is being written by a running"):
        recover(partial_path(tmp_path / "live.rrd"))
    rec.close()
    assert (tmp_path / "live.rrd").exists() and not (tmp_path / "live.rrd.partial").exists()


def test_a_new_recording_never_overwrites_a_killed_one(killed):
    data = killed.read_bytes()
    with pytest.raises(FileExistsError, match=r"left by a killed run \(torchiso recover"):
        RerunRecorder(killed.with_name("k.rrd"))
    assert killed.read_bytes() == data
    with RerunRecorder(killed.with_name("live.rrd")) as rec, pytest.raises(
            ValueError, match="'.*live.rrd.partial' is being written by a running recording"):
        RerunRecorder(killed.with_name("live.rrd"))
    assert rec.closed


def test_a_rewritten_file_that_fails_a_check_is_not_kept(killed, monkeypatch):
    data = killed.read_bytes()

    def refuse(path: Path, *, what: str) -> None:
        assert path.exists() and path.parent == killed.parent  # the temporary, beside the output
        raise RecoveryError(f"{what}: refused")

    monkeypatch.setattr(recover_module, "verify_rrd", refuse)
    with pytest.raises(RecoveryError, match="refused"):
        recover(killed)
    assert killed.read_bytes() == data
    assert sorted(p.name for p in killed.parent.iterdir()) == [killed.name]
