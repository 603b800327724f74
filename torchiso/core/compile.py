"""Optional ``torch.compile`` of hot functions, with a fallback to eager execution; what it costs.

Compilation fuses the many small element-wise kernels of the cost evaluation. It needs a working
Inductor backend (a C++ compiler on the CPU, Triton on CUDA); where it fails, the first call warns
once and the function runs eagerly from then on, with the same results. Its price, measured in
``experiments/speed/compile_cost.md``: time once per process (:func:`use_persistent_cache` keeps
Inductor's compiled graphs in a per-user cache directory; :class:`CompileStats` records the
seconds and whether the cache was warm), and other float bits (values differ from eager at
rounding level, so the plan found can differ; a compiled run repeats itself bit for bit). A run
repays it only when it evaluates enough candidates: :func:`repays_compile`, with the break-even
:data:`BREAK_EVEN_EVALUATIONS`.

Key choice: a failed compilation falls back to eager execution instead of stopping the run. The
caches and the measurements: docs/MODEL.md, "Co-evolution planner", "Compiled path".
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

# Break-even of the compiled co-evolution fitness, in candidate evaluations (population x
# generations x UAVs): the warm-cache compile time of case 3 over the seconds compiling saves per
# evaluation at 2000 per UAV. Two runs on a loaded 2-core CPU (one thread,
# experiments/speed/compile_cost.md) gave 14-17 s / 1.2-4.0e-5 s = 0.43-1.2e6; a cold cache
# (109-111 s there) needs 2.8-8.8e6. Below it no run repays even a warm cache.
BREAK_EVEN_EVALUATIONS = 1_000_000


def repays_compile(evaluations: int, break_even: int = BREAK_EVEN_EVALUATIONS) -> bool:
    """Whether a run of ``evaluations`` candidate evaluations can repay a compilation."""
    return evaluations >= break_even


def use_persistent_cache() -> Path:
    """Point Inductor's on-disk caches (``TORCHINDUCTOR_CACHE_DIR``) at a per-user directory that
    survives reboots, ``$XDG_CACHE_HOME/torchiso/inductor`` (default
    ``~/.cache/torchiso/inductor``), unless ``TORCHINDUCTOR_CACHE_DIR`` is already set or that
    directory cannot be made (then torch's default stays, ``<tempdir>/torchinductor_<user>``).
    Returns the directory in use. Entries are keyed by the torch version, the code and the
    configuration, so a shared directory never serves a stale graph."""
    given = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
    if given:
        return Path(given)
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    try:
        base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
        directory = base / "torchiso" / "inductor"
        directory.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError):  # no home, or not writable: torch's default
        from torch._inductor.runtime.cache_dir_utils import default_cache_dir

        return Path(default_cache_dir())
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(directory)
    return directory


def _counters() -> dict[str, int]:
    """torch's process-wide compile counters that :class:`CompileStats` follows (empty where
    this torch lacks them: then no compilation is seen)."""
    try:
        from torch._dynamo.utils import counters
    except ImportError:
        return {}
    # graphs made, not frames looked at: a frame dynamo only visits (a finalizer the garbage
    # collector runs during a compile, say) is no compiled graph
    return {"frames": counters["stats"]["unique_graphs"],
            "hits": counters["inductor"]["fxgraph_cache_hit"],
            "misses": counters["inductor"]["fxgraph_cache_miss"]}


@dataclasses.dataclass
class CompileStats:
    """What compiling a function cost: ``seconds`` of wall time of the calls that compiled (each
    with its one evaluation), ``graphs`` compiled, and the FX graph cache's hits and misses."""

    seconds: float = 0.0
    graphs: int = 0
    cache_hits: int = 0
    cache_misses: int = 0

    @property
    def cache(self) -> str:
        """``warm`` (every graph from the cache), ``cold`` (none), ``partly warm``, or ``off``."""
        if self.cache_hits and self.cache_misses:
            return "partly warm"
        return "warm" if self.cache_hits else "cold" if self.cache_misses else "off"

    def summary(self, what: str = "the fitness") -> str:
        return f"compiled {what} in {self.seconds:.1f} s (cache: {self.cache})"


def maybe_compile(fn: F, enabled: bool, **options: Any) -> F:
    """``torch.compile(fn)`` when ``enabled`` (falling back to ``fn`` with a warning), else ``fn``.

    The compiled function's :class:`CompileStats` is its ``compile_stats`` attribute."""
    if not enabled:
        return fn
    import torch

    try:
        compiled = torch.compile(fn, **options)
    except Exception as exc:  # noqa: BLE001 - any failure means: run eagerly
        warnings.warn(f"torch.compile unavailable ({exc!s:.200}); running eagerly",
                      RuntimeWarning, stacklevel=2)
        return fn
    state = {"fn": compiled}
    stats = CompileStats()

    @functools.wraps(fn)
    def call(*args: Any, **kwargs: Any) -> Any:
        if state["fn"] is fn:
            return fn(*args, **kwargs)
        before, start = _counters(), time.perf_counter()
        try:
            out = state["fn"](*args, **kwargs)
        except Exception as exc:  # noqa: BLE001
            warnings.warn(f"torch.compile failed ({type(exc).__name__}: {exc!s:.200}); "
                          "running eagerly", RuntimeWarning, stacklevel=2)
            state["fn"] = fn
            return fn(*args, **kwargs)
        after = _counters()
        if after.get("frames", 0) > before.get("frames", 0):  # this call compiled
            stats.seconds += time.perf_counter() - start
            stats.graphs += after["frames"] - before["frames"]
            stats.cache_hits += after["hits"] - before["hits"]
            stats.cache_misses += after["misses"] - before["misses"]
        return out

    call.compile_stats = stats  # type: ignore[attr-defined]
    return call  # type: ignore[return-value]
