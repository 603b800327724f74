"""Importing torchiso before torch opts PyTorch's large CPU tensors into transparent huge pages,
unless the user chose otherwise; imported after torch, it changes nothing."""

import os
import subprocess
import sys

import pytest

PROBE = "import os, sys; {first}; print(os.environ.get('THP_MEM_ALLOC_ENABLE'))"


@pytest.mark.parametrize(("first", "preset", "want"), [
    ("import torchiso", None, "1"),
    ("import torchiso", "0", "0"),
    ("import torch; import torchiso", None, "None"),
])
def test_torchiso_opts_into_huge_pages_only_before_torch_and_never_over_a_choice(first, preset, want):
    env = {k: v for k, v in os.environ.items() if k != "THP_MEM_ALLOC_ENABLE"}
    if preset is not None:
        env["THP_MEM_ALLOC_ENABLE"] = preset
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == want
