"""The cost at the samples of eq. (8): threat (eqs. 8-10), terrain collision and declared zones.

Each segment of a path is sampled at the centres of its ``m`` equal sections (fractions
``(j - 1/2) / m``). One pass over the samples gives, per path: the threat of the cones of eqs.
(9)-(10) (``R_T(h) + d_Tmin - d_T`` below the summit, metres) plus the penetration of declared
threat sites; the depth below ``margin`` metres above the ground (the collision constraint); and
the depth inside no-fly zones plus their margin (samples and free waypoints). The cones stand on
the surface's ``cone_peaks`` (none over elevation data); the surface may reuse their offsets for
its own height (``share_cone_offsets``: eqs. 2 and 10 on the same peaks). The threat, the only large
intermediate (``m (n+1) K`` values per path), is computed in chunks of paths, in place unless a
gradient is asked for. Also here: the free waypoints' height above the terrain (eq. 7).

Definitions, the zones and the measured speed: ``docs/MODEL.md``, "Cost, eqs. (4)-(12)" and
"Real terrain, zones and geographic coordinates".
"""

from __future__ import annotations

import functools
import math

import torch
from torch import Tensor

from ..ground import Ground, Surface, wants_grad
from ..zones import ZoneSet

__all__ = [
    "Surface",
    "Zones",
    "collision_cost",
    "height_cost",
    "sample_points",
    "threat_and_collision",
    "threat_cost",
    "waypoint_clearance",
]


@functools.cache
def _scalar(value: float, dtype: torch.dtype) -> Tensor:
    """``value`` as a 0-dim CPU tensor of ``dtype``, which an operation takes as the number it
    holds (a Python number in its place would make the operation out of place)."""
    with torch.inference_mode(False):
        return torch.tensor(value, dtype=dtype)


def _fractions(m: int, dtype: torch.dtype, device: torch.device) -> Tensor:
    """``(m,)``: the sections' centres ``(j - 1/2) / m`` along a segment, made once per
    ``(m, dtype, device)`` (and in a graph being compiled, where the graph holds them)."""
    if torch.compiler.is_compiling():
        return (torch.arange(m, dtype=dtype, device=device) + 0.5) / m
    return _kept_fractions(m, dtype, device)


@functools.cache
def _kept_fractions(m: int, dtype: torch.dtype, device: torch.device) -> Tensor:
    with torch.inference_mode(False):  # autograd may save them
        return (torch.arange(m, dtype=dtype, device=device) + 0.5) / m


def _surface(terrain: Ground | Surface, like: Tensor) -> Surface:
    """A terrain given as data is bound to ``like``'s device and dtype (one-off callers)."""
    if isinstance(terrain, Surface):
        return terrain
    return terrain.surface(like.device, like.dtype)


def height_cost(paths: Tensor, terrain: Ground | Surface,
                safe_alt: Tensor | float) -> Tensor:
    """Eq. (7): ``sum_{i=1..n} |h_i - safth|`` over interior points, ``h`` above terrain.

    ``safe_alt`` broadcasts against ``(*batch,)``.
    """
    agl = waypoint_clearance(paths, terrain)
    if isinstance(safe_alt, Tensor):
        safe_alt = safe_alt.unsqueeze(-1)
    return (agl - safe_alt).abs().sum(-1)


def waypoint_clearance(paths: Tensor, terrain: Ground | Surface,
                       ground: Tensor | None = None) -> Tensor:
    """Height above terrain of the free waypoints ``P_1..P_n``, ``(*batch, n)`` metres
    (``ground``: the terrain height under them, if the caller has it)."""
    wp = paths[..., 1:-1, :]
    if ground is None:
        ground = _surface(terrain, paths).height(wp[..., 0], wp[..., 1])
    return wp[..., 2] - ground


def sample_points(paths: Tensor, m: int) -> Tensor:
    """Eq. (8) samples: ``(*batch, P, 3)`` -> ``(*batch, P-1, m, 3)``, the centres of the ``m``
    equal sections of every segment."""
    frac = _fractions(m, paths.dtype, paths.device)
    a = paths[..., :-1, :]
    d = paths[..., 1:, :] - a
    return a.unsqueeze(-2) + frac[:, None] * d.unsqueeze(-2)


Zones = tuple[ZoneSet | None, ZoneSet | None, float]


