"""Path cost, eqs. (4)-(12), batched over everything.

Raw terms of one path ``{S = Q_0, Q_1, .., Q_{n+1} = E}`` (``n+1`` segments):

* eq. (5) ``J_fuel``  = sum of the ``n+1`` segment lengths (metres). The paper's index range
  ``i = 1..n-1`` is garbled; the whole polyline from ``S`` to ``E`` is summed.
* eq. (6) ``J_angle`` = sum over the ``n+1`` segments of the climb/glide angle
  ``atan(|dz| / |dxy|)`` (radians; ``atan2`` so a vertical segment gives ``pi/2``).
* eq. (7) ``J_height`` = ``sum_{i=1..n} |h_i - safth_u|`` over the free waypoints ``P_i``
  with ``h_i = z_i - z(x_i, y_i)`` the height **above terrain** (metres). ``S`` and ``E``
  are fixed and excluded (eq. 7 sums ``i = 1..n``).
* eqs. (8)-(10) ``J_threat`` = ``sum_segments sum_{j=1..m} sum_k threat(j, k)`` where the
  ``m`` samples of a segment are the centres of its ``m`` equal sections (fractions
  ``(j - 1/2) / m``), and for a sample at absolute altitude ``h`` and horizontal distance
  ``d_T`` to the axis of peak ``k`` (centre of Table 4, summit ``H(k)``)::

      R_T(h) = (H(k) - h) / tan(theta)
      threat = R_T(h) + d_Tmin - d_T   if h < H(k) and d_T < R_T(h) + d_Tmin, else 0

  (metres). ``H(k)`` is the peak's ``h(i)`` of eq. (2).
* eqs. (11)-(12) ``J_coop`` (fleet): UAV ``u`` flying its length ``L_u`` at a constant speed
  in ``[v_min, v_max]`` arrives in ``T_u = [L_u / v_max, L_u / v_min]``. The fleet overlap is
  ``T_inter = max(0, min_u L_u / v_min - max_u L_u / v_max)`` (intersection of all windows)
  and ``T_min = min_u |T_u|`` the narrowest window. Reading of the garbled eq. (12)::

      J_coop = 1                       if T_inter = 0 (no common arrival time)
               1 - 3 T_inter / T_min   if 0 < T_inter < T_min / 3
               0                       if T_inter >= T_min / 3

  i.e. ``clamp(1 - 3 T_inter / T_min, 0, 1)``: continuous, 1 without overlap, 0 with enough.

Normalisation ``k_i`` of eq. (4), "by the range of their values" (per UAV ``u``, from the
scenario; ``L0`` = straight 3-D distance ``|S E|``, ``Lxy`` its horizontal part, ``Z`` the
space height, ``K`` peaks)::

    k1 = 1 / L0                                      fuel >= L0, so k1 J_fuel >= 1
    k2 = 1 / ((n+1) atan(Z (n+1) / Lxy))             every segment climbing the full height
    k3 = 1 / (n Z)                                   every waypoint a full height off safth
    k4 = 1 / (m max_k(H(k) / tan(theta) + d_Tmin))  the m samples of one segment at the
                                                      base of the widest cone, on its axis
    k5 = 1                                           J_coop is already in [0, 1]

The threat range is taken per segment, not per path: a threat is local (a path passes a
peak in a few of its ``n+1`` segments), and the per-path range ``(n+1) m max_k(..)`` made
the term so weak that optimised plans kept threat cones penetrated by kilometres
(``docs/MODEL.md``, "Normalisation").

Fleet cost. ``single_u = w1 k1 J_fuel + w2 k2 J_angle + w3 k3 J_height + w4 k4 J_threat``
is separable per UAV. Each UAV's eq. (4) adds the shared ``w5 J_coop``; the fleet total is
the mean over UAVs, ``total = mean_u single_u + w5 J_coop``.

Speed. Only ``J_coop`` couples UAVs and it needs only the lengths, so the co-evolution
fitness (:func:`fleet_totals`) evaluates each individual's path once, the representatives once,
and combines sums and window extrema over the other UAVs (``O(U^2)`` per batch element, no
``U x N x U`` path tensor). The threat term, the only large intermediate (``m (n+1) K``
values per path), is computed in chunks of paths.

Terrain from elevation data. The ground is any :class:`~torchiso.uav.ground.Surface`, e.g. a
:class:`~torchiso.uav.ground.RasterSurface` (bilinear on a grid); the samples read the ground
from it. The shared-distance trick above belongs to eqs. (2) and (10) standing on the same peaks:
the cost hands the cones' offsets to the surface (``share_cone_offsets``), which the analytic
terrain uses and a grid, with no cones, ignores.

Declared zones (not in the paper; :mod:`torchiso.uav.zones`). At the same ``m`` samples per
segment: a **threat site**'s penetration depth (metres, the distance to the zone's boundary
surface when inside) is added to ``J_threat``, a threat like the cones, so ``k4``'s reference
is the larger of the widest cone's reach and the widest threat site's; a **no-fly zone**'s depth
plus ``NO_FLY_MARGIN_M`` (the samples stand ``1/m`` of a segment apart, and a chord between two
of them can cut into a zone's edge) is ``J_no_fly``, a constraint by penalty like the collision:
``COLLISION_STEP + J_no_fly / COLLISION_SCALE_M`` when positive. The free waypoints are checked
too (in one zone evaluation with the samples).

Parameters. Every function takes its parameters explicitly: numbers, tensors, the terrain
surface (a :class:`~torchiso.uav.ground.Surface`) and, for the scenario-level terms,
:class:`CostParams`. None takes a scenario: :class:`~torchiso.uav.problem.PlanningProblem` builds
the parameters from one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from ..ground import Ground, Surface, wants_grad
from ..zones import ZoneSet

__all__ = [
    "CostBreakdown",
    "PathTerms",
    "CostParams",
    "normalisation",
    "segment_lengths",
    "fuel_cost",
    "climb_angles",
    "angle_cost",
    "height_cost",
    "sample_points",
    "threat_cost",
    "threat_and_collision",
    "time_windows",
    "coop_from_windows",
    "coop_cost",
    "collision_cost",
    "waypoint_clearance",
    "collision_penalty",
    "path_terms",
    "evaluate",
    "fleet_totals",
    "Surface",
    "NO_FLY_MARGIN_M",
]


COLLISION_STEP = 1.0
COLLISION_SCALE_M = 1000.0
#: The smooth cost for gradients (``smooth=True``): no step, depth counted at ``1 / SMOOTH_SCALE_M``
#: per metre, below ``SMOOTH_MARGIN_M`` more clearance than the shipped cost asks.
SMOOTH_SCALE_M = 1.0
SMOOTH_MARGIN_M = 0.01
#: Horizontal and vertical buffer around no-fly zones at the cost's samples, metres.
NO_FLY_MARGIN_M = 100.0


class PathTerms(NamedTuple):
    """Single-path terms, all of shape ``(*batch,)``: raw ``fuel`` (m), ``angle`` (rad),
    ``height`` (m), ``threat`` (m); ``single`` = ``w1 k1 fuel + .. + w4 k4 threat`` plus the
    :func:`collision_penalty`; ``length`` = ``fuel`` (path length, m, used by the time windows);
    ``collision`` the depth below the terrain summed over the samples (m, 0 for a clear path);
    ``no_fly`` the depth in no-fly zones (plus the margin) summed likewise (m)."""

    fuel: Tensor
    angle: Tensor
    height: Tensor
    threat: Tensor
    single: Tensor
    length: Tensor
    collision: Tensor
    no_fly: Tensor


class CostBreakdown(NamedTuple):
    """Fleet cost. Per UAV ``(*batch, U)``: raw ``fuel``, ``angle``, ``height``, ``threat``
    and the normalised weighted ``single``; fleet ``(*batch,)``: ``coop`` (eq. 12, in
    [0, 1]), ``t_lo``/``t_hi`` (intersection of the time windows, s; ``t_lo > t_hi`` when
    empty) and ``total`` (``mean_u single + w5 coop``); per UAV ``collision`` (m below the
    terrain, summed over the samples) and ``no_fly`` (m inside no-fly zones, likewise)."""

    fuel: Tensor
    angle: Tensor
    height: Tensor
    threat: Tensor
    single: Tensor
    coop: Tensor
    t_lo: Tensor
    t_hi: Tensor
    total: Tensor
    collision: Tensor
    no_fly: Tensor


@dataclass(frozen=True)
class CostParams:
    """The scenario-level parameters of eq. (4) on one device/dtype. Per UAV: ``safe_alt (U,)``
    (``safth``, m above terrain), ``scale (U, 4)`` = ``(k1, k2, k3, k4)``; the threat cones:
    ``peak_h (K,)`` summits and ``peak_xy (K, 2)`` axes (m), ``cot_theta``, ``d_t_min`` (m);
    ``samples`` (``m`` of eq. 8), ``v_min``/``v_max`` (m/s), ``weights`` ``w1..w5``,
    ``clearance_m`` (the collision margin), ``n_points`` (points per path, ``n + 2``); the
    declared zones: ``threat_zones`` and ``no_fly`` (:class:`~torchiso.uav.zones.ZoneSet` on the
    same device, or None) and ``no_fly_margin_m``."""

    safe_alt: Tensor
    scale: Tensor
    weights: tuple[float, float, float, float, float]
    peak_h: Tensor
    peak_xy: Tensor
    cot_theta: float
    d_t_min: float
    samples: int
    v_min: float
    v_max: float
    clearance_m: float
    n_points: int
    threat_zones: ZoneSet | None = None
    no_fly: ZoneSet | None = None
    no_fly_margin_m: float = NO_FLY_MARGIN_M

    @property
    def n_uavs(self) -> int:
        return self.safe_alt.shape[0]


def normalisation(
    starts_m: Sequence[Sequence[float]], targets_m: Sequence[Sequence[float]], *, n_waypoints: int,
    samples: int, z_max_m: float, cone_reach_m: float,
) -> list[list[float]]:
    """``(k1, k2, k3, k4)`` of eq. (4) per UAV (see the module docstring): ``cone_reach_m`` is
    ``max_k H(k) / tan(theta) + d_Tmin``, the widest cone's reach at its base."""
    n, m, z = n_waypoints, samples, z_max_m
    threat_ref = m * max(cone_reach_m, 1.0)
    out = []
    for start, target in zip(starts_m, targets_m, strict=True):
        d = [b - a for a, b in zip(start, target, strict=True)]
        l0 = math.sqrt(sum(v * v for v in d))
        lxy = math.hypot(d[0], d[1])
        angle_ref = (n + 1) * math.atan2(z * (n + 1), lxy)
        out.append([1.0 / l0, 1.0 / angle_ref, 1.0 / (n * z), 1.0 / threat_ref])
    return out


