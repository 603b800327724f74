"""What every ground of a scenario offers: the data a scenario holds (:class:`Ground`) and its
surface on a device (:class:`Surface`), which the cost, the encoding, the checks and the export
evaluate. The paper's analytic terrain (eqs. 1-3) and elevation grids both implement them; code
outside this package asks these members, never the terrain's kind.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch
from torch import Tensor


@runtime_checkable
class Surface(Protocol):
    """A ground on one device and dtype. Heights in metres; ``x_m, y_m`` broadcastable tensors."""

    device: torch.device
    dtype: torch.dtype

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor: ...

    @property
    def cone_peaks(self) -> tuple[Tensor, Tensor]:
        """The peaks the threat cones of eqs. (9)-(10) stand on: heights ``(K,)`` and centres
        ``(K, 2)`` in metres; ``K = 0`` where the ground has none (elevation data)."""
        ...


@runtime_checkable
class Ground(Protocol):
    """The ground as a scenario holds it: plain data, compared by value, no device."""

    def surface(self, device: torch.device | str | None = None,
                dtype: torch.dtype = torch.float32) -> Surface: ...

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Heights on the inputs' device and dtype (one-off use)."""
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

    def validate(self, low_m: tuple[float, ...], high_m: tuple[float, ...]) -> None:
        """Raise a one-line ``ValueError`` naming the ``terrain.`` field when this ground cannot
        serve the planning space ``[low_m, high_m]``."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The scenario file's ``[terrain]`` table."""
        ...
