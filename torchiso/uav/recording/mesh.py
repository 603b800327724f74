"""The geometry of the planning scene as a viewer draws it, on arrays in metres: the terrain as a
height-coloured triangle mesh over a vertex grid (colours, triangles, vertex normals) and the
horizontal outline of a zone. No recorder and no Rerun here.
"""

from __future__ import annotations

import math

import numpy as np

from ..zones import CircleZone, Zone

# Terrain colour map: (normalised height, RGB), linearly interpolated.
TERRAIN_STOPS: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (38, 115, 54)), (0.25, (120, 170, 80)), (0.5, (205, 190, 120)),
    (0.75, (150, 105, 70)), (1.0, (245, 245, 245)),
)


def terrain_colors(z: np.ndarray) -> np.ndarray:
    """RGB ``uint8`` colours ``(*z.shape, 3)`` of heights ``z`` by :data:`TERRAIN_STOPS`."""
    lo, hi = float(np.min(z)), float(np.max(z))
    t = (z - lo) / (hi - lo) if hi > lo else np.zeros_like(z)
    stops = np.array([s for s, _ in TERRAIN_STOPS])
    rgb = np.array([c for _, c in TERRAIN_STOPS], dtype=np.float64)
    out = np.stack([np.interp(t, stops, rgb[:, k]) for k in range(3)], axis=-1)
    return np.round(out).astype(np.uint8)


def grid_triangles(nx: int, ny: int) -> np.ndarray:
    """Triangle indices ``(2 (nx-1) (ny-1), 3)`` of an ``nx x ny`` vertex grid in row-major order."""
    i, j = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    v00 = (i * nx + j).ravel()
    v01, v10, v11 = v00 + 1, v00 + nx, v00 + nx + 1
    return np.concatenate([np.stack([v00, v01, v11], 1), np.stack([v00, v11, v10], 1)]).astype(
        np.uint32)


def grid_normals(v: np.ndarray) -> np.ndarray:
    """Unit vertex normals of a ``(ny, nx, 3)`` height-field grid (central differences)."""
    dy = np.gradient(v, axis=0)
    dx = np.gradient(v, axis=1)
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    return (n / np.where(norm > 0, norm, 1.0)).astype(np.float32)


def zone_outline(zone: Zone, points: int = 64) -> np.ndarray:
    """The closed horizontal outline ``(k, 2)`` metres of a circle or polygon zone (a polygon's
    outer ring)."""
    if isinstance(zone, CircleZone):
        a = np.linspace(0.0, 2.0 * math.pi, points + 1)
        return np.column_stack([zone.center_m[0] + zone.radius_m * np.cos(a),
                                zone.center_m[1] + zone.radius_m * np.sin(a)])
    ring = np.asarray(zone.rings_m[0], dtype=np.float64)
    return np.vstack([ring, ring[:1]])