def _surface(terrain: Ground | Surface, like: Tensor) -> Surface:
    """A terrain given as data is bound to ``like``'s device and dtype (one-off callers)."""
    if isinstance(terrain, Surface):
        return terrain
    return terrain.surface(like.device, like.dtype)


# -- raw terms (pure functions of paths (*batch, P, 3)) --------------------------------------
def segment_lengths(paths: Tensor) -> Tensor:
    """``(*batch, P, 3)`` -> ``(*batch, P-1)`` Euclidean segment lengths."""
    return torch.linalg.vector_norm(paths[..., 1:, :] - paths[..., :-1, :], dim=-1)


def fuel_cost(paths: Tensor) -> Tensor:
    """Eq. (5): path length ``(*batch,)`` in metres."""
    return segment_lengths(paths).sum(-1)


def climb_angles(paths: Tensor) -> Tensor:
    """Eq. (6) ``theta_i``: ``(*batch, P, 3)`` -> ``(*batch, P-1)`` radians in ``[0, pi/2]``."""
    d = paths[..., 1:, :] - paths[..., :-1, :]
    return torch.atan2(d[..., 2].abs(), torch.hypot(d[..., 0], d[..., 1]))


def angle_cost(paths: Tensor) -> Tensor:
    """Eq. (6): sum of climb/glide angles ``(*batch,)``, radians."""
    return climb_angles(paths).sum(-1)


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
    frac = (torch.arange(m, dtype=paths.dtype, device=paths.device) + 0.5) / m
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
        # t = R_T(h) + d_Tmin - d_T
        t = torch.rsub(dist, d_min).add_(below, alpha=cot).clamp_(min=0.0)
        if compiling:
            # the compiled loop fuses the mask, and runs much slower with the threshold
            t = t.mul_(below > 0)
        threat = t.sum((0, 2, 3))
    threat, no_fly = _zone_terms(x, y, z, p[:, 1:-1], zones, terrain, threat, zero)
    if terrain is None:
        return torch.stack([threat, zero, no_fly])
    ground = terrain.sample_height(x, y, z2)
    underground = ground.add_(margin).sub_(z).relu_().sum((1, 2))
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
    frac = (torch.arange(m, dtype=paths.dtype, device=paths.device) + 0.5) / m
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


