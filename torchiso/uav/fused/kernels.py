"""The single-path terms of eqs. (1)-(10) as one numba kernel over blocks of paths (CPU).

Computes, per path of ``pts (N, P, 3)`` (metres), what :func:`~torchiso.uav.cost.path.path_terms`
computes in torch: fuel (eq. 5), angle (eq. 6), height (eq. 7), threat (eqs. 8-10, with declared
threat sites), the collision depth and the no-fly depth (samples and free waypoints), in one pass
that keeps each path in registers and L1; and the plane encoding's decoding
(:func:`plane_paths`, the torch decoding's bits). Paths are taken in blocks of :data:`LANES` laid
out as structure of arrays, so that every loop over a block's lanes has one fixed trip count and
vectorises; a short last block repeats its last path, so that every path runs the same
instructions wherever it stands in the batch.

The ground's exact height (eq. 1's five sines and cosines, eq. 2's exponentials) is needed at a
sample only if the sample lies below the clearance over the highest the ground can be there:
``|z1| <= 1 + |b| + |c| + |e + g| + |f|`` and ``z2 <= sum_k h_k / sum_{i<=6} q_k^i / i!``, a
bound of ``exp(-q_k)`` from its series. Everywhere else the depth is exactly 0 and the exact ground is
not evaluated. Likewise per segment of a block: a cone of eq. (10) that no sample in the
segment's box can reach (every sample above its summit, or farther from its axis than its radius
at the box's lowest height plus ``d_Tmin``) adds exactly 0 to the threat and is skipped, its
peak's bound taken once at the box's nearest point (as is a peak's that does not carry a cone, from
:data:`FAR_PEAK_Q` on); and a set of declared zones none of which reaches the box. Derivation
and measurements: ``docs/MODEL.md``, "The fused CPU kernel".
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange, types
from numba.extending import overload

__all__ = ["FAR_PEAK_Q", "FASTMATH", "LANES", "analytic_height", "analytic_terms", "atan2_pos", "exp_neg",
           "grid_height", "grid_terms", "plane_paths", "sincos"]

# -- exp and sin/cos that vectorise ---------------------------------------------------------------
# LLVM calls libm once per lane for math.exp and math.sin (numba has no vector math library here);
# written as range reduction plus a polynomial, they run in the vector registers with the rest of
# the loop. exp_neg(q) = exp(-q) for 0 <= q <= 80: -q = -k ln 2 + r, |r| <= ln 2 / 2, the Taylor
# series of exp(r) to degree 7 (float32) or 13 (float64), times 2^-k as the product of 2^-(2^j)
# over the bits of k (a table would be a gather, which did not vectorise). sincos(v): v = k pi/2 + r
# (Cody-Waite, pi/2 in parts), the series of sin and cos on |r| <= pi/4 to degree 9/8 (float32) or
# 15/16 (float64), then the quadrant k mod 4. Truncation below half an ulp; the argument's dtype
# picks the degree when numba types the call; atan2_pos likewise for the climb angles of eq. (6).
# They live in this file because numba's disk cache notices changes to the kernel's own file only.
# LLVM inlines them (numba's own inlining measured five times the compile time).

#: Paths per block: four AVX-512 vectors of float32, eight of float64.
LANES = 64

#: fastmath without reassociation, which would fold the parts of the range reductions
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}

_LOG2E = 1.0 / math.log(2.0)


def exp_neg(q):  # pragma: no cover - typed by numba
    """``exp(-q)`` for ``0 <= q <= 80``."""
    raise NotImplementedError


def sincos(v):  # pragma: no cover - typed by numba
    """``(sin(v), cos(v))``."""
    raise NotImplementedError


@njit(fastmath=FASTMATH, error_model="numpy")
def _pow2_neg(k, b0, b1, b2, b3, b4, b5, b6, one):
    """``2^-k`` for ``0 <= k < 128``, ``bj = 2^-(2^j)``."""
    p = b0 if k & 1 else one
    p *= b1 if k & 2 else one
    p *= b2 if k & 4 else one
    p *= b3 if k & 8 else one
    p *= b4 if k & 16 else one
    p *= b5 if k & 32 else one
    p *= b6 if k & 64 else one
    return p


def atan2_pos(a, b):  # pragma: no cover - typed by numba
    """``atan2(a, b)`` for ``a, b >= 0``."""
    raise NotImplementedError


@overload(atan2_pos, fastmath=FASTMATH)
def _atan2_pos(a, b):
    # atan(t), t = min / max in [0, 1], reduced to |t| <= tan(pi/8) by atan t = pi/4 + atan((t-1)/(t+1));
    # then pi/2 - that where a > b. float32: Cephes' odd polynomial of atanf; float64: its rational
    # P(z)/Q(z) of atan (reduced at 0.66 as there)
    f32 = a == types.float32
    t = np.float32 if f32 else np.float64
    zero, one = t(0.0), t(1.0)
    quarter, half_pi = t(math.pi / 4), t(math.pi / 2)
    if f32:
        c1, c2, c3, c4 = t(8.05374449538e-2), t(-1.38776856032e-1), t(1.99777106478e-1), t(-3.33329491539e-1)
        cut = t(0.4142135623730950)

        def impl(a, b):
            hi = max(a, b)
            lo = min(a, b)
            x = lo / hi if hi > zero else zero
            big = x > cut
            x = (x - one) / (x + one) if big else x
            z = x * x
            y = (((c1 * z + c2) * z + c3) * z + c4) * z * x + x
            y = y + quarter if big else y
            return half_pi - y if a > b else y
        return impl
    p0, p1, p2, p3, p4 = (t(-8.750608600031904122785e-1), t(-1.615753718733365076637e1),
                          t(-7.500855792314704667340e1), t(-1.228866684490136173410e2),
                          t(-6.485021904942025371773e1))
    q0, q1, q2, q3, q4 = (t(2.485846490142306297962e1), t(1.650270098316988542046e2),
                          t(4.328810604912902668951e2), t(4.853903996359136964868e2),
                          t(1.945506571482613964425e2))
    cut = t(0.66)
    more = t(3.061616997868382943065e-17) * t(0.5)

    def impl64(a, b):
        hi = max(a, b)
        lo = min(a, b)
        x = lo / hi if hi > zero else zero
        big = x > cut
        x = (x - one) / (x + one) if big else x
        z = x * x
        pz = (((p0 * z + p1) * z + p2) * z + p3) * z + p4
        qz = ((((z + q0) * z + q1) * z + q2) * z + q3) * z + q4
        y = x * (z * pz / qz) + x
        y = (y + more) + quarter if big else y
        return half_pi - y if a > b else y
    return impl64


def _whole(f32):
    """The integer type a range reduction's count converts to: int32 for float32, which AVX2
    converts eight lanes at a time (it has no vector conversion to int64, so an int64 count kept
    the loops of eq. 1 scalar: the decoding ran 1.4x slower); int64 for float64, whose four-lane
    conversion to int32 measured no faster than the scalar loop."""
    return np.int32 if f32 else np.int64


def _taylor_exp(degree):
    return [1.0 / math.factorial(i) for i in range(degree + 1)]


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _horner(x, top, rest):
    """``(..((top x + rest[0]) x + rest[1]) ..) x + rest[-1]``: a polynomial, highest degree first
    (a loop over the constant tuple that LLVM unrolls, the dtype's degree set by the tuple)."""
    p = top
    for a in rest:
        p = p * x + a
    return p


@overload(exp_neg, fastmath=FASTMATH)
def _exp_neg(q):
    f32 = q == types.float32
    t = np.float32 if f32 else np.float64
    c = [t(v) for v in _taylor_exp(7 if f32 else 13)]
    top, rest = c[-1], tuple(reversed(c[:-1]))
    log2e = t(_LOG2E)
    # ln 2 in two parts, the first with few bits so that k * ln2_hi is exact
    ln2_hi, ln2_lo = t(0.693145751953125), t(1.42860682030941723212e-6)
    half, one = t(0.5), t(1.0)
    b0, b1, b2, b3, b4, b5, b6 = (t(2.0 ** -(2 ** j)) for j in range(7))
    whole = _whole(f32)

    def impl(q):
        k = np.floor(q * log2e + half)
        r = (k * ln2_hi - q) + k * ln2_lo
        return _horner(r, top, rest) * _pow2_neg(whole(k), b0, b1, b2, b3, b4, b5, b6, one)
    return impl


@overload(sincos, fastmath=FASTMATH)
def _sincos(v):
    f32 = v == types.float32
    t = np.float32 if f32 else np.float64
    two_over_pi, half, one = t(2.0 / math.pi), t(0.5), t(1.0)
    whole = _whole(f32)
    if f32:
        p1, p2, p3 = t(1.5703125), t(4.837512969970703125e-4), t(7.549789948768648e-8)
    else:
        p1, p2, p3 = t(1.57079632673412561417), t(6.07710050650619224932e-11), t(0.0)
    # the series of sin r / r - 1 and cos r - 1 in r^2, to degree 9/8 (float32) or 15/16 (float64)
    s = [t((-1) ** i / math.factorial(2 * i + 1)) for i in range(1, 5 if f32 else 8)]
    c = [t((-1) ** i / math.factorial(2 * i)) for i in range(1, 5 if f32 else 9)]
    s_top, s_rest = s[-1], tuple(reversed(s[:-1]))
    c_top, c_rest = c[-1], tuple(reversed(c[:-1]))

    def impl(v):
        k = np.floor(v * two_over_pi + half)
        r = ((v - k * p1) - k * p2) - k * p3
        r2 = r * r
        sr = r + r * (_horner(r2, s_top, s_rest) * r2)
        cr = one + _horner(r2, c_top, c_rest) * r2
        q = whole(k) & 3
        sw = sr if q & 1 == 0 else cr
        cw = cr if q & 1 == 0 else sr
        sn = sw if q & 2 == 0 else -sw
        cs = cw if (q + 1) & 2 == 0 else -cw
        return sn, cs
    return impl


# -- the kernels ----------------------------------------------------------------------------------
# coef layout (the ground's and the cost's numbers, in the paths' dtype):
#   0..6  a, b, c, d, e + g, f, 1e-3 (km per metre)
#   7     clearance margin (m); 8 cot(theta); 9 d_Tmin (m); 10 the bound of |z1| plus a slack (m)
#   11    80 (the exponent clamp); 12 0; 13 1; 14 0.5; 15 relative slack of the z2 bound
#   16, 17 sin(a), cos(a); 18..21 1/3!, 1/4!, 1/5!, 1/6!
# peaks (K, 6): height h (m), centre x0, y0 (m), 1/xs, 1/ys (1/m), 0
# cones (C, 4): height H (m), axis x, y (m), 1 / xs^2 of its peak (1/m^2, or 0)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _z1(x, y, coef):
    """Eq. (1) at one point, km inside as in torch; ``sin(y + a)`` from the sine and cosine of
    ``y`` that the ``e + g`` term needs anyway."""
    xk = x * coef[6]
    yk = y * coef[6]
    r = math.sqrt(xk * xk + yk * yk)
    sy, cy = sincos(yk)
    sx, _ = sincos(xk)
    _, cd = sincos(r * coef[3])
    sf, _ = sincos(r * coef[5])
    z1 = sy * coef[17] + cy * coef[16]
    z1 += sx * coef[1]
    z1 += cd * coef[2]
    z1 += cy * coef[4]
    z1 += sf * coef[5]
    return z1


@njit(fastmath=FASTMATH, error_model="numpy")
def _ground(x, y, coef, peaks):
    """Eq. (3) at one point, ``max(z1, z2)`` (:func:`_z1`, eq. 2 over ``peaks``)."""
    z1 = _z1(x, y, coef)
    z2 = coef[12]
    for k in range(peaks.shape[0]):
        u = (x - peaks[k, 1]) * peaks[k, 3]
        v = (y - peaks[k, 2]) * peaks[k, 4]
        z2 += peaks[k, 0] * exp_neg(min(u * u + v * v, coef[11]))
    return max(z1, z2)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _exp_series(q, one, c):
    """``sum_{i<=6} q^i / i!  <=  exp(q)`` for ``q >= 0``: ``h / this`` bounds ``h exp(-q)``;
    ``c``: 1/2!, ..., 1/6! as scalars (:func:`_series`)."""
    return one + q * (one + q * (c[0] + q * (c[1] + q * (c[2] + q * (c[3] + q * c[4])))))


@njit(inline="always")
def _series(coef):
    """The factors of :func:`_exp_series` out of ``coef``, as scalars."""
    return coef[14], coef[18], coef[19], coef[20], coef[21]


def eq1_numbers(coef):  # pragma: no cover - typed by numba
    """``coef``'s numbers as eq. (1)'s loop reads them."""
    raise NotImplementedError


@overload(eq1_numbers)
def _eq1_numbers(coef):
    # float32: as scalars, since loads from an array beside the loop's stores need run-time alias
    # checks, which keep LLVM from vectorising the loop (with the int32 count of the reductions
    # it vectorises on AVX2); float64, whose loop stays scalar, reads the array (0.91-0.96x as
    # fast with scalars)
    if coef.dtype != types.float32:
        return lambda coef: coef

    def impl(coef):
        return (coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], coef[6], coef[7], coef[8],
                coef[9], coef[10], coef[11], coef[12], coef[13], coef[14], coef[15], coef[16], coef[17])
    return impl


