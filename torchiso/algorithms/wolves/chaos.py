"""The ten one-dimensional chaotic maps of Kohli & Arora 2018 (CGWO), vectorized over tensors.

The table is the one of the chaotic-metaheuristics literature that Kohli & Arora reproduce
(Saremi, Mirjalili & Lewis 2014; Mirjalili & Gandomi 2017): Chebyshev, circle, Gauss/mouse,
iterative, logistic, piecewise, sine, Singer, sinusoidal and tent, with its constants and the
initial point ``x0 = 0.7`` used for every map. Each map is ``fn(x, k) -> x_next`` on a tensor of
any shape; only Chebyshev uses the step index ``k``. :meth:`ChaoticMap.unit` maps a map's range
linearly onto ``[0, 1]``.

Key choice: every output is clamped into the map's range, so round-off cannot push an orbit out of
it; the table's misprinted Gauss/mouse map is read as ``mod(1 / x_k, 1)``. The formulas, constants
and ranges of the ten maps, and the orbits that degenerate in floating point: docs/MODEL.md,
"CGWO", "The ten chaotic maps".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

MapFn = Callable[[torch.Tensor, int], torch.Tensor]


def chebyshev(x: torch.Tensor, k: int) -> torch.Tensor:
    return torch.cos(k * torch.arccos(x.clamp(-1.0, 1.0)))


def circle(x: torch.Tensor, k: int, a: float = 0.5, b: float = 0.2) -> torch.Tensor:
    return torch.remainder(x + b - (a / (2.0 * math.pi)) * torch.sin(2.0 * math.pi * x), 1.0)


def gauss(x: torch.Tensor, k: int) -> torch.Tensor:
    zero = x == 0
    safe = torch.where(zero, torch.ones_like(x), x)
    return torch.where(zero, torch.ones_like(x), torch.remainder(1.0 / safe, 1.0))


def iterative(x: torch.Tensor, k: int, a: float = 0.7) -> torch.Tensor:
    zero = x == 0
    safe = torch.where(zero, torch.ones_like(x), x)
    return torch.where(zero, torch.zeros_like(x), torch.sin(a * math.pi / safe))


def logistic(x: torch.Tensor, k: int, a: float = 4.0) -> torch.Tensor:
    return a * x * (1.0 - x)


def piecewise(x: torch.Tensor, k: int, p: float = 0.4) -> torch.Tensor:
    return torch.where(
        x < p,
        x / p,
        torch.where(
            x < 0.5,
            (x - p) / (0.5 - p),
            torch.where(x < 1.0 - p, (1.0 - p - x) / (0.5 - p), (1.0 - x) / p),
        ),
    )


def sine(x: torch.Tensor, k: int, a: float = 4.0) -> torch.Tensor:
    return (a / 4.0) * torch.sin(math.pi * x)


def singer(x: torch.Tensor, k: int, mu: float = 1.07) -> torch.Tensor:
    return mu * (7.86 * x - 23.31 * x**2 + 28.75 * x**3 - 13.302875 * x**4)


def sinusoidal(x: torch.Tensor, k: int, a: float = 2.3) -> torch.Tensor:
    return a * x * x * torch.sin(math.pi * x)


def tent(x: torch.Tensor, k: int) -> torch.Tensor:
    return torch.where(x < 0.7, x / 0.7, (10.0 / 3.0) * (1.0 - x))


@dataclass(frozen=True)
class ChaoticMap:
    """A map with the interval its orbits live in."""

    name: str
    fn: MapFn
    low: float
    high: float

    def step(self, x: torch.Tensor, k: int) -> torch.Tensor:
        """``x_{k+1}`` from ``x_k``, clamped into ``[low, high]``."""
        return self.fn(x, k).clamp(self.low, self.high)

    def unit(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` mapped linearly from ``[low, high]`` onto ``[0, 1]``."""
        return (x - self.low) / (self.high - self.low)


MAPS: dict[str, ChaoticMap] = {
    m.name: m
    for m in (
        ChaoticMap("chebyshev", chebyshev, -1.0, 1.0),
        ChaoticMap("circle", circle, 0.0, 1.0),
        ChaoticMap("gauss", gauss, 0.0, 1.0),
        ChaoticMap("iterative", iterative, -1.0, 1.0),
        ChaoticMap("logistic", logistic, 0.0, 1.0),
        ChaoticMap("piecewise", piecewise, 0.0, 1.0),
        ChaoticMap("sine", sine, 0.0, 1.0),
        ChaoticMap("singer", singer, 0.0, 1.0),
        ChaoticMap("sinusoidal", sinusoidal, 0.0, 1.0),
        ChaoticMap("tent", tent, 0.0, 1.0),
    )
}


def get_map(name: str) -> ChaoticMap:
    try:
        return MAPS[name.lower()]
    except (KeyError, AttributeError):
        raise ValueError(f"unknown chaotic map {name!r} (known: {', '.join(MAPS)})") from None


def orbit(name: str, x0: torch.Tensor | float, steps: int) -> torch.Tensor:
    """``x_1 .. x_steps`` of a map from ``x0``, stacked on a new leading dimension."""
    m = get_map(name)
    x = torch.as_tensor(x0, dtype=torch.get_default_dtype()) if not isinstance(
        x0, torch.Tensor) else x0
    out = []
    for k in range(1, steps + 1):
        x = m.step(x, k)
        out.append(x)
    return torch.stack(out)