# -- fleet level: on CostParams -------------------------------------------------------------
def _per_uav(t: Tensor, uav: int | None, uav_dim: int) -> Tensor:
    """Reshape a per-UAV ``(U, ...)`` tensor so its UAV axis lands on ``uav_dim`` of the
    batch shape (negative, counted from the end of the batch dims)."""
    if uav is not None:
        return t[uav]
    if uav_dim >= 0:
        raise ValueError(f"uav_dim: must be negative (counted from the right), got {uav_dim}")
    return t.reshape(t.shape[:1] + (1,) * (-uav_dim - 1) + t.shape[1:])


def path_terms(
    paths: Tensor, params: CostParams, surface: Surface, *, uav: int | None = None,
    uav_dim: int = -1, ground: Tensor | None = None, smooth: bool = False,
) -> PathTerms:
    """Single-path terms of eq. (4) (everything but ``J_coop``).

    Args:
        paths: ``(*batch, n+2, 3)`` metres. With ``uav=u`` all paths belong to UAV ``u``;
            otherwise the batch axis ``uav_dim`` (negative, counted within the batch dims:
            ``-1`` for ``(*batch, U, n+2, 3)``, ``-2`` for populations
            ``(*batch, U, N, n+2, 3)``) is the UAV axis, of size ``U``.
        params: the scenario's :class:`CostParams` on the paths' device and dtype.
        surface: the terrain on the same device and dtype.
        ground: ``(*batch, n)`` terrain height under the free waypoints, if the caller has it
            (``decode(..., with_ground=True)``); else computed.
        smooth: the cost for gradients: the collision step replaced by a steep continuous
            penalty (:func:`smooth_collision_penalty`); equal to the shipped cost on clear paths.

    Returns:
        :class:`PathTerms` of shape ``(*batch,)``.
    """
    cp = params
    if paths.shape[-2:] != (cp.n_points, 3):
        raise ValueError(f"paths: expected (..., {cp.n_points}, 3), got shape {tuple(paths.shape)}")
    if uav is None and (paths.dim() - 2 < -uav_dim or paths.shape[uav_dim - 2] != cp.n_uavs):
        raise ValueError(
            f"paths: batch axis {uav_dim} must be the UAV axis of size {cp.n_uavs}, "
            f"got shape {tuple(paths.shape)}"
        )
    safe = _per_uav(cp.safe_alt, uav, uav_dim)
    k = _per_uav(cp.scale, uav, uav_dim)
    fuel = fuel_cost(paths)
    ang = angle_cost(paths)
    agl = waypoint_clearance(paths, surface, ground)
    hgt = (agl - safe.unsqueeze(-1)).abs().sum(-1)
    cones = (cp.peak_h, cp.peak_xy, cp.cot_theta, cp.d_t_min)
    margin = cp.clearance_m + (SMOOTH_MARGIN_M if smooth else 0.0)
    zones = None
    if cp.threat_zones is not None or cp.no_fly is not None:
        zones = (cp.threat_zones, cp.no_fly, cp.no_fly_margin_m)
    thr, col, no_fly = _sampled(paths, cp.samples, None, cones, surface, margin, zones)
    # the samples are section centres, so the waypoints themselves are checked here
    col = col + (margin - agl).clamp(min=0.0).sum(-1)
    penalty = smooth_collision_penalty if smooth else collision_penalty
    w = cp.weights
    single = (
        (w[0] * k[..., 0]) * fuel
        + (w[1] * k[..., 1]) * ang
        + (w[2] * k[..., 2]) * hgt
        + (w[3] * k[..., 3]) * thr
        + penalty(col)
    )
    if cp.no_fly is not None:
        single = single + penalty(no_fly)
    return PathTerms(fuel, ang, hgt, thr, single, fuel, col, no_fly)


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


