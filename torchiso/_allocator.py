"""How this process gets CPU memory: huge pages for PyTorch's large tensors, and glibc keeping the
memory that an evaluation frees for the next one.

An evaluation of the cost makes dozens of temporaries of 0.1-30 MB and frees them before the next.
By default glibc hands pages above a moving threshold back to the kernel at each free, and the
next evaluation faults them in again, page by page. Set when this module is imported (torchiso's
first import, before its first of torch), before any work:

- ``THP_MEM_ALLOC_ENABLE=1``, PyTorch's opt-in that puts tensors over 2 MB on transparent huge
  pages (read at torch's first allocation, so only when torchiso is imported first);
- glibc's ``M_MMAP_THRESHOLD`` (32 MiB, its largest) and ``M_TRIM_THRESHOLD`` (:data:`KEEP_BYTES`),
  so that temporaries below 32 MiB come from the heap and stay mapped between evaluations.

Each is left alone where the user chose: an ``THP_MEM_ALLOC_ENABLE`` already set, or glibc's own
``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_`` or a ``glibc.malloc`` tunable in
``GLIBC_TUNABLES``. Measurements: ``docs/ARCHITECTURE.md``, "Fresh memory on the CPU".
"""

from __future__ import annotations

import ctypes
import os
import platform
import sys

__all__ = ["KEEP_BYTES", "MMAP_BYTES", "configure", "glibc_thresholds_set"]

#: Allocations from this size on get pages of their own (glibc's largest ``M_MMAP_THRESHOLD``).
MMAP_BYTES = 32 * 1024**2
#: Free memory at the top of the heap that glibc keeps instead of returning it to the kernel.
KEEP_BYTES = 256 * 1024**2
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
_USER_KNOBS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")

#: Whether :func:`configure` set glibc's thresholds in this process.
glibc_thresholds_set = False


def _glibc_chosen_by_user() -> bool:
    return (any(k in os.environ for k in _USER_KNOBS)
            or "glibc.malloc." in os.environ.get("GLIBC_TUNABLES", ""))


def configure() -> None:
    """Apply both settings (idempotent; see the module docstring)."""
    global glibc_thresholds_set
    if "torch" not in sys.modules:
        os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")
    if glibc_thresholds_set or _glibc_chosen_by_user() or platform.libc_ver()[0] != "glibc":
        return
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    # mallopt returns 1 on success; a refused value leaves glibc's default in place
    glibc_thresholds_set = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_BYTES)
                                & mallopt(_M_TRIM_THRESHOLD, KEEP_BYTES))


configure()
