"""The paper's mountain terrain, eqs. (1)-(3): base ripple, Gaussian peaks, their maximum::

    z1(x, y) = sin(y + a) + b sin(x) + c cos(d r) + e cos(y) + f sin(f r) + g cos(y),  r = |(x, y)|
    z2(x, y) = sum_i h(i) exp(-((x - x0_i) / xs_i)^2 - ((y - y0_i) / ys_i)^2)
    z(x, y)  = max(z1, z2)

:class:`Terrain` is the data (coefficients ``a..g`` and the :class:`Peak` s of Table 4, frozen,
part of a scenario); :class:`AnalyticSurface` is that terrain on one device and dtype, its tensors
built once: what the cost, the encoding and the planner evaluate. Both implement the protocols of
:mod:`.protocol`; the threat cones of eqs. (9)-(10) stand on the peaks, and the fused cost shares
their offsets with eq. (2). The API takes metres; the formulas run in km inside (units, the
metre-sized ripple, and the in-place kernels with their autograd twins: ``docs/MODEL.md``,
"The ground (``torchiso/uav/ground/``)").
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import Tensor

from ...core.devices import resolve_device
from ...core.messages import fail, number, vector
from .. import fused
from .protocol import GroundError


def wants_grad(*tensors: Tensor | None) -> bool:
    """Whether autograd will differentiate through an evaluation of ``tensors``: grad mode is on
    and one of them requires grad (the kernels then run out of place)."""
    return torch.is_grad_enabled() and any(
        isinstance(t, Tensor) and t.requires_grad for t in tensors)


def _tensor(v: Any, like: Tensor | None = None) -> Tensor:
    """``torch.as_tensor(v)`` (in ``like``'s dtype and device), without an operation where ``v``
    is such a tensor already: the ground is asked for heights several times a generation."""
    if isinstance(v, Tensor) and (like is None or (v.dtype == like.dtype and v.device == like.device)):
        return v
    return torch.as_tensor(v) if like is None else torch.as_tensor(v, dtype=like.dtype, device=like.device)


def _broadcast(x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
    """``torch.broadcast_tensors(x, y)``, without an operation where the shapes agree."""
    return (x, y) if x.shape == y.shape else torch.broadcast_tensors(x, y)


__all__ = ["AnalyticSurface", "Peak", "Terrain", "PAPER_COEFFICIENTS", "PAPER_PEAKS", "wants_grad"]

#: From this many points on, :meth:`AnalyticSurface.depth_below` evaluates eq. (1) only where it
#: can matter; below it the indexing costs more than the sines it saves.
SPARSE_BASE_MIN_POINTS = 1 << 14

#: Coefficients a..g of eq. (1) used in §3.2.
PAPER_COEFFICIENTS: dict[str, float] = {
    "a": 0.1,
    "b": 0.01,
    "c": 1.0,
    "d": 0.1,
    "e": 0.2,
    "f": 0.4,
    "g": 0.02,
}


@dataclass(frozen=True)
class Peak:
    """One peak of eq. (2).

    Attributes:
        height: ``h(i)``, altitude of the summit above the base, metres.
        center: ``(x0_i, y0_i)``, horizontal position of the summit, metres.
        slope_km: ``(xs_i, ys_i)``, the slope parameters of eq. (2), kilometres (the
            e-folding half-widths of the Gaussian; larger means a flatter peak).
    """

    height: float
    center: tuple[float, float]
    slope_km: tuple[float, float]


#: Table 4 of the paper (centres converted from km to m).
PAPER_PEAKS: tuple[Peak, ...] = (
    Peak(130.0, (56_000.0, 82_000.0), (10.0, 10.0)),
    Peak(150.0, (75_000.0, 20_000.0), (10.0, 10.0)),
    Peak(300.0, (50_000.0, 45_000.0), (12.0, 12.0)),
    Peak(100.0, (22_000.0, 20_000.0), (8.0, 8.0)),
    Peak(150.0, (20_000.0, 70_000.0), (8.0, 8.0)),
    Peak(150.0, (77_000.0, 73_000.0), (10.0, 10.0)),
)


@dataclass(frozen=True)
class Terrain:
    """Terrain of eqs. (1)-(3): coefficients ``a..g`` and the peaks (plain numbers; see
    :meth:`surface` for the tensors)."""

    a: float = PAPER_COEFFICIENTS["a"]
    b: float = PAPER_COEFFICIENTS["b"]
    c: float = PAPER_COEFFICIENTS["c"]
    d: float = PAPER_COEFFICIENTS["d"]
    e: float = PAPER_COEFFICIENTS["e"]
    f: float = PAPER_COEFFICIENTS["f"]
    g: float = PAPER_COEFFICIENTS["g"]
    peaks: tuple[Peak, ...] = PAPER_PEAKS

    @classmethod
    def paper(cls) -> Terrain:
        """The §3.2 terrain: coefficients above and the six peaks of Table 4."""
        return cls()

    @classmethod
    def from_peaks(cls, peaks: Sequence[Peak], **coefficients: float) -> Terrain:
        return cls(peaks=tuple(peaks), **coefficients)

    @property
    def isotropic(self) -> bool:
        """Every peak has ``xs == ys`` (all of Table 4's do): eq. (2)'s exponent is then the squared
        horizontal distance to the centre over ``xs^2``, which the threat cones share."""
        return all(p.slope_km[0] == p.slope_km[1] for p in self.peaks)

    @property
    def max_peak_height(self) -> float:
        return max((p.height for p in self.peaks), default=0.0)

    def surface(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> AnalyticSurface:
        """This terrain on ``device``/``dtype``."""
        return AnalyticSurface(self, device, dtype)

    def peak_tensors(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``(heights (K,) m, centres (K, 2) m, slopes (K, 2) m)`` on ``device``/``dtype``."""
        s = self.surface(device, dtype)
        return s.peak_h, s.peak_xy, s.peak_slope_m

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Eq. (3) at ``(x_m, y_m)`` metres on the inputs' device and dtype (one-off use)."""
        x_m = torch.as_tensor(x_m)
        return self.surface(x_m.device, x_m.dtype).height(x_m, y_m)

    def height_at(self, x_m: float, y_m: float) -> float:
        f64 = torch.float64
        return float(self.height(torch.tensor(x_m, dtype=f64), torch.tensor(y_m, dtype=f64)))

    # -- the ground protocol -------------------------------------------------------------
    @property
    def cone_peaks(self) -> tuple[Peak, ...]:
        """The cones of eqs. (9)-(10) stand on the peaks of eq. (2)."""
        return self.peaks

    @property
    def area_m(self) -> None:
        """Eqs. (1)-(3) are defined everywhere."""
        return None

    @property
    def highest_m(self) -> None:
        return None

    @property
    def ends_above_ground(self) -> bool:
        """The paper's starts stand on the ground (``z = 0``, the ripple up to 2.4 m above it)."""
        return False

    def validate(self, low_m: tuple[float, ...], high_m: tuple[float, ...], *,
                 clearance_m: float = 0.0) -> None:
        """The coefficients are finite numbers, each peak's height and slopes ``> 0``, its centre
        two numbers (any planning space: the formulas hold everywhere)."""
        for c in PAPER_COEFFICIENTS:
            number(f"terrain.{c}", getattr(self, c), GroundError)
        for k, p in enumerate(self.peaks):
            name = f"terrain.peaks[{k}]"
            if number(f"{name}.height", p.height, GroundError) <= 0:
                raise fail(GroundError, f"{name}.height", "must be > 0", p.height)
            vector(f"{name}.center", p.center, 2, GroundError)
            for j, s in enumerate(vector(f"{name}.slope_km", p.slope_km, 2, GroundError)):
                if s <= 0:
                    raise fail(GroundError, f"{name}.slope_km[{j}]", "must be > 0", s)

    def to_dict(self) -> dict[str, Any]:
        """The scenario file's ``[terrain]`` table: the coefficients and the peaks."""
        return {
            **{c: getattr(self, c) for c in PAPER_COEFFICIENTS},
            "peaks": [{"height": p.height, "center": list(p.center), "slope_km": list(p.slope_km)}
                      for p in self.peaks],
        }


class _Eq1(NamedTuple):
    """The numbers of eq. (1) as the analytic surface multiplies and adds them."""

    milli: Tensor | float  # km per m
    a: Tensor | float
    b: Tensor | float
    c: Tensor | float
    d: Tensor | float
    e_plus_g: Tensor | float
    f: Tensor | float


class AnalyticSurface:
    """A :class:`Terrain` on one device and dtype: ``height(x_m, y_m)`` and the pieces of it that
    the fused cost shares with the threat cones (eq. 2 from offsets or squared distances).

    Attributes: ``terrain`` (the data), ``peak_h (K,)`` m, ``peak_xy (K, 2)`` m, ``peak_slope_m
    (K, 2)`` m (``xs, ys`` converted to metres, so that ``(x_m - x0_m) / xs_m`` equals the paper's
    ``(x_km - x0_km) / xs_km``), ``isotropic``.
    """

    def __init__(self, terrain: Terrain, device: torch.device | str | None = None,
                 dtype: torch.dtype = torch.float32) -> None:
        dev = resolve_device(device)
        self.terrain = terrain
        self.device, self.dtype = dev, dtype
        for name in PAPER_COEFFICIENTS:
            setattr(self, name, getattr(terrain, name))
        peaks = terrain.peaks
        k = len(peaks)
        self.peak_h = torch.tensor([p.height for p in peaks], dtype=dtype, device=dev)
        self.peak_xy = torch.tensor([p.center for p in peaks], dtype=dtype, device=dev).reshape(k, 2)
        self.peak_slope_m = torch.tensor(
            [[1000.0 * s for s in p.slope_km] for p in peaks], dtype=dtype, device=dev).reshape(k, 2)
        self.isotropic = terrain.isotropic
        self.lowest_m = 0.0
        # -1 / xs^2 per peak (1/m^2, isotropic peaks): in Python floats, then rounded once to
        # dtype (no float64 needed on the device)
        self.exponent_scale = torch.tensor(
            [-1.0 / (1000.0 * p.slope_km[0]) ** 2 for p in peaks], dtype=dtype, device=dev)
        # eq. (1)'s numbers as 0-dim tensors of this dtype: a Python number costs each operation
        # a conversion to the dtype (2 us of the 4 a small operation takes); the same values
        one = functools.partial(torch.tensor, dtype=dtype, device=dev)
        t = terrain
        self._eq1 = _Eq1(one(1e-3), one(t.a), one(t.b), one(t.c), one(t.d), one(t.e + t.g), one(t.f))
        self._eq1_numbers = _Eq1(1e-3, t.a, t.b, t.c, t.d, t.e + t.g, t.f)
        self._kernel: tuple | None = None

    def kernel_ground(self) -> tuple:
        """What the fused CPU kernel (:mod:`torchiso.uav.fused.kernels`) reads of this ground:
        ``("analytic", coef (22,), peaks (K, 6), isotropic)`` as numpy arrays in this dtype (its
        layout is the kernel's)."""
        if self._kernel is None:
            np_dtype = torch.empty(0, dtype=self.dtype).numpy().dtype
            t = self.terrain
            coef = np.array([t.a, t.b, t.c, t.d, t.e + t.g, t.f, 1e-3, 0.0, 0.0, 0.0, self.base_bound_m,
                             80.0, 0.0, 1.0, 0.5, 1.0 + 1e-5, math.sin(t.a), math.cos(t.a),
                             1 / 6, 1 / 24, 1 / 120, 1 / 720],
                            dtype=np_dtype)
            peaks = np.array([[p.height, p.center[0], p.center[1], 1.0 / (1000.0 * p.slope_km[0]),
                               1.0 / (1000.0 * p.slope_km[1]), 0.0] for p in t.peaks],
                             dtype=np_dtype).reshape(-1, 6)
            self._kernel = ("analytic", coef, peaks, self.isotropic)
        return self._kernel

    @property
    def base_bound_m(self) -> float:
        """A bound on ``|z1|`` everywhere, metres: eq. (1)'s coefficients summed (``|sin| <= 1``),
        with a slack far above float rounding. Where ``z2`` reaches it, eq. (3) is ``z2``."""
        t = self.terrain
        return 1.0 + abs(t.b) + abs(t.c) + abs(t.e + t.g) + abs(t.f) + 1e-3

    def base(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Eq. (1): base terrain ``z1`` in metres at horizontal position ``(x_m, y_m)`` metres.

        ``x_m`` and ``y_m`` broadcast against each other; the result has their broadcast shape.
        """
        x_m, y_m = _broadcast(_tensor(x_m), _tensor(y_m))
        # the surface's 0-dim numbers in its own dtype (a graph being compiled, a gradient and
        # points of another dtype take the Python numbers)
        own = (x_m.dtype == self.dtype and x_m.device == self.device
               and not (torch.compiler.is_compiling() or wants_grad(x_m, y_m)))
        k = self._eq1 if own else self._eq1_numbers
        x, y = x_m * k.milli, y_m * k.milli
        if wants_grad(x, y):
            r = torch.sqrt(x * x + y * y)
            return (torch.sin(y + self.a) + torch.sin(x) * self.b + torch.cos(r * self.d) * self.c
                    + torch.cos(y) * (self.e + self.g) + torch.sin(r * self.f) * self.f)
        r = (x * x).add_(y * y).sqrt_()
        # summed left to right as written, in place on temporaries: this runs at every threat
        # sample of every path
        z = (y + k.a).sin_()
        z.add_(x.sin_().mul_(k.b))
        z.add_((r * k.d).cos_().mul_(k.c))
        z.add_(y.cos_().mul_(k.e_plus_g))  # e cos(y) + g cos(y)
        return z.add_(r.mul_(k.f).sin_().mul_(k.f))

    def peaks_height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Eq. (2): ``z2`` in metres (sum of the Gaussian peaks), broadcast shape of inputs."""
        x_m, y_m = _broadcast(_tensor(x_m), _tensor(y_m))
        if not self.terrain.peaks:
            return torch.zeros_like(x_m)
        centres = self.peak_xy
        # (K, ...) with the peak axis first, so the inner loops run over the contiguous points
        col = (-1,) + (1,) * x_m.dim()
        dx = x_m.unsqueeze(0) - centres[:, 0].view(col)
        dy = y_m.unsqueeze(0) - centres[:, 1].view(col)
        if self.isotropic:
            if wants_grad(dx, dy):
                return self.peaks_from_squared_distance(dx * dx + dy * dy)
            return self.peaks_from_squared_distance(dx.mul_(dx).addcmul_(dy, dy))
        return self.peaks_from_offsets(dx, dy)

    def peaks_from_squared_distance(self, d2_m2: Tensor, scratch: Tensor | None = None) -> Tensor:
        """Eq. (2) for isotropic peaks from the squared horizontal distances ``(K, ...)``
        (m^2) of the points to each peak's centre; ``d2_m2`` is left as it is, and the
        exponents are made in ``scratch`` (a tensor of ``d2_m2``'s shape the caller is done
        with) where one is given.

        Three passes over ``(K, ...)`` where the offsets take seven: the threat cones of eq. (10)
        need the same distances, so the caller computes them once for both."""
        if not self.isotropic:
            raise ValueError("peaks_from_squared_distance: the peaks are not isotropic (xs != ys)")
        col = (-1,) + (1,) * (d2_m2.dim() - 1)
        scale = self.exponent_scale.view(col)
        # exponents beyond 80 clamped, as in peaks_from_offsets; the same product written into
        # memory still in cache rather than a fresh buffer (the pass is bound by memory traffic)
        if scratch is None or wants_grad(d2_m2) or torch.compiler.is_compiling():
            e = torch.mul(d2_m2, scale)
        else:
            e = torch.mul(d2_m2, scale, out=scratch)
        if wants_grad(e):
            return torch.tensordot(self.peak_h, torch.exp(torch.clamp(e, min=-80.0)), dims=1)
        return self._weighted_sum(e.clamp_(min=-80.0).exp_())

    def _weighted_sum(self, e: Tensor) -> Tensor:
        """``sum_k peak_h[k] e[k]`` over the leading peak axis of ``e (K, ...)``."""
        if torch.compiler.is_compiling():
            # a sum the compiler fuses into the loop, where a matrix product would be a
            # separate library call
            return e.mul_(self.peak_h.view((-1,) + (1,) * (e.dim() - 1))).sum(0)
        return torch.tensordot(self.peak_h, e, dims=1)

    def peaks_from_offsets(self, dx_m: Tensor, dy_m: Tensor) -> Tensor:
        """Eq. (2) from the offsets ``(K, ...)`` (metres) of the points to each peak's centre.

        For callers that need the offsets for something else too (the threat cones of eq. 10
        stand on the same peaks). ``dx_m`` and ``dy_m`` are overwritten (unless a gradient is
        asked for).
        """
        inv = 1.0 / self.peak_slope_m
        col = (-1,) + (1,) * (dx_m.dim() - 1)
        if wants_grad(dx_m, dy_m):
            q = (dx_m * inv[:, 0].view(col)) ** 2 + (dy_m * inv[:, 1].view(col)) ** 2
            return torch.tensordot(self.peak_h, torch.exp(-torch.clamp(q, max=80.0)), dims=1)
        q = dx_m.mul_(inv[:, 0].view(col)).square_()
        v = dy_m.mul_(inv[:, 1].view(col))
        # exponents beyond 80 (a peak's contribution below 1e-34 of its height) are clamped: exp
        # of them would land in the float32 subnormal range, which the CPU computes very slowly
        e = q.addcmul_(v, v).clamp_(max=80.0).neg_().exp_()
        return self._weighted_sum(e)

    @property
    def cone_peaks(self) -> tuple[Tensor, Tensor]:
        return self.peak_h, self.peak_xy

    def share_cone_offsets(self, dx_m: Tensor, dy_m: Tensor) -> tuple[Tensor, Tensor]:
        """The cones stand on the peaks of eq. (2): one pass over the offsets ``(K, ...)`` gives
        both the squared distances the cones need and ``z2`` (isotropic peaks take the squared
        distances, others the offsets). ``dx_m``, ``dy_m`` are overwritten."""
        if self.isotropic:
            d2 = dx_m.mul_(dx_m).addcmul_(dy_m, dy_m)
            return d2, self.peaks_from_squared_distance(d2, scratch=dy_m)
        d2 = dx_m.square().addcmul_(dy_m, dy_m)
        return d2, self.peaks_from_offsets(dx_m, dy_m)

    def sample_height(self, x_m: Tensor, y_m: Tensor, peaks_m: Tensor | None) -> Tensor:
        """Eq. (3) with ``z2 = peaks_m`` where the cones' offsets gave it."""
        if peaks_m is None:
            peaks_m = self.peaks_height(x_m, y_m)
        return torch.maximum(self.base(x_m, y_m), peaks_m)

    def depth_below(self, x_m: Tensor, y_m: Tensor, z_m: Tensor, margin_m: float,
                    peaks_m: Tensor | None) -> Tensor:
        """How far each point lies below ``margin_m`` above eq. (3)'s ground, 0 at or above it
        (metres, the shape of the points), with ``z2 = peaks_m`` where the cones' offsets gave it.

        On the CPU eq. (1) runs only at the points where it can change the result: where ``z2``
        is below :attr:`base_bound_m` (elsewhere eq. 3 is ``z2``) and the point lies below that
        bound plus the margin (elsewhere the depth is 0 whatever ``z1`` is). The result is the
        same bit for bit (``docs/MODEL.md``, "The ground")."""
        if peaks_m is None:
            peaks_m = self.peaks_height(x_m, y_m)
        if (x_m.device.type != "cpu" or x_m.numel() < SPARSE_BASE_MIN_POINTS
                or torch.compiler.is_compiling() or wants_grad(x_m, y_m, z_m, peaks_m)):
            # elsewhere a mask's indices cost a device synchronisation or more than they save;
            # compiled, the loop fuses
            return self.sample_height(x_m, y_m, peaks_m).add_(margin_m).sub_(z_m).relu_()
        bound = self.base_bound_m
        # the ceiling in the dtype's rounding, as the depth below adds the margin
        ceiling = torch.full((), bound, dtype=z_m.dtype).add_(margin_m)
        at = ((peaks_m < bound) & (z_m < ceiling)).nonzero(as_tuple=True)
        ground = peaks_m
        if at[0].numel():
            ground[at] = torch.maximum(self.base(x_m[at], y_m[at]), ground[at])
        return ground.add_(margin_m).sub_(z_m).relu_()

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Eq. (3): terrain height ``z = max(z1, z2)`` in metres.

        Args:
            x_m, y_m: horizontal coordinates in metres, any broadcastable shapes; float
                tensors on this surface's device and dtype.
        """
        x_m = _tensor(x_m)
        y_m = _tensor(y_m, like=x_m)
        fast = self._fused_height(x_m, y_m)
        if fast is not None:
            return fast
        return torch.maximum(self.base(x_m, y_m), self.peaks_height(x_m, y_m))

    def _fused_height(self, x_m: Tensor, y_m: Tensor) -> Tensor | None:
        """Eq. (3) by the fused CPU kernel where it can stand in for torch (:mod:`torchiso.uav.
        fused`: large CPU batches, no gradient, in this surface's dtype), else None."""
        if (x_m.device.type != "cpu" or x_m.dtype != self.dtype or y_m.dtype != self.dtype
                or wants_grad(x_m, y_m) or not fused.eligible_tensor(x_m, y_m)):
            return None
        x_m, y_m = torch.broadcast_tensors(x_m, y_m)
        if not fused.wanted(x_m.numel() // fused.POINTS_PER_PATH):
            return None
        _, coef, peaks, _ = self.kernel_ground()
        out = torch.empty(x_m.shape, dtype=self.dtype)
        xs, ys = x_m.reshape(-1).contiguous(), y_m.reshape(-1).contiguous()
        fused.timed_first("analytic_height", fused.load().analytic_height,
                          xs.numpy(), ys.numpy(), coef, peaks, out.view(-1).numpy())
        return out

    def __repr__(self) -> str:
        return f"AnalyticSurface({len(self.terrain.peaks)} peaks, {self.device}, {self.dtype})"
