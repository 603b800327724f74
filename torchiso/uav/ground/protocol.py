"""What every ground of a scenario offers: the data a scenario holds (:class:`Ground`) and its
surface on a device (:class:`Surface`), which the cost, the encoding, the checks and the export
evaluate. The paper's analytic terrain (eqs. 1-3) and elevation grids both implement them; code
outside this package asks these members, never the terrain's kind.

The fused threat pass of the cost (``docs/MODEL.md``, "Cost, eqs. (4)-(12)") computes the
offsets of its samples to the cones' peaks once; a surface whose eq. (2) stands on the same peaks
takes them (:meth:`Surface.share_cone_offsets`), any other ignores them. A surface may offer
``kernel_ground()``, its numbers for the fused CPU kernel (:mod:`torchiso.uav.fused`), not part
of the protocol: one without it is evaluated by torch.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch
from torch import Tensor

__all__ = ["Ground", "GroundError", "RasterError", "Surface"]


class GroundError(ValueError):
    """A ground that cannot serve a planning space, or invalid ground data; one line naming the
    field (or the file) and the value."""


class RasterError(GroundError):
    """Invalid elevation data; the message is one line naming the file and the problem."""


@runtime_checkable
class Surface(Protocol):
    """A ground on one device and dtype. Heights in metres; ``x_m, y_m`` broadcastable tensors."""

    device: torch.device
    dtype: torch.dtype
    #: The lowest ground, metres: a grid's lowest height; 0 (the datum) for the analytic terrain,
    #: whose ripple dips at most 2.4 m below it. Where the drawings of zones start.
    lowest_m: float

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor: ...

    @property
    def cone_peaks(self) -> tuple[Tensor, Tensor]:
        """The peaks the threat cones of eqs. (9)-(10) stand on: heights ``(K,)`` and centres
        ``(K, 2)`` in metres; ``K = 0`` where the ground has none (elevation data)."""
        ...

    def share_cone_offsets(self, dx_m: Tensor, dy_m: Tensor) -> tuple[Tensor | None, Tensor | None]:
        """Given the offsets ``(K, ...)`` of points to :attr:`cone_peaks`' centres, what this
        ground computes from them for the cones and for itself: ``(squared horizontal distances
        (K, ...) m^2, its peak part at the points (...) m)``, each None where it has none. The
        offsets may be overwritten."""
        ...

    def sample_height(self, x_m: Tensor, y_m: Tensor, peaks_m: Tensor | None) -> Tensor:
        """:meth:`height`, reusing the peak part ``peaks_m`` from :meth:`share_cone_offsets`
        (None: computed here). May run in place on temporaries (not on ``x_m``, ``y_m``)."""
        ...

    def depth_below(self, x_m: Tensor, y_m: Tensor, z_m: Tensor, margin_m: float,
                    peaks_m: Tensor | None) -> Tensor:
        """How far each point ``(x_m, y_m, z_m)`` (one shape) lies below ``margin_m`` above the
        ground, 0 at or above it: ``relu(height + margin_m - z_m)``, bit for bit, metres. The
        collision term's query; a surface may skip what cannot change it. ``peaks_m`` as in
        :meth:`sample_height`, and may be overwritten."""
        ...


@runtime_checkable
class Ground(Protocol):
    """The ground as a scenario holds it: plain data, compared by value, no device."""

    def surface(self, device: torch.device | str | None = None,
                dtype: torch.dtype = torch.float32) -> Surface: ...

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Heights on the inputs' device and dtype (one-off use)."""
        ...

    def height_at(self, x_m: float, y_m: float) -> float:
        """The height at one point, in float64 on the host (checks and their messages)."""
        ...

    @property
    def cone_peaks(self) -> tuple[Any, ...]:
        """The :class:`~torchiso.uav.ground.analytic.Peak` s the threat cones stand on (none over
        elevation data, where threats are declared as zones)."""
        ...

    @property
    def area_m(self) -> tuple[float, float, float, float] | None:
        """The local ``(west, south, east, north)`` the ground covers; ``None``: everywhere."""
        ...

    @property
    def highest_m(self) -> float | None:
        """The highest ground in metres where it is known from data; ``None`` for a formula."""
        ...

    @property
    def ends_above_ground(self) -> bool:
        """Starts and targets must lie ``clearance_m`` above this ground (elevation data); False
        where they may stand on it (the paper's cases start at ``z = 0`` on eq. (1)'s ripple)."""
        ...

    def validate(self, low_m: tuple[float, ...], high_m: tuple[float, ...], *,
                 clearance_m: float = 0.0) -> None:
        """Raise a one-line :class:`GroundError` naming the ``terrain.`` field (or ``space``) when
        this ground cannot serve the planning space ``[low_m, high_m]`` with ``clearance_m``
        below its ceiling."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The scenario file's ``[terrain]`` table."""
        ...
