"""The fleet at one instant of a mission, read off the flight simulation.

A :class:`FleetState` holds, for the UAVs still flying (``uavs``: their numbers in the scenario,
0-based), the aircraft's position ``(U, 3)`` metres, air heading and path angle (rad), airspeed
and ground velocity, the waypoints of the current plan already passed (the leg flown: points
``0 .. passed`` lie behind) and the mission time elapsed. A re-plan starts from it
(:mod:`.replan`); the simulation continues from :attr:`FleetState.start` (the
:class:`~torchiso.uav.flight.simulate.Start` of the first wind draw). Heading from east,
counter-clockwise, as in :mod:`torchiso.uav.flight.pointmass`. docs/MODEL.md, "Closed-loop missions".
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from ..flight.pointmass import State
from ..flight.simulate import Start

__all__ = ["FleetState"]


@dataclass(frozen=True)
class FleetState:
    """The flying UAVs ``uavs`` at ``time_s`` (see the module docstring); ``start`` ``(1, U)``."""

    time_s: float
    uavs: tuple[int, ...]
    start: Start

    @classmethod
    def of(cls, time_s: float, uavs: tuple[int, ...], start: Start) -> FleetState:
        """The first draw of ``start`` (a flight's :attr:`~FlightResult.end`), detached."""
        return cls(float(time_s), tuple(uavs),
                   Start(State(*(t[:1].detach().clone() for t in start.state)),
                         start.leg[:1].clone(), start.integral_mps[:1].clone()))

    @property
    def position_m(self) -> Tensor:
        """``(U, 3)`` metres."""
        return self.start.state.position_m[0]

    @property
    def heading_rad(self) -> Tensor:
        return self.start.state.heading_rad[0]

    @property
    def gamma_rad(self) -> Tensor:
        return self.start.state.gamma_rad[0]

    @property
    def airspeed_mps(self) -> Tensor:
        return self.start.state.airspeed_mps[0]

    @property
    def passed(self) -> Tensor:
        """``(U,)`` the leg each flies: the waypoints ``0 .. passed`` of its plan lie behind it."""
        return self.start.leg[0]

    def ground_velocity(self, wind_mps: Tensor) -> Tensor:
        """``(U, 3)`` m/s in the steady wind ``(2,)`` or ``(U, 2)``."""
        air = self.start.state.air_velocity()[0]
        w = torch.as_tensor(wind_mps, dtype=air.dtype, device=air.device).expand(len(self.uavs), 2)
        return air + torch.cat([w, w.new_zeros(len(self.uavs), 1)], -1)

    def select(self, keep: list[int]) -> FleetState:
        """The state of the UAVs at positions ``keep`` of :attr:`uavs`."""
        idx = torch.as_tensor(keep, dtype=torch.long)

        def pick(t: Tensor) -> Tensor:
            return t[:, idx.to(t.device)]

        st = self.start
        return FleetState(self.time_s, tuple(self.uavs[i] for i in keep),
                          Start(State(*(pick(t) for t in st.state)), pick(st.leg), pick(st.integral_mps)))

    def to_dict(self) -> dict:
        """Plain tensors (checkpoints)."""
        st = self.start
        return {"time_s": self.time_s, "uavs": list(self.uavs), "state": [t.clone() for t in st.state],
                "leg": st.leg.clone(), "integral_mps": st.integral_mps.clone()}

    @classmethod
    def from_dict(cls, d: dict) -> FleetState:
        return cls(float(d["time_s"]), tuple(int(u) for u in d["uavs"]),
                   Start(State(*d["state"]), d["leg"], d["integral_mps"]))
