"""How long PyTorch's OpenMP workers spin after a parallel region before they sleep.

GNU OpenMP (the runtime of PyTorch's CPU wheels) keeps each worker spinning on its core after a
parallel region, for ``GOMP_SPINCOUNT`` rounds, 300,000 by default when neither it nor
``OMP_WAIT_POLICY`` is set: about 10 ms of a core on the machines measured here, after every
parallel torch operation. The fused kernel's numba threads (TBB's or numba's own ``workqueue``, a
thread pool of their own) then share a core with a spinning worker; so does the next process of a
2-core machine. Set when this module is imported (torchiso's first import, before its first of
torch):

- ``GOMP_SPINCOUNT`` = :data:`SPIN_ROUNDS`, about 2 ms of spinning, then the worker sleeps until the
  next region wakes it.

GNU OpenMP reads it once, when torch loads it, so it takes effect only when torchiso is imported
before torch (the CLI, and scripts that import it first). A user's ``GOMP_SPINCOUNT`` or
``OMP_WAIT_POLICY`` stands. Intel's OpenMP (some conda builds of torch) ignores it; its analogue is
``KMP_BLOCKTIME``, left alone. Measurements: ``docs/ARCHITECTURE.md``, "OpenMP workers that
sleep sooner" (``experiments/speed/spin.py``).
"""

from __future__ import annotations

import os
import sys

__all__ = ["SPIN_ROUNDS", "configure"]

#: GNU OpenMP's spin rounds before a worker sleeps: a tenth of its default.
SPIN_ROUNDS = 30_000
_USER_KNOBS = ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")


def configure() -> None:
    """Set :data:`SPIN_ROUNDS` where torch is not loaded yet and the user chose nothing."""
    if "torch" in sys.modules or any(k in os.environ for k in _USER_KNOBS):
        return
    os.environ["GOMP_SPINCOUNT"] = str(SPIN_ROUNDS)


configure()
