"""The legs of a mission as the autopilot flies them, and the errors of a flown track.

A leg ``k`` runs from waypoint ``k`` to ``k + 1`` (local east/north/up metres): horizontal unit
direction ``u_k``, horizontal length ``L_k``, slope ``gamma_k = atan(dz_k / L_k)`` and commanded
ground speed ``V_k``. A waypoint is passed on crossing its bisector plane, normal
``(u_{k-1} + u_k) / |u_{k-1} + u_k|`` (the final one: normal ``u_last``). The autopilot switches
to the next leg ahead of the corner, at the turn lead ``max(R, L1) tan(dchi / 2)`` with the turn
radius ``R = V^2 / (g tan phi_max)``, the L1 distance of the guidance and the turn angle ``dchi``,
or inside the waypoint's acceptance radius, or past the bisector plane. Flown errors are measured
against the nearest point of the planned polyline: horizontal distance (cross-track) and altitude
above the plan there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["G_MPS2", "Route", "track_errors"]

G_MPS2 = 9.80665


@dataclass(frozen=True)
class Route:
    """Per-leg geometry ``(P - 1,)`` and per-waypoint planes ``(P,)`` of a mission."""

    points_m: np.ndarray      # (P, 3)
    speeds_mps: np.ndarray    # (P - 1,)
    dir_xy: np.ndarray        # (P - 1, 2) horizontal unit directions
    length_m: np.ndarray      # (P - 1,) horizontal lengths
    slope_rad: np.ndarray     # (P - 1,)
    plane_normal: np.ndarray  # (P, 2) bisector (first and last: along the leg)
    lead_m: np.ndarray        # (P,) turn lead before each waypoint (0 at the ends)
    accept_m: np.ndarray      # (P,) acceptance radius

    @classmethod
    def build(cls, points_m: np.ndarray, speeds_mps: np.ndarray, bank_limit_rad: float, l1_s: float,
              accept_m: np.ndarray) -> Route:
        """``l1_s``: the L1 distance per unit of speed, ``zeta T / pi``."""
        d = np.diff(points_m, axis=0)
        length = np.hypot(d[:, 0], d[:, 1])
        u = d[:, :2] / length[:, None]
        normal = np.concatenate([u[:1], u[:-1] + u[1:], u[-1:]])
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-12)[:, None]
        # turn angle at each inner waypoint, and the lead of a turn flown at the bank limit, or
        # at the L1 law's own radius when that is wider (L1 reaches the new leg one L1 ahead)
        turn = np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0))
        v = speeds_mps[:-1]
        radius = np.maximum(v * v / (G_MPS2 * math.tan(bank_limit_rad)), l1_s * v)
        lead = np.concatenate([[0.0], np.minimum(radius * np.tan(turn / 2), 0.5 * length[:-1]), [0.0]])
        return cls(points_m, speeds_mps, u, length, np.arctan2(d[:, 2], length), normal, lead, accept_m)

    @property
    def legs(self) -> int:
        return len(self.length_m)

    def progress(self, k: int, x: float, y: float) -> tuple[float, float]:
        """Along-track distance from waypoint ``k`` and cross-track distance (positive right of
        the track) on leg ``k``."""
        ux, uy = self.dir_xy[k]
        dx, dy = x - self.points_m[k, 0], y - self.points_m[k, 1]
        return dx * ux + dy * uy, dx * uy - dy * ux

    def plane(self, k: int, x: float, y: float) -> float:
        """Signed distance past waypoint ``k``'s plane."""
        nx, ny = self.plane_normal[k]
        return (x - self.points_m[k, 0]) * nx + (y - self.points_m[k, 1]) * ny

    def switch(self, k: int, x: float, y: float) -> bool:
        """Whether leg ``k`` is done: within the turn lead, the acceptance radius or past the
        plane of its end waypoint."""
        end = k + 1
        along, _ = self.progress(k, x, y)
        if along >= self.length_m[k] - self.lead_m[end]:
            return True
        px, py = self.points_m[end, 0] - x, self.points_m[end, 1] - y
        return px * px + py * py <= self.accept_m[end] ** 2 or self.plane(end, x, y) >= 0.0


def track_errors(points_m: np.ndarray, xyz_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cross-track ``(N,)`` (horizontal distance to the nearest point of the polyline
    ``points_m (P, 3)``) and altitude error ``(N,)`` (flown minus planned there) of ``xyz_m (N, 3)``."""
    a, b = points_m[:-1], points_m[1:]                                  # (S, 3)
    ab = b[:, :2] - a[:, :2]
    ap = xyz_m[:, None, :2] - a[None, :, :2]                            # (N, S, 2)
    t = np.clip(np.sum(ap * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)  # (N, S)
    near = a[None, :, :2] + t[..., None] * ab                           # (N, S, 2)
    dist = np.linalg.norm(xyz_m[:, None, :2] - near, axis=-1)           # (N, S)
    s = np.argmin(dist, axis=1)
    rows = np.arange(len(xyz_m))
    z_plan = a[s, 2] + t[rows, s] * (b[s, 2] - a[s, 2])
    return dist[rows, s], xyz_m[:, 2] - z_plan