@njit(fastmath=FASTMATH, error_model="numpy")
def _ground_lanes(xs, ys, out, z2, coef, peaks):
    """:func:`_ground` at the points ``xs, ys (LANES,)`` into ``out``, the loops over the lanes
    innermost so that they vectorise (``z2``: scratch of the same size)."""
    lanes = xs.shape[0]
    c = eq1_numbers(coef)
    for lane in range(lanes):
        out[lane] = _z1(xs[lane], ys[lane], c)
        z2[lane] = coef[12]
    for k in range(peaks.shape[0]):
        h, cx, cy, ix, iy = peaks[k, 0], peaks[k, 1], peaks[k, 2], peaks[k, 3], peaks[k, 4]
        for lane in range(lanes):
            u = (xs[lane] - cx) * ix
            v = (ys[lane] - cy) * iy
            z2[lane] += h * exp_neg(min(u * u + v * v, coef[11]))
    for lane in range(lanes):
        out[lane] = max(out[lane], z2[lane])


@njit(parallel=True, fastmath=FASTMATH, error_model="numpy", cache=True)
def analytic_height(x, y, coef, peaks, out):
    """Eq. (3) at the points ``x, y (N,)`` metres into ``out (N,)``, in blocks of
    :data:`LANES` points (the last one padded with its last point)."""
    n = x.shape[0]
    dt = x.dtype
    for blk in prange((n + LANES - 1) // LANES):
        b0 = blk * LANES
        xs = np.empty(LANES, dt)
        ys = np.empty(LANES, dt)
        zs = np.empty(LANES, dt)
        tmp = np.empty(LANES, dt)
        for lane in range(LANES):
            i = min(b0 + lane, n - 1)
            xs[lane] = x[i]
            ys[lane] = y[i]
        _ground_lanes(xs, ys, zs, tmp, coef, peaks)
        for lane in range(min(LANES, n - b0)):
            out[b0 + lane] = zs[lane]


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _load(pts, ground, safe, b0, px, py, pz, gw, sf, have_ground):
    """A block's paths into structure of arrays; lanes past the batch repeat its last path."""
    n_paths, n_pts = pts.shape[0], pts.shape[1]
    for lane in range(px.shape[1]):
        i = min(b0 + lane, n_paths - 1)
        for p in range(n_pts):
            px[p, lane] = pts[i, p, 0]
            py[p, lane] = pts[i, p, 1]
            pz[p, lane] = pts[i, p, 2]
        if have_ground:
            for w in range(n_pts - 2):
                gw[w, lane] = ground[i, w]
        sf[lane] = safe[i]


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _polyline(px, py, pz, fuel, angle):
    """Eqs. (5)-(6) per lane: segment lengths and climb angles, summed in segment order."""
    lanes = px.shape[1]
    for lane in range(lanes):
        fuel[lane] = 0.0
        angle[lane] = 0.0
    for s in range(px.shape[0] - 1):
        for lane in range(lanes):
            dx = px[s + 1, lane] - px[s, lane]
            dy = py[s + 1, lane] - py[s, lane]
            dz = pz[s + 1, lane] - pz[s, lane]
            fuel[lane] += math.sqrt(dx * dx + dy * dy + dz * dz)
        for lane in range(lanes):
            dx = px[s + 1, lane] - px[s, lane]
            dy = py[s + 1, lane] - py[s, lane]
            dz = pz[s + 1, lane] - pz[s, lane]
            angle[lane] += atan2_pos(abs(dz), math.sqrt(dx * dx + dy * dy))


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _waypoints(px, py, pz, gw, sf, margin, coef, peaks, have_ground, height, depth, tmp):
    """Eq. (7) and the waypoints' collision depth per lane, from the heights above the ground
    (computed here unless ``have_ground``; ``tmp (LANES,)`` scratch)."""
    lanes = px.shape[1]
    zero = coef[12]
    for lane in range(lanes):
        height[lane] = zero
        depth[lane] = zero
    for w in range(px.shape[0] - 2):
        if not have_ground:
            _ground_lanes(px[w + 1], py[w + 1], gw[w], tmp, coef, peaks)
        for lane in range(lanes):
            agl = pz[w + 1, lane] - gw[w, lane]
            height[lane] += abs(agl - sf[lane])
            depth[lane] += max(margin - agl, zero)


# -- declared zones -------------------------------------------------------------------------------
# A zone set as torchiso.uav.zones.ZoneSet.kernel_arrays packs it: circles (K, 3), polygon edges
# (P, E, 9), limits (K + P, 3), flags (2,) [a finite limit, an agl limit]. The signed depth and its
# maximum over the zones as ZoneSet.deepest computes them, on the lanes of a block.

_BIG = 1e18


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _limit(h, z, g, lim, k):
    """``min(h, z - floor, ceiling - z)`` of zone ``k``, its limits over the ground ``g`` if agl."""
    lo, hi = lim[k, 0], lim[k, 1]
    if lim[k, 2] > 0:
        lo += g
        hi += g
    return min(h, min(z - lo, hi - z))


@njit(inline="always")
def _has(zones):
    """The set holds a zone."""
    return zones[0].shape[0] + zones[1].shape[0] > 0


@njit(fastmath=FASTMATH, error_model="numpy")
def _deepest_lanes(xs, ys, zs, gs, zones, out, parity, nearest, zero, one):
    """The largest signed depth over ``zones`` (positive inside) at the points ``xs, ys, zs``
    (metres, ``gs`` the ground under them where a limit is agl) into ``out``; ``parity``,
    ``nearest``: scratch of the lanes' size."""
    circles, edges, lim, flags = zones
    lanes = xs.shape[0]
    limited = flags[0] != 0
    for lane in range(lanes):
        out[lane] = -_BIG
    for k in range(circles.shape[0]):
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        for lane in range(lanes):
            dx = xs[lane] - cx
            dy = ys[lane] - cy
            h = r - math.sqrt(dx * dx + dy * dy)
            if limited:
                h = _limit(h, zs[lane], gs[lane], lim, k)
            out[lane] = max(out[lane], h)
    for q in range(edges.shape[0]):
        for lane in range(lanes):
            parity[lane] = 0
            nearest[lane] = _BIG
        for e in range(edges.shape[1]):
            ax, ay, ex, ey = edges[q, e, 0], edges[q, e, 1], edges[q, e, 2], edges[q, e, 3]
            fx, fy, slope = edges[q, e, 4], edges[q, e, 5], edges[q, e, 6]
            lo, hi = edges[q, e, 7], edges[q, e, 8]
            for lane in range(lanes):
                vx = xs[lane] - ax
                vy = ys[lane] - ay
                # even-odd: the edge spans the point's line (half-open) and crosses east of it
                cross = ys[lane] >= lo and ys[lane] < hi and vx < vy * slope
                parity[lane] += 1 if cross else 0
                t = min(max(vx * fx + vy * fy, zero), one)
                rx = vx - t * ex
                ry = vy - t * ey
                nearest[lane] = min(nearest[lane], rx * rx + ry * ry)
        k = circles.shape[0] + q
        for lane in range(lanes):
            d = math.sqrt(nearest[lane])
            h = d if parity[lane] & 1 else -d
            if limited:
                h = _limit(h, zs[lane], gs[lane], lim, k)
            out[lane] = max(out[lane], h)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _add_depth(xs, ys, zs, gs, zones, plus, acc, d, parity, nearest, zero, one):
    """``acc += max(deepest + plus, 0)`` on the lanes, the deepest over ``zones``."""
    _deepest_lanes(xs, ys, zs, gs, zones, d, parity, nearest, zero, one)
    for lane in range(xs.shape[0]):
        acc[lane] += max(d[lane] + plus, zero)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _scratch(n_pts, dt):
    """A block's arrays: the points ``px, py, pz (P, LANES)``, the ground under the free waypoints
    ``gw``, safth ``sf``, the six terms ``acc``, a sample's ``sx, sy, sz``, the ground there ``gs``
    (zones' agl limits), and the zones' scratch ``d, near, parity``."""
    return (np.empty((n_pts, LANES), dt), np.empty((n_pts, LANES), dt), np.empty((n_pts, LANES), dt),
            np.empty((max(n_pts - 2, 1), LANES), dt), np.empty(LANES, dt), np.empty((6, LANES), dt),
            np.empty(LANES, dt), np.empty(LANES, dt), np.empty(LANES, dt), np.zeros(LANES, dt),
            np.empty(LANES, dt), np.empty(LANES, dt), np.empty(LANES, np.int64))


@njit(inline="always")
def _zone_ground(sites, no_fly):
    """A zone's limit is agl: the ground is needed at every sample."""
    return (_has(sites) and sites[3][1] != 0) or (_has(no_fly) and no_fly[3][1] != 0)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _start_block(px, py, pz, gw, acc, no_fly, nf_margin, d, parity, near, zero, one):
    """The threat and no-fly sums set to 0, then the no-fly depth at the free waypoints."""
    for lane in range(LANES):
        acc[3, lane] = zero
        acc[5, lane] = zero
    if _has(no_fly):
        for w in range(px.shape[0] - 2):
            _add_depth(px[w + 1], py[w + 1], pz[w + 1], gw[w], no_fly, nf_margin, acc[5], d, parity,
                       near, zero, one)


#: A peak whose scaled squared distance ``q`` from a segment's box is at least this (three
#: e-folding widths) enters eq. (2)'s bound once for the segment, at the box's nearest point:
#: ``h / sum_{i<=6} q^i / i! <= 6e-4 h`` there.
FAR_PEAK_Q = 9.0
#: Relative safety of the segment tests (:func:`_far_cone`): far above float64's and float32's
#: rounding of the distances and heights they compare.
_CULL_SLACK = 1e-4


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _segment_box(px, py, pz, s, zero):
    """The box of segment ``s`` over a block's lanes: ``x, y`` bounds and the lowest height
    (metres); every sample between its ends lies in it, up to the rounding of the samples."""
    lanes = px.shape[1]
    xlo, xhi = px[s, 0], px[s, 0]
    ylo, yhi = py[s, 0], py[s, 0]
    zlo = pz[s, 0]
    for e in range(s, s + 2):
        for lane in range(lanes):
            xlo = min(xlo, px[e, lane])
            xhi = max(xhi, px[e, lane])
            ylo = min(ylo, py[e, lane])
            yhi = max(yhi, py[e, lane])
            zlo = min(zlo, pz[e, lane])
    return xlo, xhi, ylo, yhi, zlo


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _box_offsets(box, cx, cy, zero):
    """The offsets ``(|dx|, |dy|)`` from ``(cx, cy)`` to the nearest point of ``box``."""
    xlo, xhi, ylo, yhi = box[0], box[1], box[2], box[3]
    return max(max(xlo - cx, cx - xhi), zero), max(max(ylo - cy, cy - yhi), zero)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _far_cone(box, h, cx, cy, d_min, cot, zero):
    """Whether cone ``(h, cx, cy)`` of eq. (10) adds nothing at any sample of ``box``: every sample
    lies above its summit, or farther from its axis than its radius at the box's lowest height
    plus ``d_Tmin``, with :data:`_CULL_SLACK` to spare. Its terms there are then exactly 0."""
    zlo = box[4]
    if zlo - h > _CULL_SLACK * (abs(h) + abs(zlo)):
        return True
    ox, oy = _box_offsets(box, cx, cy, zero)
    dist = math.sqrt(ox * ox + oy * oy)
    reach = d_min + cot * max(h - zlo, zero)
    scale = dist + reach + abs(cx) + abs(cy) + abs(box[0]) + abs(box[1]) + abs(box[2]) + abs(box[3])
    return dist - reach > _CULL_SLACK * scale


@njit(fastmath=FASTMATH, error_model="numpy")
def _polygon_boxes(zones, out):
    """``out (P, 4)``: each polygon's box ``x``, ``y`` bounds from its real edges' starts (every
    vertex starts one edge; a padding edge has no ``y`` range below :data:`_BIG`)."""
    edges = zones[1]
    for q in range(edges.shape[0]):
        out[q, 0], out[q, 1], out[q, 2], out[q, 3] = _BIG, -_BIG, _BIG, -_BIG
        for e in range(edges.shape[1]):
            if edges[q, e, 7] < _BIG * 0.5:
                ax, ay = edges[q, e, 0], edges[q, e, 1]
                out[q, 0] = min(out[q, 0], ax)
                out[q, 1] = max(out[q, 1], ax)
                out[q, 2] = min(out[q, 2], ay)
                out[q, 3] = max(out[q, 3], ay)


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _zones_reach(box, zones, polygon_boxes, plus, zero):
    """Whether a zone of ``zones`` can give ``depth + plus > 0`` at a point of ``box``: a circle
    whose radius plus ``plus`` reaches the box, or a polygon whose box does, with
    :data:`_CULL_SLACK` to spare. Outside every zone's reach ``max(depth + plus, 0)`` is exactly 0
    (a floor or ceiling only lowers the depth)."""
    circles = zones[0]
    size = abs(box[0]) + abs(box[1]) + abs(box[2]) + abs(box[3])
    for k in range(circles.shape[0]):
        ox, oy = _box_offsets(box, circles[k, 0], circles[k, 1], zero)
        gap = math.sqrt(ox * ox + oy * oy) - circles[k, 2] - plus
        scale = size + abs(circles[k, 0]) + abs(circles[k, 1]) + abs(circles[k, 2]) + abs(plus)
        if not gap > _CULL_SLACK * scale:
            return True
    for q in range(polygon_boxes.shape[0]):
        pb = polygon_boxes[q]
        xlo, xhi, ylo, yhi = pb[0], pb[1], pb[2], pb[3]
        ox = max(max(xlo - box[1], box[0] - xhi), zero)
        oy = max(max(ylo - box[3], box[2] - yhi), zero)
        gap = math.sqrt(ox * ox + oy * oy) - plus
        scale = size + abs(xlo) + abs(xhi) + abs(ylo) + abs(yhi) + abs(plus)
        if not gap > _CULL_SLACK * scale:
            return True
    return False


@njit(parallel=True, fastmath=FASTMATH, error_model="numpy", cache=True)
def analytic_terms(pts, ground, have_ground, safe, frac, coef, peaks, cones, shared, sites, no_fly,
                   nf_margin, out):
    """The six path terms of ``pts (N, P, 3)`` over eqs. (1)-(3)'s terrain into ``out (6, N)``:
    fuel, angle, height, threat, collision depth, no-fly depth. ``ground (N, P-2)``: the heights
    under the free waypoints if ``have_ground``; ``safe (N,)`` safth; ``frac (m,)`` the sample
    fractions; ``cones (C, 4)``: ``(H, x, y, 1/xs^2)`` per cone; ``shared``: the cones stand on the
    (isotropic) peaks, the same rows in the same order; ``sites``, ``no_fly``: the declared zones
    (``ZoneSet.kernel_arrays``, empty for none), ``nf_margin`` the no-fly margin (m)."""
    n_paths, n_pts = pts.shape[0], pts.shape[1]
    dt = pts.dtype
    n_blocks = (n_paths + LANES - 1) // LANES
    margin, cot, d_min, z1_max = coef[7], coef[8], coef[9], coef[10]
    zero, one, slack = coef[12], coef[13], coef[15]
    series = _series(coef)
    any_sites, any_no_fly, zone_ground = _has(sites), _has(no_fly), _zone_ground(sites, no_fly)
    site_boxes, no_fly_boxes = np.empty((sites[1].shape[0], 4), dt), np.empty((no_fly[1].shape[0], 4), dt)
    _polygon_boxes(sites, site_boxes)
    _polygon_boxes(no_fly, no_fly_boxes)
    for blk in prange(n_blocks):
        b0 = blk * LANES
        px, py, pz, gw, sf, acc, sx, sy, sz, gs, d, near, parity = _scratch(n_pts, dt)
        thr = np.empty(LANES, dt)
        top = np.empty(LANES, dt)
        near_cones = np.empty(cones.shape[0], np.int64)
        near_peaks = np.empty(peaks.shape[0], np.int64)
        _load(pts, ground, safe, b0, px, py, pz, gw, sf, have_ground)
        _polyline(px, py, pz, acc[0], acc[1])
        _waypoints(px, py, pz, gw, sf, margin, coef, peaks, have_ground, acc[2], acc[4], thr)
        _start_block(px, py, pz, gw, acc, no_fly, nf_margin, d, parity, near, zero, one)
        for s in range(n_pts - 1):
            # the cones that can add to a sample of this segment, and the part of eq. (2)'s
            # bound that the others give at the box's nearest point (module docstring)
            box = _segment_box(px, py, pz, s, zero)
            sites_here = any_sites and _zones_reach(box, sites, site_boxes, zero, zero)
            no_fly_here = any_no_fly and _zones_reach(box, no_fly, no_fly_boxes, nf_margin, zero)
            base = zero
            n_near = 0
            for k in range(cones.shape[0]):
                h, cx, cy = cones[k, 0], cones[k, 1], cones[k, 2]
                if _far_cone(box, h, cx, cy, d_min, cot, zero):
                    if shared:
                        ox, oy = _box_offsets(box, cx, cy, zero)
                        base += h / _exp_series((ox * ox + oy * oy) * cones[k, 3], one, series)
                else:
                    near_cones[n_near] = k
                    n_near += 1
            n_peaks = 0
            if not shared:
                for k in range(peaks.shape[0]):
                    ox, oy = _box_offsets(box, peaks[k, 1], peaks[k, 2], zero)
                    u, v = ox * peaks[k, 3], oy * peaks[k, 4]
                    q = u * u + v * v
                    if q >= FAR_PEAK_Q:
                        base += peaks[k, 0] / _exp_series(q, one, series)
                    else:
                        near_peaks[n_peaks] = k
                        n_peaks += 1
            for j in range(frac.shape[0]):
                f = frac[j]
                for lane in range(LANES):
                    sx[lane] = px[s, lane] + (px[s + 1, lane] - px[s, lane]) * f
                    sy[lane] = py[s, lane] + (py[s + 1, lane] - py[s, lane]) * f
                    sz[lane] = pz[s, lane] + (pz[s + 1, lane] - pz[s, lane]) * f
                    thr[lane] = zero
                    top[lane] = base
                # the threat cones of eqs. (9)-(10), and where they stand on the peaks the bound
                # of eq. (2) from the same squared distances
                if shared:
                    for c in range(n_near):
                        k = near_cones[c]
                        h, cx, cy, i2 = cones[k, 0], cones[k, 1], cones[k, 2], cones[k, 3]
                        for lane in range(LANES):
                            dx = sx[lane] - cx
                            dy = sy[lane] - cy
                            d2 = dx * dx + dy * dy
                            below = h - sz[lane]
                            t = d_min - math.sqrt(d2) + cot * below
                            t = t if t > zero else zero
                            thr[lane] += t if below > zero else zero
                            top[lane] += h / _exp_series(d2 * i2, one, series)
                else:
                    for c in range(n_near):
                        k = near_cones[c]
                        h, cx, cy = cones[k, 0], cones[k, 1], cones[k, 2]
                        for lane in range(LANES):
                            dx = sx[lane] - cx
                            dy = sy[lane] - cy
                            below = h - sz[lane]
                            t = d_min - math.sqrt(dx * dx + dy * dy) + cot * below
                            t = t if t > zero else zero
                            thr[lane] += t if below > zero else zero
                    for c in range(n_peaks):
                        k = near_peaks[c]
                        h, cx, cy, ix, iy = peaks[k, 0], peaks[k, 1], peaks[k, 2], peaks[k, 3], peaks[k, 4]
                        for lane in range(LANES):
                            u = (sx[lane] - cx) * ix
                            v = (sy[lane] - cy) * iy
                            top[lane] += h / _exp_series(u * u + v * v, one, series)
                if zone_ground and (sites_here or no_fly_here):  # an agl limit: the exact ground
                    _ground_lanes(sx, sy, gs, d, coef, peaks)
                if sites_here:
                    _add_depth(sx, sy, sz, gs, sites, zero, thr, d, parity, near, zero, one)
                if no_fly_here:
                    _add_depth(sx, sy, sz, gs, no_fly, nf_margin, acc[5], d, parity, near, zero, one)
                # the exact ground only below the clearance over its bound (module docstring);
                # counted first, so that the branchy loop runs only where a lane needs it
                low = 0
                for lane in range(LANES):
                    acc[3, lane] += thr[lane]
                    top[lane] = sz[lane] - (max(top[lane] * slack, z1_max) + margin)
                    low += 1 if top[lane] < zero else 0
                if low > 0:
                    for lane in range(LANES):
                        if top[lane] < zero:
                            g = _ground(sx[lane], sy[lane], coef, peaks)
                            acc[4, lane] += max(g + margin - sz[lane], zero)
        for lane in range(min(LANES, n_paths - b0)):
            for t in range(6):
                out[t, b0 + lane] = acc[t, lane]


@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _bilinear(x, y, grid, geo):
    """The grid's bilinear height at one point: :func:`~torchiso.uav.ground.grid.bilinear_sample`
    after the affine pixel map, clamped to the border as there."""
    u = (x - geo[0]) * geo[2]
    v = (y - geo[1]) * geo[2]
    col = geo[3] + geo[4] * u + geo[5] * v
    row = geo[6] + geo[7] * u + geo[8] * v
    col = min(max(col, geo[9]), geo[10])
    row = min(max(row, geo[9]), geo[11])
    c0 = min(np.floor(col), geo[12])
    r0 = min(np.floor(row), geo[13])
    tc = col - c0
    tr = row - r0
    ci, ri = int(c0), int(r0)
    v00 = grid[ri, ci]
    v01 = grid[ri, ci + 1]
    v10 = grid[ri + 1, ci]
    v11 = grid[ri + 1, ci + 1]
    top = v00 + tc * (v01 - v00)
    bottom = v10 + tc * (v11 - v10)
    return top + tr * (bottom - top)


@njit(fastmath=FASTMATH, error_model="numpy")
def _bilinear_lanes(xs, ys, out, grid, geo):
    """:func:`_bilinear` at the points ``xs, ys (LANES,)`` into ``out``, with the height kernels'
    floating-point flags whatever the caller's."""
    for lane in range(xs.shape[0]):
        out[lane] = _bilinear(xs[lane], ys[lane], grid, geo)


@njit(parallel=True, fastmath=FASTMATH, error_model="numpy", cache=True)
def grid_height(x, y, grid, geo, out):
    """The grid's bilinear height at the points ``x, y (N,)`` metres into ``out (N,)``."""
    for i in prange(x.shape[0]):
        out[i] = _bilinear(x[i], y[i], grid, geo)


@njit(parallel=True, fastmath=FASTMATH, error_model="numpy", cache=True)
def grid_terms(pts, ground, have_ground, safe, frac, coef, grid, geo, highest, no_peaks, sites, no_fly,
               nf_margin, out):
    """:func:`analytic_terms` over an elevation grid (no cones): ``grid (rows, cols)`` metres,
    ``geo`` the affine pixel map (centre x, y, 1/scale, col and row coefficients) and the clamps
    (0, cols - 1, rows - 1, cols - 2, rows - 2),
    ``highest`` its highest height (m), above which plus the margin no sample is checked;
    ``no_peaks (0, 6)``."""
    n_paths, n_pts = pts.shape[0], pts.shape[1]
    dt = pts.dtype
    n_blocks = (n_paths + LANES - 1) // LANES
    margin, zero, one = coef[7], coef[12], coef[13]
    any_sites, any_no_fly, zone_ground = _has(sites), _has(no_fly), _zone_ground(sites, no_fly)
    site_boxes, no_fly_boxes = np.empty((sites[1].shape[0], 4), dt), np.empty((no_fly[1].shape[0], 4), dt)
    _polygon_boxes(sites, site_boxes)
    _polygon_boxes(no_fly, no_fly_boxes)
    for blk in prange(n_blocks):
        b0 = blk * LANES
        px, py, pz, gw, sf, acc, sx, sy, sz, gs, d, near, parity = _scratch(n_pts, dt)
        _load(pts, ground, safe, b0, px, py, pz, gw, sf, have_ground)
        _polyline(px, py, pz, acc[0], acc[1])
        if not have_ground:
            for w in range(n_pts - 2):
                for lane in range(LANES):
                    gw[w, lane] = _bilinear(px[w + 1, lane], py[w + 1, lane], grid, geo)
        _waypoints(px, py, pz, gw, sf, margin, coef, no_peaks, True, acc[2], acc[4], sf)
        _start_block(px, py, pz, gw, acc, no_fly, nf_margin, d, parity, near, zero, one)
        for s in range(n_pts - 1):
            box = _segment_box(px, py, pz, s, zero)
            sites_here = any_sites and _zones_reach(box, sites, site_boxes, zero, zero)
            no_fly_here = any_no_fly and _zones_reach(box, no_fly, no_fly_boxes, nf_margin, zero)
            for j in range(frac.shape[0]):
                f = frac[j]
                low = 0
                for lane in range(LANES):
                    sx[lane] = px[s, lane] + (px[s + 1, lane] - px[s, lane]) * f
                    sy[lane] = py[s, lane] + (py[s + 1, lane] - py[s, lane]) * f
                    sz[lane] = pz[s, lane] + (pz[s + 1, lane] - pz[s, lane]) * f
                    low += 1 if sz[lane] < highest + margin else 0
                if low > 0:
                    # every lane, with no branch in the lanes' loop: above the grid's
                    # highest plus the margin the depth is 0 all the same
                    for lane in range(LANES):
                        g = _bilinear(sx[lane], sy[lane], grid, geo)
                        acc[4, lane] += max(g + margin - sz[lane], zero)
                if sites_here or no_fly_here:
                    if zone_ground:
                        _bilinear_lanes(sx, sy, gs, grid, geo)
                    if sites_here:
                        _add_depth(sx, sy, sz, gs, sites, zero, acc[3], d, parity, near, zero, one)
                    if no_fly_here:
                        _add_depth(sx, sy, sz, gs, no_fly, nf_margin, acc[5], d, parity, near, zero, one)
        for lane in range(min(LANES, n_paths - b0)):
            for t in range(6):
                out[t, b0 + lane] = acc[t, lane]


# -- decoding ---------------------------------------------------------------------------------
# The plane encoding's waypoints (torchiso.uav.encoding.PlaneEncoding) in the same floating-point
# operations as its torch formulation: strict IEEE here (no contraction into fused multiply-adds),
# the ground by the height kernels' own routines, so that a decoded path has the bits of the torch
# decoding followed by analytic_height or grid_height.


@njit(parallel=True, error_model="numpy", cache=True)
def plane_paths(x, inner, base, normal, ends, zmax, kind, coef, peaks, grid, geo, paths, ground):
    """Decision vectors ``x (R, 2n)`` (lateral offsets, then altitudes) -> ``paths (R, n+2, 3)``
    and ``ground (R, n)`` in place. Row ``r`` flies UAV ``u = (r // inner) % U``: ``base (U, n,
    2)`` its points on ``S -> E`` at ``t_k``, ``normal (U, 2)`` the left unit normal, ``ends (U, 2,
    3)`` ``S`` and ``E``. ``kind`` 0: altitudes above eqs. (1)-(3)'s terrain (``coef``,
    ``peaks``), 1: above the grid (``grid``, ``geo``), 2: absolute (``ground`` untouched);
    above terrain, ``z = min(ground + a, zmax)``. Rows in blocks of :data:`LANES`, the last one
    padded with its last row."""
    n_rows = x.shape[0]
    n = ground.shape[1]
    n_uavs = base.shape[0]
    dt = x.dtype
    for blk in prange((n_rows + LANES - 1) // LANES):
        b0 = blk * LANES
        xs = np.empty(LANES, dt)
        ys = np.empty(LANES, dt)
        zs = np.empty(LANES, dt)
        tmp = np.empty(LANES, dt)
        uav = np.empty(LANES, np.int64)
        for lane in range(LANES):
            uav[lane] = (min(b0 + lane, n_rows - 1) // inner) % n_uavs
        for k in range(n):
            for lane in range(LANES):
                i = min(b0 + lane, n_rows - 1)
                u = uav[lane]
                off = x[i, k]
                xs[lane] = base[u, k, 0] + off * normal[u, 0]
                ys[lane] = base[u, k, 1] + off * normal[u, 1]
            if kind == 0:
                _ground_lanes(xs, ys, zs, tmp, coef, peaks)
            elif kind == 1:
                _bilinear_lanes(xs, ys, zs, grid, geo)
            for lane in range(min(LANES, n_rows - b0)):
                i = b0 + lane
                alt = x[i, n + k]
                paths[i, k + 1, 0] = xs[lane]
                paths[i, k + 1, 1] = ys[lane]
                if kind == 2:
                    paths[i, k + 1, 2] = alt
                else:
                    ground[i, k] = zs[lane]
                    paths[i, k + 1, 2] = min(zs[lane] + alt, zmax)
        for lane in range(min(LANES, n_rows - b0)):
            i = b0 + lane
            u = uav[lane]
            for c in range(3):
                paths[i, 0, c] = ends[u, 0, c]
                paths[i, n + 1, c] = ends[u, 1, c]


def threading_layer() -> str:
    """The threading layer numba chose (after a first parallel call)."""
    return numba.threading_layer()
