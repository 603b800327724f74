"""Atomic writes: a process killed while it writes leaves the old file and nothing else."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from torchiso.core.io import write_atomic

KILLED_MIDWAY = """
import os, signal, sys
from torchiso.core.io import write_atomic

def write(fh):
    fh.write(b"half of the new")
    fh.flush()
    os.fsync(fh.fileno())
    os.kill(os.getpid(), signal.SIGKILL)

write_atomic(sys.argv[1], write)
"""


@pytest.mark.skipif(not hasattr(os, "O_TMPFILE"), reason="no unnamed files on this system")
def test_a_write_killed_midway_leaves_the_old_file_alone(tmp_path):
    target = tmp_path / "ck.pt"
    target.write_bytes(b"old")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    rc = subprocess.run([sys.executable, "-c", KILLED_MIDWAY, str(target)], env=env).returncode
    assert rc == -9
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["ck.pt"]  # no temporary left behind


def test_a_failed_write_leaves_the_old_file_alone(tmp_path):
    target = tmp_path / "r.bin"
    target.write_bytes(b"old")

    def write(fh):
        fh.write(b"part")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        write_atomic(target, write)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.bin"]


def test_a_new_file_gets_the_permissions_of_a_plain_open(tmp_path):
    target = tmp_path / "new.bin"
    write_atomic(target, lambda fh: fh.write(b"new"))
    umask = os.umask(0)
    os.umask(umask)
    assert target.read_bytes() == b"new"
    assert (target.stat().st_mode & 0o777) == 0o666 & ~umask