def _zone_terms(x: Tensor, y: Tensor, z: Tensor, wp: Tensor, zones: Zones | None,
                terrain: Surface | None, threat: Tensor, zero: Tensor) -> tuple[Tensor, Tensor]:
    """``(threat + threat-site penetration, no-fly depth + margin)`` per path: the threat sites
    summed over the samples ``x, y, z (b, S, m)``, the no-fly zones over the samples and the free
    waypoints ``wp (b, n, 3)`` (see the module docstring)."""
    if zones is None:
        return threat, zero
    sites, no_fly, margin = zones
    if sites is not None:
        threat = threat + sites.deepest(x, y, z, terrain).clamp(min=0.0).sum((1, 2))
    inside = zero
    if no_fly is not None:
        # one evaluation for both point sets: on small batches the cost is per operation
        b = x.shape[0]
        xs, ys, zs = (torch.cat([c.reshape(b, -1), wp[..., k]], 1) for k, c in enumerate((x, y, z)))
        inside = torch.relu(no_fly.deepest(xs, ys, zs, terrain) + margin).sum(1)
    return threat, inside


def _sample_terms(
    p: Tensor, frac: Tensor, cones: tuple[Tensor, Tensor, float, float] | None,
    terrain: Surface | None, margin: float, zones: Zones | None = None,
) -> Tensor:
    """Per path of ``p (b, P, 3)``, summed over the threat samples: the cone threat
    (``cones = (H (K,), centres (K, 2), cot(theta), d_Tmin)``) with the threat sites' penetration,
    with ``terrain`` the depth below ``margin`` metres above the ground, and the no-fly depth
    (at the samples and at the free waypoints);
    ``(3, b)`` (a missing term is 0). With cones and a terrain, the cones must stand on the
    terrain's ``cone_peaks``, whose offsets then serve eqs. (2) and (10) alike
    (``terrain.share_cone_offsets``)."""
    a = p[:, :-1, :]
    d = p[:, 1:, :] - a
    # (b, S, m) sample coordinates; then (K, b, S, m) against peaks, the peak axis first so that
    # the inner loops run over contiguous samples
    x = torch.addcmul(a[..., 0:1], d[..., 0:1], frac)
    y = torch.addcmul(a[..., 1:2], d[..., 1:2], frac)
    z = torch.addcmul(a[..., 2:3], d[..., 2:3], frac)
    if wants_grad(x, y, z):
        return _sample_terms_differentiable(x, y, z, cones, terrain, margin, zones, p[:, 1:-1])
    col = (-1, 1, 1, 1)
    zero = p.new_zeros(p.shape[0])
    threat, z2 = zero, None
    if cones is not None and cones[0].numel() > 0:
        peak_h, peak_xy, cot, d_min = cones
        dx = x.unsqueeze(0) - peak_xy[:, 0].view(col)
        dy = y.unsqueeze(0) - peak_xy[:, 1].view(col)
        below = peak_h.view(col) - z.unsqueeze(0)  # H(k) - h
        compiling = torch.compiler.is_compiling()
        if not compiling:
            # -inf above the summit: one pass for the mask, where a multiplication takes two
            below = torch.nn.functional.threshold_(below, 0.0, -math.inf)
        # a ground standing on the same peaks computes its part of them from the same offsets
        d2, z2 = (None, None) if terrain is None else terrain.share_cone_offsets(dx, dy)
        dist = (dx.square().addcmul_(dy, dy) if d2 is None else d2).sqrt_()
        # t = R_T(h) + d_Tmin - d_T, in the distances' memory (the kernel of rsub, the same bits;
        # a fresh buffer of this size costs its traffic)
        t = (torch.rsub(dist, d_min) if compiling else torch.sub(_scalar(d_min, dist.dtype), dist, out=dist)
             ).add_(below, alpha=cot).clamp_(min=0.0)
        if compiling:
            # the compiled loop fuses the mask, and runs much slower with the threshold
            t = t.mul_(below > 0)
        threat = t.sum((0, 2, 3))
    threat, no_fly = _zone_terms(x, y, z, p[:, 1:-1], zones, terrain, threat, zero)
    if terrain is None:
        return torch.stack([threat, zero, no_fly])
    underground = terrain.depth_below(x, y, z, margin, z2).sum((1, 2))
    return torch.stack([threat, underground, no_fly])


