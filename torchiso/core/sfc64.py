"""NumPy's SFC64 words, made by a numba loop where numba is installed (the same words, faster).

:class:`Stream` is the generator of one block of a draw of :mod:`.random`: seeded as
``np.random.SFC64(SeedSequence(seed, spawn_key=(block,)))`` is (NumPy's way to independent
streams), it makes that generator's raw 64-bit words (``random_raw``) and fills float32/float64
``U[0, 1)`` numbers straight from them, converted as :mod:`.random`
converts (the low 24 or 53 bits of a number, exactly, times a power of 2). The words are Chris
Doty-Humphrey's SFC64 step, as NumPy's C code writes it; NumPy calls that step through a function
pointer, one word at a time (2.7 ns a word on the 2-core test machine), where the loop here runs
at the step's own latency (1.5 ns) and converts in the same pass (0.64 ns a float32 number, words
included). Without numba every method is NumPy's own. ``docs/MODEL.md``, "Fast draws".
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from .optional import importable

__all__ = ["Stream", "fast"]

_state: dict[str, Any] = {}


def fast() -> Any:
    """The numba loops (compiled on first use, cached on disk), or None without numba."""
    if "kernels" not in _state:
        _state["kernels"] = None
        if importable("numba"):
            from . import sfc64_kernels

            _state["kernels"] = sfc64_kernels
    return _state["kernels"]


class Stream:
    """The words of block ``block`` of the draw seeded with ``seed``: those of
    ``np.random.SFC64(np.random.SeedSequence(seed, spawn_key=(block,)))``, by numba where it is
    installed."""

    def __init__(self, seed: int, block: int) -> None:
        self._numpy = np.random.SFC64(np.random.SeedSequence(seed, spawn_key=(block,)))
        self._fast = fast()
        if self._fast is not None:
            self._words = np.array(self._numpy.state["state"]["state"], dtype=np.uint64)

    def raw(self, n: int) -> np.ndarray:
        """The next ``n`` words, ``uint64``."""
        if self._fast is None:
            return self._numpy.random_raw(n)
        out = np.empty(n, np.uint64)
        self._fast.words(self._words, out)
        return out

    def unit_ranges(self, n: int, ranges: list[tuple[int, int]], out: torch.Tensor) -> bool:
        """Of the next ``n`` numbers (their words), the ``U[0, 1)`` numbers at the sorted, disjoint
        ``ranges`` ``[lo, hi)`` into the contiguous 1-d ``out``, in order (the words of all ``n``
        made); False (nothing made) without numba."""
        if self._fast is None:
            return False
        bounds = np.asarray(ranges, dtype=np.int64).reshape(-1, 2)
        per_word = 2 if out.dtype == torch.float32 else 1
        self._fast.unit_ranges(self._words, n, per_word, np.ascontiguousarray(bounds[:, 0]),
                               np.ascontiguousarray(bounds[:, 1]), out.numpy())
        return True

    def unit(self, out: torch.Tensor) -> bool:
        """Fill the contiguous 1-d CPU ``out`` (float32: two numbers a word; float64: one) with
        ``U[0, 1)`` from the next words; False (nothing made) without numba."""
        if self._fast is None:
            return False
        fill = self._fast.unit32 if out.dtype == torch.float32 else self._fast.unit64
        fill(self._words, out.numpy())
        return True
