"""Decision vectors -> paths ``{S, P1, .., Pn, E}`` (§1.1).

The paper represents a path by ``n`` free waypoints between the fixed start ``S`` and target ``E``
but does not say how a waypoint is encoded for the optimizer. :class:`FreeEncoding` (``D = 3n``)
puts each waypoint anywhere in the planning-space box, at an absolute altitude.
:class:`PlaneEncoding` (``D = 2n``) puts waypoint ``k`` on the vertical plane perpendicular to the
horizontal projection of ``S -> E`` at fraction ``k / (n + 1)``, as a signed lateral offset
(metres, positive to the left of ``S -> E``) and an altitude, by default above terrain
(``altitude="agl"``: ``z_k = min(z(x_k, y_k) + a_k, Z)``) or absolute (``"absolute"``).
Paths ``(*batch, U, n+2, 3)`` from ``x (*batch, U, D)``; one UAV with ``uav=u``; populations with
``decode_population``. Metres throughout; device and dtype follow ``x``.

Key choice: ``PlaneEncoding(altitude="agl")`` is the default because it measured better
(``experiments/encoding/run.py``) and makes ``a_k = safth`` the optimum of eq. (7). The
measurement and the shapes: docs/MODEL.md, "Encoding (decision vector -> path)".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor

from . import fused
from .ground import Surface, wants_grad
from .scenario import Scenario

__all__ = ["PlaneEncoding", "FreeEncoding"]


def _hashable(index: slice | int) -> tuple[Any, ...] | int:
    """A UAV index (one UAV, or a slice of them) as part of a cache key."""
    return index if isinstance(index, int) else (index.start, index.stop, index.step)


class _Encoding:
    dim: int

    #: decode(..., with_ground=True) is supported (fleet_fitness then reuses the heights)
    returns_ground = True

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.n = scenario.n_waypoints
        # tensors of the geometry and the terrain per (device, dtype), built on first use
        self._cache: dict = {}

    def surface(self, device: torch.device, dtype: torch.dtype) -> Surface:
        """The scenario's terrain on ``device``/``dtype`` (built once): eqs. (1)-(3), or the
        elevation grid, whose heights the above-terrain altitudes are measured from."""
        return self._cached(("surface", device, dtype), lambda: self.scenario.terrain.surface(device, dtype))

    def _cached(self, key: tuple, build: Callable[[], Any]) -> Any:
        """``self._cache[key]``, built by ``build`` on first use outside inference mode: a cache
        first filled inside an evaluation round (:meth:`PlanningProblem.fitness
        <torchiso.uav.problem.PlanningProblem.fitness>`) must serve gradients later."""
        hit = self._cache.get(key)
        if hit is None:
            with torch.inference_mode(False):
                hit = self._cache[key] = build()
        return hit

    # bounds as nested Python lists, (U, D)
    def _bounds_lists(self) -> tuple[list[list[float]], list[list[float]]]:
        raise NotImplementedError

    def bounds(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> tuple[Tensor, Tensor]:
        """Per-UAV box ``lower, upper`` of shape ``(U, D)``."""
        lo, hi = self._bounds_lists()
        return (
            torch.tensor(lo, dtype=dtype, device=device),
            torch.tensor(hi, dtype=dtype, device=device),
        )

    def _endpoints(self, device: torch.device, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
        uavs = self.scenario.uavs
        return self._cached(("ends", device, dtype), lambda: (
            torch.tensor([u.start for u in uavs], dtype=dtype, device=device),
            torch.tensor([u.target for u in uavs], dtype=dtype, device=device)))

    def _waypoints(self, x: Tensor, index: slice | int, extra: int) -> tuple[Tensor, Tensor | None]:
        """``(free waypoints (..., n, 3), terrain height under them (..., n) or None)``."""
        raise NotImplementedError

    def _fused_paths(self, x: Tensor, index: slice | int, extra: int) -> tuple[Tensor, Tensor | None] | None:
        """``(paths, ground)`` by the fused CPU kernel where it can stand in for torch, else None."""
        return None

    def _assemble(self, wp: Tensor, index: slice | int, extra: int) -> Tensor:
        def build() -> tuple[Tensor, Tensor]:
            s, e = self._endpoints(wp.device, wp.dtype)
            s, e = s[index], e[index]
            for _ in range(extra + 1):
                s, e = s.unsqueeze(-2), e.unsqueeze(-2)
            return s, e

        if torch.compiler.is_compiling():  # a cache filled while tracing would be guarded on
            s, e = build()
        else:
            s, e = self._cached(("ends placed", wp.device, wp.dtype, _hashable(index), extra), build)
        shape = wp.shape[:-2] + (1, 3)
        return torch.cat([s.expand(shape), wp, e.expand(shape)], -2)

    def _check(self, x: Tensor, min_dims: int) -> None:
        if x.shape[-1] != self.dim:
            raise ValueError(f"x: last dimension must be D={self.dim}, got shape {tuple(x.shape)}")
        if x.dim() < min_dims:
            raise ValueError(f"x: need at least {min_dims} dims, got shape {tuple(x.shape)}")
        if min_dims >= 2 and x.shape[-min_dims] != self.scenario.n_uavs:
            raise ValueError(
                f"x: UAV axis must have size U={self.scenario.n_uavs}, got shape {tuple(x.shape)}"
            )

    def decode(
        self, x: Tensor, uav: int | None = None, *, with_ground: bool = False
    ) -> Tensor | tuple[Tensor, Tensor | None]:
        """``x (*batch, U, D)`` -> ``(*batch, U, n+2, 3)``; with ``uav=u``: ``x (*batch, D)``
        -> ``(*batch, n+2, 3)``. Includes ``S`` and ``E``; metres.

        With ``with_ground``: ``(paths, ground)``, ``ground (..., n)`` the terrain height under
        the free waypoints where the encoding computes it to decode (altitude above terrain),
        else None; :func:`~torchiso.uav.cost.path_terms` then need not compute it again."""
        if uav is None:
            self._check(x, 2)
            index: slice | int = slice(None)
        else:
            self._check(x, 1)
            index = int(uav)
        fast = self._fused_paths(x, index, 0)
        if fast is None:
            wp, ground = self._waypoints(x, index, 0)
            fast = self._assemble(wp, index, 0), ground
        return fast if with_ground else fast[0]

    def decode_population(
        self, x: Tensor, *, with_ground: bool = False
    ) -> Tensor | tuple[Tensor, Tensor | None]:
        """``x (*batch, U, N, D)`` -> ``(*batch, U, N, n+2, 3)`` (``with_ground``: as in
        :meth:`decode`)."""
        self._check(x, 3)
        fast = self._fused_paths(x, slice(None), 1)
        if fast is None:
            wp, ground = self._waypoints(x, slice(None), 1)
            fast = self._assemble(wp, slice(None), 1), ground
        return fast if with_ground else fast[0]


class PlaneEncoding(_Encoding):
    """Lateral offset + altitude on planes perpendicular to ``S -> E`` (``D = 2n``).

    Args:
        scenario: the scenario (fleet, space, terrain).
        lateral_fraction: the offset box is ``|s_k| <= lateral_fraction * |S -> E|_xy``,
            further cut so that the waypoint stays in the planning space.
        altitude: ``"agl"`` (height above terrain, default) or ``"absolute"``.
    """

    def __init__(
        self,
        scenario: Scenario,
        lateral_fraction: float = 0.4,
        altitude: Literal["agl", "absolute"] = "agl",
    ) -> None:
        super().__init__(scenario)
        if altitude not in ("agl", "absolute"):
            raise ValueError(f"altitude: must be 'agl' or 'absolute', got {altitude!r}")
        if not lateral_fraction > 0:
            raise ValueError(f"lateral_fraction: must be > 0, got {lateral_fraction!r}")
        self.lateral_fraction = float(lateral_fraction)
        self.altitude = altitude
        self.dim = 2 * self.n

    def _frame(self) -> list[tuple[float, float, float, float, float]]:
        """Per UAV: ``(dx, dy, px, py, L_xy)`` with ``p`` the left unit normal."""
        out = []
        for u in self.scenario.uavs:
            dx, dy = u.target[0] - u.start[0], u.target[1] - u.start[1]
            length = math.hypot(dx, dy)
            out.append((dx, dy, -dy / length, dx / length, length))
        return out

    def _bounds_lists(self) -> tuple[list[list[float]], list[list[float]]]:
        sc = self.scenario
        big_x, big_y, big_z = sc.space
        x0, y0 = sc.space_min
        lower, upper = [], []
        for uav, (dx, dy, px, py, length) in zip(sc.uavs, self._frame(), strict=True):
            lo_s, hi_s = [], []
            for k in range(1, self.n + 1):
                t = k / (self.n + 1)
                bx, by = uav.start[0] + t * dx, uav.start[1] + t * dy
                lo, hi = -self.lateral_fraction * length, self.lateral_fraction * length
                for b, p, low, extent in ((bx, px, x0, big_x), (by, py, y0, big_y)):
                    if abs(p) > 1e-12:
                        a, c = (low - b) / p, (low + extent - b) / p
                        lo, hi = max(lo, min(a, c)), min(hi, max(a, c))
                lo_s.append(lo)
                hi_s.append(hi)
            # above terrain, the lowest altitude is the clearance the cost asks for, so that a
            # waypoint clamped to its bound is not on the ground
            z_lo = sc.clearance_m if self.altitude == "agl" else 0.0
            lower.append(lo_s + [z_lo] * self.n)
            upper.append(hi_s + [big_z] * self.n)
        return lower, upper

    def _geometry(self, device: torch.device, dtype: torch.dtype) -> tuple[Tensor, Tensor, Tensor]:
        def build() -> tuple[Tensor, Tensor, Tensor]:
            frame = torch.tensor(self._frame(), dtype=dtype, device=device)  # (U, 5)
            t = torch.arange(1, self.n + 1, dtype=dtype, device=device) / (self.n + 1)
            return frame[:, 0:2], frame[:, 2:4], t

        return self._cached(("plane", device, dtype), build)

    def _plane_points(self, device: torch.device, dtype: torch.dtype, index: slice | int,
                      extra: int) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """The points ``S + t_k (E - S)`` of the waypoints' planes (x, then y) and the planes'
        normals (x, y), of the UAVs ``index`` with ``extra`` axes before the waypoints': what a
        waypoint adds its offset times the normal to (``s + t d + o p``, summed left to right,
        so the cached ``s + t d`` is the same number)."""
        def build() -> tuple[Tensor, Tensor, Tensor, Tensor]:
            d, p, t = self._geometry(device, dtype)
            s0, _ = self._endpoints(device, dtype)
            d, p, s0 = d[index], p[index], s0[index]
            for _ in range(extra):
                d, p, s0 = d.unsqueeze(-2), p.unsqueeze(-2), s0.unsqueeze(-2)
            return (s0[..., 0:1] + t * d[..., 0:1], s0[..., 1:2] + t * d[..., 1:2],
                    p[..., 0:1], p[..., 1:2])

        return self._cached(("plane points", device, dtype, _hashable(index), extra), build)

    def _waypoints(self, x: Tensor, index: slice | int, extra: int) -> tuple[Tensor, Tensor | None]:
        n = self.n
        base_x, base_y, p_x, p_y = self._plane_points(x.device, x.dtype, index, extra)
        off, alt = x[..., :n], x[..., n:]
        wx = base_x + off * p_x
        wy = base_y + off * p_y
        ground = None
        if self.altitude == "agl":
            ground = self.surface(x.device, x.dtype).height(wx, wy)
            wz = (ground + alt).clamp(max=self.scenario.space[2])
        else:
            wz = alt
        return torch.stack([wx, wy, wz], -1), ground

    def _fused_paths(self, x: Tensor, index: slice | int, extra: int) -> tuple[Tensor, Tensor | None] | None:
        """What :meth:`_waypoints` and the assembly compute, in one pass of the fused CPU kernel
        (:func:`~torchiso.uav.fused.kernels.plane_paths`, the same bits) where it can stand in for
        torch: a CPU batch without gradient whose size the route takes (the size rule of the
        height kernels), a ground the kernel knows; else None."""
        if (x.dtype not in (torch.float32, torch.float64) or not fused.eligible_tensor(x)
                or wants_grad(x)):
            return None
        lead = x.shape[:-1]
        rows = lead.numel()
        if rows == 0:
            return None
        if self.altitude == "agl":
            spec = getattr(self.surface(x.device, x.dtype), "kernel_ground", None)
            spec = spec() if spec is not None else None
            if spec is None or not fused.wanted(rows * self.n // fused.POINTS_PER_PATH):
                return None
        elif not fused.wanted(rows):
            return None
        base, normal, ends, zmax, dummies = self._kernel_geometry(x.dtype)
        if isinstance(index, int):
            base, normal, ends = base[index:index + 1], normal[index:index + 1], ends[index:index + 1]
        inner = x.shape[-2] if extra else 1
        coef, peaks, grid, geo = dummies
        kind = 2
        if self.altitude == "agl":
            if spec[0] == "analytic":
                kind, coef, peaks = 0, spec[1], spec[2]
            else:
                kind, grid, geo = 1, spec[1], spec[2]
        paths = torch.empty(lead + (self.n + 2, 3), dtype=x.dtype)
        ground = torch.empty(lead + (self.n,), dtype=x.dtype)
        rows_x = x.reshape(rows, self.dim).contiguous()
        fused.timed_first("plane_paths", fused.load().plane_paths, rows_x.numpy(), inner, base, normal,
                          ends, zmax, kind, coef, peaks, grid, geo, paths.view(rows, self.n + 2, 3).numpy(),
                          ground.view(rows, self.n).numpy())
        return paths, (None if kind == 2 else ground)

    def _kernel_geometry(self, dtype: torch.dtype) -> tuple:
        """The kernel's per-UAV arrays on the CPU in ``dtype``: the points ``s0 + t_k d`` (the same
        torch operations as :meth:`_waypoints`), the normals, ``S`` and ``E``, the ceiling, and
        placeholders for the ground it does not read."""
        def build() -> tuple:
            cpu = torch.device("cpu")
            d, p, t = self._geometry(cpu, dtype)
            s0, e0 = self._endpoints(cpu, dtype)
            base = torch.stack([s0[:, 0:1] + t * d[:, 0:1], s0[:, 1:2] + t * d[:, 1:2]], -1)  # (U, n, 2)
            np_dtype = torch.empty(0, dtype=dtype).numpy().dtype
            dummies = (np.zeros(22, np_dtype), np.zeros((0, 6), np_dtype), np.zeros((2, 2), np_dtype),
                       np.zeros(14, np_dtype))
            return (base.contiguous().numpy(), p.contiguous().numpy(),
                    torch.stack([s0, e0], 1).contiguous().numpy(),
                    np_dtype.type(self.scenario.space[2]), dummies)

        return self._cached(("kernel", dtype), build)


    def encode(self, paths: Tensor) -> Tensor:
        """Decision vectors ``(*batch, U, D)`` of polylines ``paths (*batch, U, P, 3)`` (metres,
        any ``P >= 2``, e.g. a previous plan of another scenario): waypoint ``k`` is where the path
        crosses plane ``k`` (the first crossing; linear between vertices, along the path's
        progress towards the target), its lateral offset and its altitude (above terrain under the
        waypoint, or absolute) clamped to the box. A warm start for :class:`Planner` (``x0=``)."""
        if paths.dim() < 3 or paths.shape[-1] != 3 or paths.shape[-3] != self.scenario.n_uavs:
            raise ValueError(f"paths: expected (..., {self.scenario.n_uavs}, P, 3), "
                             f"got shape {tuple(paths.shape)}")
        n = self.n
        d, p, t = self._geometry(paths.device, paths.dtype)  # (U, 2), (U, 2), (n,)
        s0, _ = self._endpoints(paths.device, paths.dtype)
        length2 = (d * d).sum(-1, keepdim=True)  # (U, 1)
        # progress along S -> E of every vertex, made non-decreasing so that the planes are
        # crossed in order; then the segment and fraction where each plane's t_k is reached
        along = ((paths[..., :2] - s0[:, None, :2]) * d[:, None]).sum(-1) / length2  # (*b, U, P)
        along = torch.cummax(along, dim=-1).values
        tk = t.expand(*along.shape[:-1], n).contiguous()
        i = torch.searchsorted(along.contiguous(), tk).clamp(1, along.shape[-1] - 1)  # (*b, U, n)
        a0, a1 = along.gather(-1, i - 1), along.gather(-1, i)
        w = ((tk - a0) / (a1 - a0).clamp(min=1e-12)).clamp(0.0, 1.0).unsqueeze(-1)
        idx = i.unsqueeze(-1).expand(*i.shape, 3)
        q = paths.gather(-2, idx - 1) * (1 - w) + paths.gather(-2, idx) * w  # (*b, U, n, 3)
        base = s0[:, None, :2] + t[:, None] * d[:, None]  # (U, n, 2)
        off = ((q[..., :2] - base) * p[:, None]).sum(-1)  # (*b, U, n)
        alt = q[..., 2]
        if self.altitude == "agl":
            xy = base + off.unsqueeze(-1) * p[:, None]
            alt = alt - self.surface(paths.device, paths.dtype).height(xy[..., 0], xy[..., 1])
        lo, hi = self.bounds(paths.device, paths.dtype)
        return torch.cat([off, alt], dim=-1).clamp(lo, hi)

    def straight_lines(self, device: torch.device | str | None = None,
                       dtype: torch.dtype = torch.float32) -> Tensor:
        """``(U, D)``: every UAV on its straight line (offsets 0) at its safe altitude above the
        terrain (absolute altitude: the safe altitude over the datum), clamped to the box: the
        obvious seed of a plan."""
        lo, hi = self.bounds(device, dtype)
        safe = torch.tensor([u.safe_altitude for u in self.scenario.uavs], dtype=dtype, device=device)
        x = torch.cat([torch.zeros_like(lo[:, : self.n]), safe[:, None].expand(-1, self.n)], -1)
        return x.clamp(lo, hi)


class FreeEncoding(_Encoding):
    """Free 3-D waypoints in the planning-space box, absolute altitude (``D = 3n``)."""

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        self.dim = 3 * self.n

    def _bounds_lists(self) -> tuple[list[list[float]], list[list[float]]]:
        u = self.scenario.n_uavs
        low, high = self.scenario.space_box
        return [list(low) * self.n] * u, [list(high) * self.n] * u

    def _waypoints(self, x: Tensor, index: slice | int, extra: int) -> tuple[Tensor, Tensor | None]:
        return x.reshape(x.shape[:-1] + (self.n, 3)), None
