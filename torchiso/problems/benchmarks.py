"""Benchmark functions of paper Table 1, batched: ``(*batch, N, D) -> (*batch, N)``.

f1 sphere ``[-100, 100]``, f2 Schwefel 2.22 ``[-10, 10]``, f3 Rastrigin ``[-5.12, 5.12]``, f4
Griewank ``[-600, 600]``, all with minimum 0 at the origin, D = 30 in the paper.

GWO-family updates (``C * leader - X``) and ISO's multiplicative Lévy step (``X ⊕ Levy``) are drawn
towards the origin, so a study on origin-centred functions alone flatters them. :func:`shifted`
moves the optimum to a seeded random point ``o`` inside the central 80% of the range:
``f_o(x) = f(x - o)``; the minimum stays 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

Fn = Callable[[torch.Tensor], torch.Tensor]


def sphere(x: torch.Tensor) -> torch.Tensor:
    return (x * x).sum(-1)


def schwefel_2_22(x: torch.Tensor) -> torch.Tensor:
    a = x.abs()
    return a.sum(-1) + a.prod(-1)


def rastrigin(x: torch.Tensor) -> torch.Tensor:
    return (x * x - 10.0 * torch.cos(2.0 * math.pi * x) + 10.0).sum(-1)


def griewank(x: torch.Tensor) -> torch.Tensor:
    i = torch.arange(1, x.shape[-1] + 1, device=x.device, dtype=x.dtype)
    return (x * x).sum(-1) / 4000.0 - torch.cos(x / i.sqrt()).prod(-1) + 1.0


@dataclass(frozen=True)
class Benchmark:
    """A Table 1 function with its search range and dimension."""

    name: str
    title: str
    fn: Fn
    low: float
    high: float
    dim: int = 30
    f_min: float = 0.0

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self.fn(x)


FUNCTIONS: dict[str, Benchmark] = {
    "f1": Benchmark("f1", "sphere", sphere, -100.0, 100.0),
    "f2": Benchmark("f2", "Schwefel 2.22", schwefel_2_22, -10.0, 10.0),
    "f3": Benchmark("f3", "Rastrigin", rastrigin, -5.12, 5.12),
    "f4": Benchmark("f4", "Griewank", griewank, -600.0, 600.0),
}


def get_function(name: str) -> Benchmark:
    try:
        return FUNCTIONS[name.lower()]
    except (KeyError, AttributeError):
        known = ", ".join(FUNCTIONS)
        raise ValueError(f"unknown function {name!r} (known: {known})") from None


def shift_vector(
    bench: Benchmark, dim: int, seed: int, *, device=None, dtype=None
) -> torch.Tensor:
    """Seeded optimum ``o (D,)`` of the shifted variant, uniform in the central 80% of the range."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(dim, generator=g, dtype=torch.float64)
    half = 0.4 * (bench.high - bench.low)
    centre = 0.5 * (bench.high + bench.low)
    return (centre + (2.0 * u - 1.0) * half).to(device=device, dtype=dtype)


def shifted(bench: Benchmark, offset: torch.Tensor) -> Fn:
    """``x -> bench(x - offset)``: the same function with its optimum at ``offset (D,)``."""
    def fn(x: torch.Tensor) -> torch.Tensor:
        return bench.fn(x - offset.to(device=x.device, dtype=x.dtype))

    return fn
