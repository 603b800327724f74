"""What importing torchiso sets in the process: glibc keeping freed memory for the next evaluation,
unless the user chose glibc's thresholds; PyTorch's huge pages and GNU OpenMP's spin rounds only
when imported before torch, and never over a user's choice."""

import os
import platform
import subprocess
import sys

import pytest

GLIBC = platform.libc_ver()[0] == "glibc"
# fresh tensors of 0.2-8 MB, made and freed as an evaluation's temporaries are; prints the flag
# and the minor page faults of each of three windows of 20 rounds
FAULTS = """
import resource, torchiso, torch
from torchiso import _allocator
def rounds(n):
    for _ in range(n):
        kept = [torch.ones(k * 50_000) for k in (1, 3, 9, 27, 40)]
        del kept
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
rounds(5)
windows = []
for _ in range(3):
    before = faults()
    rounds(20)
    windows.append(faults() - before)
print(_allocator.glibc_thresholds_set, *windows)
"""
HUGE = "import os, sys; {first}; print(os.environ.get('THP_MEM_ALLOC_ENABLE'))"
SPIN = "import os, sys; {first}; print(os.environ.get('GOMP_SPINCOUNT'))"
KNOBS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_", "GLIBC_TUNABLES",
         "THP_MEM_ALLOC_ENABLE", "GOMP_SPINCOUNT", "OMP_WAIT_POLICY")


def _run(code: str, **env: str) -> list[str]:
    base = {k: v for k, v in os.environ.items() if k not in KNOBS}
    out = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True,
                         text=True, check=True)
    return out.stdout.split()


@pytest.mark.skipif(not GLIBC, reason="glibc's thresholds")
def test_freed_memory_is_kept_for_the_next_evaluation():
    flag, *kept = _run(FAULTS)
    # a glibc.malloc tunable that changes nothing: torchiso stands back, glibc's defaults rule
    _, *default = _run(FAULTS, GLIBC_TUNABLES="glibc.malloc.perturb=0")
    assert flag == "True"
    # 20 rounds of 16 MB of fresh tensors: glibc's defaults fault in about 8,000 pages. One window
    # in several runs, never two, has a one-time event of about 440 first-touch faults (seen more
    # often under other processes' memory traffic), so the steady state is the quietest window.
    assert min(map(int, default)) > 1000, default
    assert min(map(int, kept)) < 50, kept


@pytest.mark.skipif(not GLIBC, reason="glibc's thresholds")
@pytest.mark.parametrize("knob", [{"MALLOC_TRIM_THRESHOLD_": "131072"},
                                  {"GLIBC_TUNABLES": "glibc.malloc.perturb=0"}])
def test_a_users_choice_of_glibc_thresholds_stands(knob):
    assert _run(FAULTS, **knob)[0] == "False"


@pytest.mark.parametrize(("first", "preset", "want"), [
    ("import torchiso", None, "1"),
    ("import torchiso", "0", "0"),
    ("import torch; import torchiso", None, "None"),
])
def test_torchiso_opts_into_huge_pages_only_before_torch_and_never_over_a_choice(first, preset, want):
    env = {} if preset is None else {"THP_MEM_ALLOC_ENABLE": preset}
    assert _run(HUGE.format(first=first), **env)[-1] == want


@pytest.mark.parametrize(("first", "preset", "want"), [
    ("import torchiso", {}, "30000"),
    ("import torchiso", {"GOMP_SPINCOUNT": "7"}, "7"),
    ("import torchiso", {"OMP_WAIT_POLICY": "ACTIVE"}, "None"),
    ("import torch; import torchiso", {}, "None"),
])
def test_openmp_workers_spin_a_tenth_only_before_torch_and_never_over_a_choice(first, preset, want):
    from torchiso import _openmp

    assert _openmp.SPIN_ROUNDS == 30_000
    assert _run(SPIN.format(first=first), **preset)[-1] == want
