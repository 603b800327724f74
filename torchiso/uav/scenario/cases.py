"""The paper's cases (§3.2): the planning space, the weights of eq. (4), the starts and targets of
Tables 5, 7 and 9, and the default safe altitudes of eq. (7).

Table 4 (the peaks) belongs to the ground (:meth:`~torchiso.uav.ground.Terrain.paper`). The
tables give ``(x, y)`` in km and ``z`` in m; everything here is returned in metres. The choice of
the safe-altitude layers, which the paper does not give: ``docs/MODEL.md``, "Scenario" (Safe
altitudes).
"""

from __future__ import annotations

from .checks import fail

#: ``(X, Y, Z)`` of the paper's planning space, metres (100 km x 100 km x 500 m).
PAPER_SPACE: tuple[float, float, float] = (100_000.0, 100_000.0, 500.0)
#: ``(w1, .., w5)`` of eq. (4): fuel, angle, height, threat, coop.
PAPER_WEIGHTS: tuple[float, float, float, float, float] = (0.4, 0.2, 0.1, 0.2, 0.1)

# Tables 5, 7, 9: ((x_km, y_km, z_m) start, (x_km, y_km, z_m) target) per UAV.
_Row = tuple[tuple[float, float, float], tuple[float, float, float]]
_PAPER_CASES: dict[int, tuple[_Row, ...]] = {
    1: (
        ((1, 1, 0), (100, 30, 70)),
        ((1, 30, 0), (100, 40, 70)),
        ((1, 60, 0), (100, 50, 70)),
    ),
    2: (
        ((1, 1, 0), (90, 40, 100)),
        ((1, 30, 0), (95, 40, 100)),
        ((1, 55, 0), (95, 85, 100)),
        ((1, 90, 0), (80, 85, 100)),
    ),
    3: (
        ((1, 1, 0), (99, 10, 70)),
        ((1, 20, 0), (99, 18, 70)),
        ((1, 40, 0), (99, 30, 70)),
        ((1, 60, 0), (99, 40, 70)),
        ((1, 75, 0), (99, 70, 70)),
        ((1, 90, 0), (99, 90, 70)),
    ),
}

Point = tuple[float, float, float]


def paper_ends(case: int) -> tuple[list[Point], list[Point]]:
    """The starts and targets of case 1, 2 or 3 (Tables 5, 7, 9), metres."""
    if case not in _PAPER_CASES:
        raise fail("case", "must be 1, 2 or 3", case)
    rows = _PAPER_CASES[case]
    starts = [(1000.0 * s[0], 1000.0 * s[1], float(s[2])) for s, _ in rows]
    targets = [(1000.0 * t[0], 1000.0 * t[1], float(t[2])) for _, t in rows]
    return starts, targets


def default_safe_altitudes(n_uavs: int, z_max: float = PAPER_SPACE[2]) -> tuple[float, ...]:
    """Evenly spaced altitude layers above terrain, one per UAV (metres).

    ``100 + 50 u`` m for UAV ``u``, compressed to ``linspace(0.2 Z, 0.7 Z, U)`` when the top
    layer would exceed ``0.7 Z`` (or when ``Z < 500`` m).
    """
    lo, hi = min(100.0, 0.2 * z_max), 0.7 * z_max
    layers = [lo + 50.0 * u for u in range(n_uavs)]
    if n_uavs > 1 and layers[-1] > hi:
        step = (hi - lo) / (n_uavs - 1)
        layers = [lo + step * u for u in range(n_uavs)]
    return tuple(layers)
