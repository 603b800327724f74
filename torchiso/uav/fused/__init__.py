"""When the cost runs as one fused CPU kernel (:mod:`.kernels`, numba) instead of torch.

The torch formulation (:mod:`torchiso.uav.cost`, :mod:`torchiso.uav.ground`) is the model's
reference and runs whenever the kernel cannot stand in for it: a gradient is wanted, the smooth
cost, a tensor off the CPU, a ground or term the kernel does not have, numba not installed, or a
batch below :data:`MIN_PATHS`, where torch is as fast and the paper's records keep their bits.

The switch: ``TORCHISO_FUSED`` = ``0`` (never), ``1`` (whenever eligible, whatever the size) or
unset/``auto`` (eligible and at least :data:`MIN_PATHS` paths); a route :func:`pinned` for a run
(the planner pins its population's, so chunks and shards keep the bits of the whole) and a
caller's ``fused=`` argument win over the size rule. :data:`routes` counts which way each
evaluation went. numba runs on TBB where its wheel is installed, else on its ``workqueue``
threading layer, never OpenMP (:mod:`.layer`), with torch's thread count; the kernels compile on
first use, cached on disk (``docs/MODEL.md``, "The fused CPU kernel").
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings
from collections import Counter
from collections.abc import Iterator
from contextvars import ContextVar
from types import ModuleType

import torch

from ...core.optional import importable

__all__ = ["ENV", "MIN_PATHS", "POINTS_PER_PATH", "available", "eligible_tensor", "first_call_s",
           "load", "pinned", "routes", "timed_first", "use", "wanted"]

#: The environment switch: 0, 1 or auto.
ENV = "TORCHISO_FUSED"
#: Below this many paths a call stays in torch (``experiments/speed/fused.py`` measures where the
#: kernel starts to pay).
MIN_PATHS = 4096
#: A height query of this many points per path counts as one path against :data:`MIN_PATHS` (the
#: free waypoints of a decoded path: ten in the paper's cases).
POINTS_PER_PATH = 10
#: ``"fused"`` / ``"torch"`` -> number of evaluations that went that way (tests read it).
routes: Counter[str] = Counter()

_state: dict[str, object] = {}


def available() -> bool:
    """numba imports (the ``fast`` extra)."""
    if "numba" not in _state:
        _state["numba"] = importable("numba")
    return bool(_state["numba"])


def _mode() -> str:
    value = os.environ.get(ENV, "auto").strip().lower()
    if value not in ("0", "1", "auto", ""):
        raise ValueError(f"{ENV}: must be 0, 1 or auto, got {value!r}")
    return value or "auto"


def eligible_tensor(*tensors: torch.Tensor | None) -> bool:
    """The tensors can be read as plain memory: not traced by ``torch.compile``, not wrapped by a
    ``torch.func`` transform (``vmap``, ``grad``), not a meta or subclass tensor."""
    if torch.compiler.is_compiling():
        return False
    for t in tensors:
        if t is None:
            continue
        if type(t) is not torch.Tensor or t.device.type != "cpu" or t.is_meta:
            return False
        if torch._C._functorch.is_functorch_wrapped_tensor(t):
            return False
    return True


#: The route pinned by :func:`pinned` for the calls inside it (``None``: by each call's size).
_pinned: ContextVar[bool | None] = ContextVar("torchiso_fused_pinned", default=None)


@contextlib.contextmanager
def pinned(route: bool | None) -> Iterator[None]:
    """Every call inside takes ``route`` (``True``: the kernel wherever eligible, ``False``:
    torch; ``None``: by its own size), so that calls of a run on chunks or shards of different
    sizes give each path the bits of the whole batch; a call's ``fused=`` still wins."""
    token = _pinned.set(route)
    try:
        yield
    finally:
        _pinned.reset(token)


def wanted(n_paths: int, fused: bool | None = None) -> bool:
    """Whether a call of ``n_paths`` paths that the kernel can take (the caller checked the
    device, gradients and terms) should: ``fused`` forces it either way, else the route
    :func:`pinned` holds, else ``TORCHISO_FUSED`` and the size rule."""
    if fused is None:
        fused = _pinned.get()
    if fused is False:
        return False
    mode = "1" if fused else _mode()
    if mode == "0" or (mode == "auto" and n_paths < MIN_PATHS):
        return False
    return available()


def use(route: str) -> None:
    """Count one evaluation that went ``route`` (``"fused"`` or ``"torch"``); not while
    ``torch.compile`` traces (a counter in the graph would guard it and recompile every call)."""
    if not torch.compiler.is_compiling():
        routes[route] += 1


def load() -> ModuleType:
    """:mod:`.kernels`, compiled on first use (from numba's disk cache when warm), with the
    threading layer and thread count set for running beside torch."""
    mod = _state.get("kernels")
    if mod is None:
        import numba
        from numba.core.errors import NumbaIRAssumptionWarning

        from . import layer

        layer.choose()  # before the first parallel launch; a user's explicit choice stands
        # a pedantic internal check of numba's that the selects of the range reductions trip
        warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning)
        t0 = time.perf_counter()
        from . import kernels as mod

        _state["kernels"] = mod
        _state["import_s"] = time.perf_counter() - t0
    import numba

    threads = max(1, min(torch.get_num_threads(), numba.config.NUMBA_NUM_THREADS))
    if numba.get_num_threads() != threads:
        numba.set_num_threads(threads)
    return mod  # type: ignore[return-value]


def first_call_s() -> dict[str, float]:
    """Seconds the first calls of each kernel took (compiling or loading from the cache)."""
    return dict(_state.get("first", {}))  # type: ignore[arg-type]


def _cached(fn) -> bool:
    """numba's disk cache holds something for ``fn`` (its index file exists); True when unknown."""
    try:
        return os.path.exists(fn._cache._cache_file._index_path)
    except AttributeError:
        return True


def timed_first(name: str, fn, *args) -> None:
    """Run ``fn(*args)``; the first time for ``name``, record how long it took and say so on
    stderr if it compiled for more than a second (a run must not seem to stall)."""
    first = _state.setdefault("first", {})
    if name in first:  # type: ignore[operator]
        fn(*args)
        return
    if not _cached(fn):
        print(f"torchiso: compiling the fused cost kernel {name} (once; numba caches it on disk)",
              file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    fn(*args)
    first[name] = dt = time.perf_counter() - t0  # type: ignore[index]
    if dt > 1.0:
        print(f"torchiso: compiled the fused cost kernel {name} in {dt:.1f} s (cached for next runs)",
              file=sys.stderr)
