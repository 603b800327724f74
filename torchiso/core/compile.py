"""Optional ``torch.compile`` of hot functions, with a fallback to eager execution.

Compilation fuses the many small element-wise kernels of the cost evaluation (on this 2-core CPU
the co-evolution fitness runs about 3x faster compiled; see ``experiments/speed/run.py``). It
needs a working Inductor backend (a C++ compiler on the CPU, Triton on CUDA); where it fails, the
first call warns once and the function runs eagerly from then on, with the same results.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


def maybe_compile(fn: F, enabled: bool, **options: Any) -> F:
    """``torch.compile(fn)`` when ``enabled`` (falling back to ``fn`` with a warning), else ``fn``."""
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

    @functools.wraps(fn)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return state["fn"](*args, **kwargs)
        except Exception as exc:  # noqa: BLE001
            if state["fn"] is fn:
                raise
            warnings.warn(f"torch.compile failed ({type(exc).__name__}: {exc!s:.200}); "
                          "running eagerly", RuntimeWarning, stacklevel=2)
            state["fn"] = fn
            return fn(*args, **kwargs)

    return call  # type: ignore[return-value]
