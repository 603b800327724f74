"""Constraints by penalty: what a colliding or trespassing path pays on top of eq. (4).

Not terms of the paper's eq. (4): "collision with the mountain must be avoided" (§1.2) and the
no-fly zones are constraints, charged as a penalty on a depth (metres, summed over the samples of
eq. 8 and the free waypoints) so that every violating path ranks below every clear one and a
deeper violation below a shallower one, which guides the swarm out. The shipped penalty is a
step of ``COLLISION_STEP`` plus ``depth / COLLISION_SCALE_M``; the smooth one, for gradients, is
continuous (``docs/MODEL.md``, "Cost, eqs. (4)-(12)" and "Gradients and the smooth cost").
"""

from __future__ import annotations

from torch import Tensor

__all__ = [
    "COLLISION_SCALE_M",
    "COLLISION_STEP",
    "NO_FLY_MARGIN_M",
    "SMOOTH_MARGIN_M",
    "SMOOTH_SCALE_M",
    "collision_penalty",
    "smooth_collision_penalty",
]

COLLISION_STEP = 1.0
COLLISION_SCALE_M = 1000.0
#: The smooth cost for gradients (``smooth=True``): no step, depth counted at ``1 / SMOOTH_SCALE_M``
#: per metre, below ``SMOOTH_MARGIN_M`` more clearance than the shipped cost asks.
SMOOTH_SCALE_M = 1.0
SMOOTH_MARGIN_M = 0.01
#: Horizontal and vertical buffer around no-fly zones at the cost's samples, metres: the chord between
#: two samples, ``1/m`` of a segment apart, can cut into a zone's edge.
NO_FLY_MARGIN_M = 100.0


def collision_penalty(depth: Tensor) -> Tensor:
    """``COLLISION_STEP`` for any path below the terrain, plus ``depth / COLLISION_SCALE_M``:
    every colliding path costs more than any clear one (the four weighted terms of a clear path
    stay below 1), and deeper collisions cost more, which guides the swarm out."""
    return (depth > 0).to(depth.dtype) * COLLISION_STEP + depth / COLLISION_SCALE_M


def smooth_collision_penalty(depth: Tensor) -> Tensor:
    """The smooth cost's collision penalty: ``depth / SMOOTH_SCALE_M``, continuous, 0 on a clear
    path (so clear paths rank as under the shipped cost), as steep as the step for the first metre
    below the terrain, so that a gradient step does not trade clearance for length."""
    return depth / SMOOTH_SCALE_M


