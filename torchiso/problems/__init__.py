"""Problems: what an optimizer minimises. A problem is a box and a batched objective
``(*batch, N, D) -> (*batch, N)`` (:class:`Problem`); the benchmark functions of paper Table 1 are in
:mod:`.benchmarks`. The UAV planning problem lives with its application, in
:mod:`torchiso.uav.problem`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from torch import Tensor

from .benchmarks import FUNCTIONS, Benchmark, get_function


@runtime_checkable
class Problem(Protocol):
    """A box ``lower, upper (*batch, D)`` and an objective on populations inside it."""

    def bounds(self) -> tuple[Tensor, Tensor]: ...

    def objective(self, x: Tensor) -> Tensor: ...


__all__ = ["FUNCTIONS", "Benchmark", "Problem", "get_function"]
