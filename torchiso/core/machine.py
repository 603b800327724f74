"""The machine that computed a result: what decides its float bits on the CPU.

The same seed gives the same bits on the same device and CPU kind, but not across CPU kinds: on the
CPU, torch picks its vectorised kernels (``exp``, ``sin``, ``atan2``, ``pow``, reductions) by the
instruction set it finds at start-up (AVX-512, AVX2, or the scalar ``default`` set, which
``ATEN_CPU_CAPABILITY`` can force), and float32 results follow that choice. The torch release and
the intra-op thread count can move bits too, and so can the libraries that dispatch on the CPU
model themselves (MKL's and NumPy's kernels), which is why the CPU model is part of the key.
Committed study data carry :func:`fingerprint`, and a bit-for-bit check against them is meaningful
only where :func:`same_kernels` holds; elsewhere the tests compare statistics (docs/MODEL.md,
"Reproducibility across CPUs").
"""

from __future__ import annotations

import platform
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

# The fields that decide the CPU's float bits. ATen's capability alone is not enough: forced to
# AVX2 on an AVX-512 CPU it gives that CPU's bits, not an AVX2 CPU's (MKL picks its own kernels).
KERNEL_KEYS = ("arch", "cpu", "cpu_capability", "torch", "numpy", "threads")


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def fingerprint() -> dict[str, Any]:
    """``{arch, cpu, cpu_capability, torch, numpy, threads}`` of this process, as JSON values."""
    return {
        "arch": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "threads": torch.get_num_threads(),
    }


def same_kernels(recorded: Mapping[str, Any] | None, current: Mapping[str, Any] | None = None) -> bool:
    """Whether this process would run the CPU kernels that ``recorded`` names (False for None)."""
    if not recorded:
        return False
    now = fingerprint() if current is None else current
    return all(recorded.get(k) == now.get(k) for k in KERNEL_KEYS)


def describe(fp: Mapping[str, Any] | None = None) -> str:
    """One line for reports: ``Intel Xeon (x86_64, AVX512 kernels), torch 2.13.0+cpu, 2 threads``."""
    fp = fingerprint() if fp is None else fp
    return (f"{fp.get('cpu', 'unknown')} ({fp.get('arch')}, {fp.get('cpu_capability')} kernels), "
            f"torch {fp.get('torch')}, {fp.get('threads')} threads")
