"""The command line under torchrun: two ranks write the single-process result, rank 0 alone
prints it."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def one_process_and_two(args: list[str], tmp_path) -> tuple[subprocess.CompletedProcess[str], dict, dict]:
    """Run the command in one process and under torchrun with 2 ranks; ``(the torchrun process,
    the one-process result file, the two-process one)``."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    single = subprocess.run([sys.executable, "-m", "torchiso", *args, "--out", str(tmp_path / "1.json")],
                            env=env, capture_output=True, text=True, timeout=60)
    two = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
                          "--master_addr", "127.0.0.1", "--master_port", str(free_port()),
                          "-m", "torchiso", *args, "--out", str(tmp_path / "2.json")],
                         env=env, capture_output=True, text=True, timeout=90)
    assert single.returncode == 0 and two.returncode == 0, two.stderr
    a, b = (json.loads((tmp_path / f"{k}.json").read_text()) for k in (1, 2))
    return two, a, b


def test_torchrun_plan_equals_one_process(tmp_path):
    args = ["plan", "--case", "3", "--pop", "10", "--iters", "3", "--quiet"]
    two, a, b = one_process_and_two(args, tmp_path)
    a.pop("seconds"), b.pop("seconds")
    assert a == b
    assert two.stdout.count("Feasibility:") == 1  # rank 0 alone prints


def test_torchrun_compare_equals_one_process(tmp_path):
    args = ["compare", "--case", "3", "--algorithms", "iso,de", "--runs", "2", "--iters", "3", "--pop", "6",
            "--quiet"]
    two, a, b = one_process_and_two(args, tmp_path)
    for study in (a, b):
        for r in study["algorithms"].values():
            r.pop("seconds")
    assert a == b


def test_torchrun_bench_refuses(tmp_path):
    # bench is not sharded: run whole on each rank, both would print and write the same files
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    out = tmp_path / "b.json"
    two = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
                          "--master_addr", "127.0.0.1", "--master_port", str(free_port()),
                          "-m", "torchiso", "bench", "--runs", "2", "--iters", "3", "--quiet",
                          "--out", str(out)],
                         env=env, capture_output=True, text=True, timeout=90)
    assert two.returncode != 0
    line = "error: torchiso bench: not sharded across processes (WORLD_SIZE=2); run it as one process"
    # each rank refuses before any work; torchrun may end the second rank once the first has
    # failed, so its line is not always there
    assert 1 <= two.stderr.count(line) <= 2
    assert f'File "{ROOT / "torchiso"}' not in two.stderr  # no traceback of ours (torchrun has its own)
    assert not out.exists()
