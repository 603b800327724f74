"""What the fleet knows at an instant of a mission: the scenario it took off with, the zones it
has learned of since, the targets as last reported and the steady wind.

:meth:`World.scenario` builds the one :class:`~torchiso.uav.scenario.Scenario` a re-plan plans
in: the UAVs that remain, each starting where the re-plan begins (its lead point), toward its
target, under every zone known, each envelope holding against the wind known (a UAV without an
envelope, the paper's vehicle, plans in calm air as it always does). It is built in one step, so
that a launch site a new zone now covers, left behind long ago, is not refused.
docs/MODEL.md, "Closed-loop missions".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from ..flight.wind import steady_wind
from ..scenario import Scenario
from ..vehicle import Envelope
from ..zones import Zone

__all__ = ["World"]


@dataclass(frozen=True)
class World:
    """``base`` the scenario flown; ``zones`` learned since (threats and no-fly); ``targets``
    per UAV of ``base`` (metres); ``wind`` ``(speed_mps, from_deg)`` known, or None (each
    envelope's own)."""

    base: Scenario
    zones: tuple[Zone, ...] = ()
    targets: tuple[tuple[float, float, float], ...] = ()
    wind: tuple[float, float] | None = None

    @classmethod
    def of(cls, base: Scenario) -> World:
        return cls(base, (), tuple(tuple(u.target) for u in base.uavs), None)  # type: ignore[misc]

    @property
    def all_zones(self) -> tuple[Zone, ...]:
        return self.base.zones + self.zones

    @property
    def no_fly_zones(self) -> tuple[Zone, ...]:
        return tuple(z for z in self.all_zones if z.kind == "no_fly")

    def wind_mps(self) -> tuple[float, float]:
        """The steady wind ``(east, north)`` m/s the fleet flies in as known (default: the first
        envelope's, else calm)."""
        if self.wind is not None:
            return steady_wind(*self.wind)
        env = next((u.vehicle for u in self.base.uavs if u.vehicle is not None), None)
        return (0.0, 0.0) if env is None else tuple(float(v) for v in env.wind_mps)  # type: ignore[return-value]

    def envelope(self, u: int) -> Envelope | None:
        """UAV ``u``'s envelope holding against the wind known."""
        env = self.base.uavs[u].vehicle
        if env is not None and self.wind is not None:
            env = dataclasses.replace(env, wind_speed_mps=self.wind[0], wind_from_deg=self.wind[1])
        return env

    def scenario(self, uavs: Sequence[int], starts: torch.Tensor) -> Scenario:
        """The scenario of ``uavs`` starting at ``starts (U, 3)`` (module docstring)."""
        fleet = []
        for u, s in zip(uavs, starts.tolist(), strict=True):
            fleet.append(dataclasses.replace(self.base.uavs[u], start=tuple(float(v) for v in s),
                                             target=self.targets[u], vehicle=self.envelope(u)))
        return dataclasses.replace(self.base, uavs=tuple(fleet), zones=self.all_zones,
                                   name=f"{self.base.name} (re-plan)")
