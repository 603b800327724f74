"""The cooperation of the fleet in time, eqs. (11)-(12): arrival windows and ``J_coop``.

UAV ``u`` flying its length ``L_u`` (metres) at a constant speed in ``[v_min, v_max]`` arrives
in ``T_u = [L_u / v_max, L_u / v_min]`` (seconds, eq. 11). The fleet's common arrival times are
the intersection of all windows, ``T_inter = max(0, min_u L_u / v_min - max_u L_u / v_max)``,
and ``T_min = min_u |T_u|`` is the narrowest window. Eq. (12) is garbled in the paper; it is
read as ``J_coop = clamp(1 - 3 T_inter / T_min, 0, 1)``: 1 without a common arrival time, 0 with
an overlap of a third of the narrowest window, continuous in between (``docs/MODEL.md``, "Cost,
eqs. (4)-(12)").

Only this term couples the UAVs, and it reads only their lengths: the co-evolution fitness
(:func:`~torchiso.uav.cost.fleet.fleet_totals`) combines the windows of one individual with
those of the other UAVs' representatives from these functions.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["coop_cost", "coop_from_windows", "time_windows"]


def time_windows(lengths: Tensor, v_min: float, v_max: float) -> tuple[Tensor, Tensor]:
    """Eq. (11): ``[L / v_max, L / v_min]`` (seconds) for lengths ``L`` (metres)."""
    return lengths / v_max, lengths / v_min


def coop_from_windows(t_lo: Tensor, t_hi: Tensor, t_min: Tensor) -> Tensor:
    """Eq. (12) on the fleet intersection ``[t_lo, t_hi]`` and narrowest width ``t_min``."""
    inter = (t_hi - t_lo).clamp(min=0.0)
    return (1.0 - 3.0 * inter / t_min.clamp(min=torch.finfo(t_min.dtype).tiny)).clamp(0.0, 1.0)


def coop_cost(lengths: Tensor, v_min: float, v_max: float) -> tuple[Tensor, Tensor, Tensor]:
    """Eqs. (11)-(12) for a fleet, ``lengths (*batch, U)`` -> ``(coop, t_lo, t_hi)`` each
    ``(*batch,)``; ``[t_lo, t_hi]`` is the intersection of the windows (empty if
    ``t_lo > t_hi``)."""
    lo, hi = time_windows(lengths, v_min, v_max)
    t_lo, t_hi = lo.amax(-1), hi.amin(-1)
    t_min = lengths.amin(-1) * (1.0 / v_min - 1.0 / v_max)
    return coop_from_windows(t_lo, t_hi, t_min), t_lo, t_hi

