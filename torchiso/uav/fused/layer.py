"""Which of numba's threading layers the fused kernels run on: Intel's TBB where its wheel is
installed (the ``fast`` extra brings it on Linux and Windows x86-64), numba's own ``workqueue``
elsewhere, never numba's OpenMP layer.

- **Not OpenMP**: a second OpenMP runtime beside torch's made torch 60-100x slower on 2 cores.
- **TBB over workqueue**: ``workqueue`` wakes its sleeping threads for every launch and runs the
  launch on them while the calling thread waits. On the 2-core AVX2 VM a 10^4-path call's terms
  kernel took as long on two of its threads as on one (5.4 ms), where TBB's, whose calling thread
  takes part, took 2.8-2.9 ms; the fused fitness alternating with eager torch ran at 2.15e6
  against 1.23e6 paths/s at 10^4, eager torch beside it unchanged (``experiments/speed/fused.md``).
  TBB is also safe with threads and ``fork``; ``workqueue`` aborts on launches from two threads.
- **Loading TBB**: pip puts ``libtbb`` in the environment's ``lib`` folder, off the loader's path,
  so numba's own lookup does not find it; it is loaded here first, process-wide, from the wheel's
  file list (or the loader's path, as in conda), and its interface checked against numba's floor.

A user's ``NUMBA_THREADING_LAYER`` stands. The layer does not change a result: a block of paths
runs the same instructions on any thread (``docs/MODEL.md``, "The fused CPU kernel").
"""

from __future__ import annotations

import ctypes
import importlib
import importlib.metadata
import os
import sys

__all__ = ["TBB_INTERFACE_MIN", "choose", "load_tbb"]

#: TBB's runtime interface version from which numba runs on it (TBB 2021 update 6).
TBB_INTERFACE_MIN = 12060
_LIBRARY = {"linux": "libtbb.so.12", "win32": "tbb12.dll", "darwin": "libtbb.12.dylib"}


def choose() -> str:
    """Set numba's threading layer (before its first parallel launch), unless the user chose one
    with ``NUMBA_THREADING_LAYER``; the layer asked for."""
    import numba

    if "NUMBA_THREADING_LAYER" in os.environ:
        return str(numba.config.THREADING_LAYER)
    layer = "tbb" if load_tbb() else "workqueue"
    numba.config.THREADING_LAYER = layer
    return layer


def load_tbb() -> bool:
    """Load TBB's runtime process-wide; whether it has an interface numba accepts and numba's TBB
    layer imports against it."""
    name = _LIBRARY.get(sys.platform)
    if name is None:
        return False
    for path in (*_wheel_files(name), name):
        try:
            lib = ctypes.CDLL(path, mode=getattr(ctypes, "RTLD_GLOBAL", 0))
            if lib.TBB_runtime_interface_version() < TBB_INTERFACE_MIN:
                continue
            importlib.import_module("numba.np.ufunc.tbbpool")
        except (OSError, AttributeError, ImportError):
            continue
        return True
    return False


def _wheel_files(name: str) -> list[str]:
    try:
        dist = importlib.metadata.distribution("tbb")
    except importlib.metadata.PackageNotFoundError:
        return []
    return [str(dist.locate_file(f)) for f in dist.files or () if f.name == name]
