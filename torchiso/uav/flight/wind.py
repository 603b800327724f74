"""The wind the simulation flies in: a steady wind plus gusts, one draw per batch row.

Gusts are a first-order Gauss-Markov process per axis (east, north, up), the first-order part of
the Dryden model: over a step ``dt`` flown at airspeed ``v`` through a gust of length scale ``L``,
``u_{n+1} = a u_n + sigma sqrt(1 - a^2) xi``, ``a = exp(-v dt / L)``, ``xi ~ N(0, 1)``; started
from its stationary law ``N(0, sigma^2)``, so the gust's standard deviation is ``sigma`` at every
step and its correlation time ``L / v``. The scales are MIL-F-8785C's low-altitude ones near
150 m above the ground: :data:`LENGTH_SCALE_M` (horizontal ``L_u = L_v``, vertical ``L_w``), the
vertical intensity :data:`VERTICAL_SHARE` of the horizontal one. Every draw and UAV has its own
gusts, from one ``torch.Generator`` on the simulation's device: same seed, same gusts.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor

__all__ = ["LENGTH_SCALE_M", "VERTICAL_SHARE", "Gusts", "steady_wind"]

#: Length scales ``(L_u, L_v, L_w)``, metres.
LENGTH_SCALE_M = (300.0, 300.0, 150.0)
#: ``sigma_w / sigma_u`` near the ground (MIL-F-8785C, low altitude: ``sigma_w = 0.1 W_20`` against
#: ``sigma_u`` about ``0.1 W_20 / (0.177 + 0.000823 h)^0.4``, about 0.6 at 150 m).
VERTICAL_SHARE = 0.6


def steady_wind(speed_mps: float, from_deg: float) -> tuple[float, float]:
    """The air's velocity ``(east, north)`` m/s of a wind of ``speed_mps`` blowing from the
    bearing ``from_deg`` (degrees clockwise from north, as a forecast gives it)."""
    frm = math.radians(from_deg)
    return (-speed_mps * math.sin(frm), -speed_mps * math.cos(frm))


class Gusts(NamedTuple):
    """Gust state ``(K, U, 3)`` m/s and the horizontal intensity ``sigma_mps`` (0: none)."""

    value_mps: Tensor
    sigma_mps: float

    @classmethod
    def start(cls, shape: tuple[int, int], sigma_mps: float, generator: torch.Generator | None,
              device: torch.device | str, dtype: torch.dtype) -> Gusts:
        if sigma_mps == 0:
            return cls(torch.zeros(*shape, 3, device=device, dtype=dtype), 0.0)
        xi = torch.randn(*shape, 3, generator=generator, device=device, dtype=dtype)
        return cls(xi * _sigma(xi, sigma_mps), float(sigma_mps))

    def advance(self, airspeed_mps: Tensor, dt_s: float, generator: torch.Generator | None) -> Gusts:
        """The gusts one step later, at the airspeeds ``(K, U)`` flown through them."""
        if self.sigma_mps == 0:
            return self
        scale = self.value_mps.new_tensor(LENGTH_SCALE_M)
        a = torch.exp(-(airspeed_mps.clamp(min=1.0) * dt_s).unsqueeze(-1) / scale)
        xi = torch.randn(self.value_mps.shape, generator=generator, device=self.value_mps.device,
                         dtype=self.value_mps.dtype)
        sigma = _sigma(xi, self.sigma_mps)
        return Gusts(a * self.value_mps + sigma * torch.sqrt(1.0 - a * a) * xi, self.sigma_mps)


def _sigma(like: Tensor, sigma_mps: float) -> Tensor:
    """The intensities ``(3,)`` per axis."""
    return like.new_tensor([sigma_mps, sigma_mps, VERTICAL_SHARE * sigma_mps])