def evaluate(paths: Tensor, params: CostParams, surface: Surface, *,
             smooth: bool = False) -> CostBreakdown:
    """Fleet cost of eq. (4) for ``paths (*batch, U, n+2, 3)`` (metres); ``smooth``: see
    :func:`path_terms`."""
    terms = path_terms(paths, params, surface, uav_dim=-1, smooth=smooth)
    coop, t_lo, t_hi = coop_cost(terms.length, params.v_min, params.v_max)
    total = terms.single.mean(-1) + params.weights[4] * coop
    return CostBreakdown(
        terms.fuel, terms.angle, terms.height, terms.threat, terms.single, coop, t_lo, t_hi, total,
        terms.collision, terms.no_fly,
    )


def _others(values: Tensor, reduce: str) -> Tensor:
    """For ``values (*batch, U)``: the sum / max / min over the *other* UAVs, ``(*batch, U)``.

    With ``U = 1`` the result is the identity of the reduction (0, -inf, +inf)."""
    u = values.shape[-1]
    eye = torch.eye(u, dtype=torch.bool, device=values.device)
    mat = values.unsqueeze(-2).expand(values.shape[:-1] + (u, u))
    if reduce == "sum":
        return mat.masked_fill(eye, 0.0).sum(-1)
    if reduce == "max":
        return mat.masked_fill(eye, -math.inf).amax(-1)
    return mat.masked_fill(eye, math.inf).amin(-1)


def fleet_totals(own: PathTerms, rep: PathTerms, params: CostParams) -> Tensor:
    """Co-evolution fitness (§2.3, Fig. 5) from single-path terms: individual ``i`` of UAV ``u``
    (``own``, ``(*batch, U, N)``) scored by the fleet ``total`` of that individual flown with the
    representatives of the other UAVs (``rep``, ``(*batch, U)``); ``(*batch, U, N)``, equal to
    :func:`evaluate` of each assembled fleet."""
    cp = params
    u = cp.n_uavs
    single = (own.single + _others(rep.single, "sum").unsqueeze(-1)) / u
    lo_o = _others(rep.length / cp.v_max, "max").unsqueeze(-1)
    hi_o = _others(rep.length / cp.v_min, "min").unsqueeze(-1)
    lmin_o = _others(rep.length, "min").unsqueeze(-1)
    t_lo = torch.maximum(lo_o, own.length / cp.v_max)
    t_hi = torch.minimum(hi_o, own.length / cp.v_min)
    t_min = torch.minimum(lmin_o, own.length) * (1.0 / cp.v_min - 1.0 / cp.v_max)
    return single + cp.weights[4] * coop_from_windows(t_lo, t_hi, t_min)