def _sample_terms_differentiable(
    x: Tensor, y: Tensor, z: Tensor, cones: tuple[Tensor, Tensor, float, float] | None,
    terrain: Surface | None, margin: float, zones: Zones | None = None, wp: Tensor | None = None,
) -> Tensor:
    """:func:`_sample_terms` out of place, for autograd: the same formulas on the samples
    ``x, y, z (b, S, m)`` and the free waypoints ``wp (b, n, 3)`` (the horizontal distance floored
    at 1 nm, where its gradient is undefined)."""
    col = (-1, 1, 1, 1)
    zero = x.new_zeros(x.shape[0])
    threat = zero
    if cones is not None and cones[0].numel() > 0:
        peak_h, peak_xy, cot, d_min = cones
        dx = x.unsqueeze(0) - peak_xy[:, 0].view(col)
        dy = y.unsqueeze(0) - peak_xy[:, 1].view(col)
        below = peak_h.view(col) - z.unsqueeze(0)  # H(k) - h
        dist = torch.sqrt((dx * dx + dy * dy).clamp(min=1e-18))
        t = torch.clamp(d_min - dist + cot * below, min=0.0) * (below > 0)
        threat = t.sum((0, 2, 3))
    threat, no_fly = _zone_terms(x, y, z, wp, zones, terrain, threat, zero)
    if terrain is None:
        return torch.stack([threat, zero, no_fly])
    underground = torch.relu(terrain.height(x, y) + margin - z).sum((1, 2))
    return torch.stack([threat, underground, no_fly])


def _sampled(
    paths: Tensor, m: int, chunk: int | None,
    cones: tuple[Tensor, Tensor, float, float] | None, terrain: Surface | None,
    margin: float, zones: Zones | None = None,
) -> Tensor:
    """:func:`_sample_terms` over ``paths (*batch, P, 3)`` in chunks of paths: ``(3, *batch)``."""
    lead = paths.shape[:-2]
    flat = paths.reshape((-1,) + paths.shape[-2:])
    b = flat.shape[0]
    if chunk is None:
        # on the CPU the (K, chunk, S, m) intermediates then stay in cache
        chunk = 512 if flat.device.type == "cpu" else 65536
    frac = _fractions(m, paths.dtype, paths.device)
    # compiled, the batch is not split: the loop would be unrolled into the graph (compile time
    # growing with the batch), and one fused kernel over 10^4 paths measured 1.5x faster
    if b <= chunk or torch.compiler.is_compiling():
        out = _sample_terms(flat, frac, cones, terrain, margin, zones)
    else:
        out = torch.cat(
            [_sample_terms(flat[i : i + chunk], frac, cones, terrain, margin, zones)
             for i in range(0, b, chunk)],
            dim=-1,
        )
    return out.reshape((3,) + lead)


def threat_cost(
    paths: Tensor,
    peak_h: Tensor,
    peak_xy: Tensor,
    tan_theta: float,
    d_t_min: float,
    m: int,
    chunk: int | None = None,
) -> Tensor:
    """Eqs. (8)-(10): cone threat ``(*batch,)`` (metres).

    Args:
        paths: ``(*batch, P, 3)`` metres.
        peak_h: ``(K,)`` summit heights ``H(k)``, metres.
        peak_xy: ``(K, 2)`` peak axes, metres.
        tan_theta: cone slope ``tan(theta)`` of eq. (10).
        d_t_min: ``d_Tmin`` of eq. (9), metres.
        m: samples per segment.
        chunk: paths per chunk (default: 512 on CPU, where it measured fastest; 65536 elsewhere).
    """
    if peak_h.numel() == 0:
        return paths.new_zeros(paths.shape[:-2])
    cones = (peak_h.to(paths), peak_xy.to(paths), 1.0 / tan_theta, float(d_t_min))
    return _sampled(paths, m, chunk, cones, None, 0.0)[0]


def threat_and_collision(
    paths: Tensor,
    terrain: Ground | Surface,
    tan_theta: float,
    d_t_min: float,
    m: int,
    margin: float = 0.0,
    chunk: int | None = None,
) -> Tensor:
    """:func:`threat_cost` of the cones on ``terrain``'s peaks and :func:`collision_cost`, from
    one pass over the same samples: ``(2, *batch)`` metres (threat, depth). Elevation data has no
    cones (threat 0)."""
    surface = _surface(terrain, paths)
    peak_h, peak_xy = surface.cone_peaks
    cones = (peak_h, peak_xy, 1.0 / tan_theta, float(d_t_min))
    return _sampled(paths, m, chunk, cones, surface, margin)[:2]


def collision_cost(paths: Tensor, terrain: Ground | Surface, m: int,
                   margin: float = 0.0) -> Tensor:
    """Depth below the terrain ``sum_samples max(0, z_terrain(x, y) + margin - z)`` (metres)
    over the ``m`` samples per segment of eq. (8), ``(*batch,)``. Not a term of the paper's
    eq. (4): the penalty that makes "collision with the mountain must be avoided" (§1.2) a
    constraint. The planner asks for the scenario's ``clearance_m`` at the samples so that the
    path also clears the ground *between* them (checked densely by the feasibility check)."""
    return _sampled(paths, m, None, None, _surface(terrain, paths), margin)[1]
