"""The machine fingerprint that committed study data carry."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import torch

from torchiso.core.machine import KERNEL_KEYS, describe, fingerprint, same_kernels


def test_fingerprint_is_this_process():
    fp = fingerprint()
    assert fp["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert fp["torch"] == torch.__version__
    assert fp["threads"] == torch.get_num_threads()
    assert json.loads(json.dumps(fp)) == fp
    assert str(fp["threads"]) in describe(fp) and fp["cpu_capability"] in describe(fp)


def test_same_kernels_needs_every_kernel_key():
    fp = fingerprint()
    assert same_kernels(fp)
    assert not same_kernels(None) and not same_kernels({})
    for key in KERNEL_KEYS:
        assert not same_kernels({**fp, key: "something else"}), key


def test_forced_kernels_are_seen():
    """``ATEN_CPU_CAPABILITY=default`` (what CI's second pass sets) shows in the fingerprint, so
    data committed on a vector CPU are not compared bit for bit there."""
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "default"}
    code = "import json; from torchiso.core.machine import fingerprint; print(json.dumps(fingerprint()))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, check=True)
    forced = json.loads(out.stdout)
    assert forced["cpu_capability"] == "DEFAULT"
    assert same_kernels(forced, forced) and (fingerprint()["cpu_capability"] == "DEFAULT"
                                             or not same_kernels(forced))
