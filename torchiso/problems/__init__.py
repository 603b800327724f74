"""Problems: what an optimizer minimises. A problem is a box and a batched objective
``(*batch, N, D) -> (*batch, N)`` (:class:`Problem`, what :func:`torchiso.minimize` takes); a
problem made of parts optimised together is a :class:`~.cooperative.CooperativeProblem` (what the
co-evolution loop takes); the benchmark functions of paper Table 1 are in :mod:`.benchmarks`. The
UAV planning problem lives with its application, in :mod:`torchiso.uav.problem`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from torch import Tensor

from .benchmarks import FUNCTIONS, Benchmark, get_function
from .cooperative import CooperativeProblem


@runtime_checkable
class Problem(Protocol):
    """A box ``lower, upper (*batch, D)`` and an objective on populations inside it,
    ``(*batch, N, D) -> (*batch, N)``."""

    def bounds(self) -> tuple[Tensor, Tensor]: ...

    def objective(self, x: Tensor) -> Tensor: ...


__all__ = ["FUNCTIONS", "Benchmark", "CooperativeProblem", "Problem", "get_function"]
