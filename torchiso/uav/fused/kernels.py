"""The single-path terms of eqs. (1)-(10) as one numba kernel over blocks of paths (CPU).

Computes, per path of ``pts (N, P, 3)`` (metres), what :func:`~torchiso.uav.cost.path.path_terms`
computes in torch: fuel (eq. 5), angle (eq. 6), height (eq. 7), threat (eqs. 8-10) and the
collision depth (samples and free waypoints), in one pass that keeps each path in registers and
L1. Paths are taken in blocks of :data:`LANES` laid out as structure of arrays, so that every loop
over a block's lanes has one fixed trip count and vectorises; a short last block repeats its last
path, so that every path runs the same instructions wherever it stands in the batch.

The ground's exact height (eq. 1's five sines and cosines, eq. 2's exponentials) is needed at a
sample only if the sample lies below the clearance over the highest the ground can be there:
``|z1| <= 1 + |b| + |c| + |e + g| + |f|`` and ``z2 <= sum_k h_k / (1 + q_k + q_k^2 / 2)``, a bound
of ``exp(-q_k)`` from its series. Everywhere else the depth is exactly 0 and the exact ground is
not evaluated. Derivation and measurements: ``docs/MODEL.md``, "The fused CPU kernel".
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

__all__ = ["LANES", "analytic_height", "analytic_terms", "grid_terms"]

#: Paths per block: four AVX-512 vectors of float32, eight of float64.
LANES = 64

# coef layout (the ground's and the cost's numbers, in the paths' dtype):
#   0..6  a, b, c, d, e + g, f, 1e-3 (km per metre)
#   7     clearance margin (m); 8 cot(theta); 9 d_Tmin (m); 10 the bound of |z1| plus a slack (m)
#   11    80 (the exponent clamp); 12 0; 13 1; 14 0.5; 15 relative slack of the z2 bound
# peaks (K, 6): height h (m), centre x0, y0 (m), 1/xs, 1/ys (1/m), 0
# cones (C, 3): height H (m), axis x, y (m)


@njit(inline="always", fastmath=True)
def _ground(x, y, coef, peaks):
    """Eq. (3) at one point, ``max(z1, z2)``: the torch formulas' order, km inside for eq. 1."""
    xk = x * coef[6]
    yk = y * coef[6]
    r = math.sqrt(xk * xk + yk * yk)
    z1 = math.sin(yk + coef[0])
    z1 += math.sin(xk) * coef[1]
    z1 += math.cos(r * coef[3]) * coef[2]
    z1 += math.cos(yk) * coef[4]
    z1 += math.sin(r * coef[5]) * coef[5]
    z2 = coef[12]
    for k in range(peaks.shape[0]):
        u = (x - peaks[k, 1]) * peaks[k, 3]
        v = (y - peaks[k, 2]) * peaks[k, 4]
        q = min(u * u + v * v, coef[11])
        z2 += peaks[k, 0] * math.exp(-q)
    return max(z1, z2)


@njit(parallel=True, fastmath=True, cache=True)
def analytic_height(x, y, coef, peaks, out):
    """Eq. (3) at the points ``x, y (N,)`` metres into ``out (N,)``."""
    n = x.shape[0]
    for i in prange(n):
        out[i] = _ground(x[i], y[i], coef, peaks)


@njit(inline="always", fastmath=True)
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


@njit(inline="always", fastmath=True)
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
            angle[lane] += math.atan2(abs(dz), math.sqrt(dx * dx + dy * dy))


@njit(inline="always", fastmath=True)
def _waypoints(px, py, pz, gw, sf, margin, coef, peaks, have_ground, height, depth):
    """Eq. (7) and the waypoints' collision depth per lane, from the heights above the ground."""
    lanes = px.shape[1]
    zero = coef[12]
    for lane in range(lanes):
        height[lane] = zero
        depth[lane] = zero
    for w in range(px.shape[0] - 2):
        if not have_ground:
            for lane in range(lanes):
                gw[w, lane] = _ground(px[w + 1, lane], py[w + 1, lane], coef, peaks)
        for lane in range(lanes):
            agl = pz[w + 1, lane] - gw[w, lane]
            height[lane] += abs(agl - sf[lane])
            depth[lane] += max(margin - agl, zero)


@njit(parallel=True, fastmath=True, cache=True)
def analytic_terms(pts, ground, have_ground, safe, frac, coef, peaks, cones, shared, out):
    """The five path terms of ``pts (N, P, 3)`` over eqs. (1)-(3)'s terrain into ``out (5, N)``:
    fuel, angle, height, threat, collision depth. ``ground (N, P-2)``: the heights under the free
    waypoints if ``have_ground``; ``safe (N,)`` safth; ``frac (m,)`` the sample fractions;
    ``shared``: the cones stand on the peaks (``cones`` rows equal ``peaks``' first columns)."""
    n_paths, n_pts = pts.shape[0], pts.shape[1]
    dt = pts.dtype
    n_blocks = (n_paths + LANES - 1) // LANES
    margin, cot, d_min, z1_max = coef[7], coef[8], coef[9], coef[10]
    zero, one, half, slack = coef[12], coef[13], coef[14], coef[15]
    for blk in prange(n_blocks):
        b0 = blk * LANES
        px = np.empty((n_pts, LANES), dt)
        py = np.empty((n_pts, LANES), dt)
        pz = np.empty((n_pts, LANES), dt)
        gw = np.empty((max(n_pts - 2, 1), LANES), dt)
        sf = np.empty(LANES, dt)
        acc = np.empty((5, LANES), dt)
        sx = np.empty(LANES, dt)
        sy = np.empty(LANES, dt)
        sz = np.empty(LANES, dt)
        thr = np.empty(LANES, dt)
        top = np.empty(LANES, dt)
        _load(pts, ground, safe, b0, px, py, pz, gw, sf, have_ground)
        _polyline(px, py, pz, acc[0], acc[1])
        _waypoints(px, py, pz, gw, sf, margin, coef, peaks, have_ground, acc[2], acc[4])
        for lane in range(LANES):
            acc[3, lane] = zero
        for s in range(n_pts - 1):
            for j in range(frac.shape[0]):
                f = frac[j]
                for lane in range(LANES):
                    sx[lane] = px[s, lane] + (px[s + 1, lane] - px[s, lane]) * f
                    sy[lane] = py[s, lane] + (py[s + 1, lane] - py[s, lane]) * f
                    sz[lane] = pz[s, lane] + (pz[s + 1, lane] - pz[s, lane]) * f
                    thr[lane] = zero
                    top[lane] = zero
                # the threat cones of eqs. (9)-(10), with the bound of eq. (2) from the same
                # squared distances where the cones stand on the peaks
                for k in range(cones.shape[0]):
                    h, cx, cy = cones[k, 0], cones[k, 1], cones[k, 2]
                    if shared:
                        i2 = peaks[k, 3] * peaks[k, 3]
                        for lane in range(LANES):
                            dx = sx[lane] - cx
                            dy = sy[lane] - cy
                            d2 = dx * dx + dy * dy
                            below = h - sz[lane]
                            t = d_min - math.sqrt(d2) + cot * below
                            t = t if t > zero else zero
                            thr[lane] += t if below > zero else zero
                            q = d2 * i2
                            top[lane] += h / (one + q * (one + half * q))
                    else:
                        for lane in range(LANES):
                            dx = sx[lane] - cx
                            dy = sy[lane] - cy
                            below = h - sz[lane]
                            t = d_min - math.sqrt(dx * dx + dy * dy) + cot * below
                            t = t if t > zero else zero
                            thr[lane] += t if below > zero else zero
                if not shared:
                    for k in range(peaks.shape[0]):
                        h, cx, cy, ix, iy = peaks[k, 0], peaks[k, 1], peaks[k, 2], peaks[k, 3], peaks[k, 4]
                        for lane in range(LANES):
                            u = (sx[lane] - cx) * ix
                            v = (sy[lane] - cy) * iy
                            q = u * u + v * v
                            top[lane] += h / (one + q * (one + half * q))
                for lane in range(LANES):
                    acc[3, lane] += thr[lane]
                # the exact ground only below the clearance over its bound (module docstring)
                for lane in range(LANES):
                    bound = max(top[lane] * slack, z1_max)
                    if sz[lane] < bound + margin:
                        g = _ground(sx[lane], sy[lane], coef, peaks)
                        acc[4, lane] += max(g + margin - sz[lane], zero)
        for lane in range(min(LANES, n_paths - b0)):
            for t in range(5):
                out[t, b0 + lane] = acc[t, lane]


@njit(inline="always", fastmath=True)
def _bilinear(x, y, grid, geo):
    """The grid's bilinear height at one point: :func:`~torchiso.uav.ground.grid.bilinear_sample`
    after the affine pixel map, clamped to the border as there."""
    u = (x - geo[0]) * geo[2]
    v = (y - geo[1]) * geo[2]
    col = geo[3] + geo[4] * u + geo[5] * v
    row = geo[6] + geo[7] * u + geo[8] * v
    col = min(max(col, geo[9]), geo[10])
    row = min(max(row, geo[9]), geo[11])
    c0 = min(math.floor(col), geo[12])
    r0 = min(math.floor(row), geo[13])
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


@njit(parallel=True, fastmath=True, cache=True)
def grid_terms(pts, ground, have_ground, safe, frac, coef, grid, geo, highest, no_peaks, out):
    """:func:`analytic_terms` over an elevation grid (no cones): ``grid (rows, cols)`` metres,
    ``geo`` the affine pixel map (centre x, y, 1/scale, col and row coefficients) and the clamps
    (0, cols - 1, rows - 1, cols - 2, rows - 2),
    ``highest`` its highest height (m), above which plus the margin no sample is checked;
    ``no_peaks (0, 6)``."""
    n_paths, n_pts = pts.shape[0], pts.shape[1]
    dt = pts.dtype
    n_blocks = (n_paths + LANES - 1) // LANES
    margin, zero = coef[7], coef[12]
    for blk in prange(n_blocks):
        b0 = blk * LANES
        px = np.empty((n_pts, LANES), dt)
        py = np.empty((n_pts, LANES), dt)
        pz = np.empty((n_pts, LANES), dt)
        gw = np.empty((max(n_pts - 2, 1), LANES), dt)
        sf = np.empty(LANES, dt)
        acc = np.empty((5, LANES), dt)
        _load(pts, ground, safe, b0, px, py, pz, gw, sf, have_ground)
        _polyline(px, py, pz, acc[0], acc[1])
        if not have_ground:
            for w in range(n_pts - 2):
                for lane in range(LANES):
                    gw[w, lane] = _bilinear(px[w + 1, lane], py[w + 1, lane], grid, geo)
        _waypoints(px, py, pz, gw, sf, margin, coef, no_peaks, True, acc[2], acc[4])
        for lane in range(LANES):
            acc[3, lane] = zero
        for s in range(n_pts - 1):
            for j in range(frac.shape[0]):
                f = frac[j]
                for lane in range(LANES):
                    z = pz[s, lane] + (pz[s + 1, lane] - pz[s, lane]) * f
                    if z < highest + margin:
                        x = px[s, lane] + (px[s + 1, lane] - px[s, lane]) * f
                        y = py[s, lane] + (py[s + 1, lane] - py[s, lane]) * f
                        g = _bilinear(x, y, grid, geo)
                        acc[4, lane] += max(g + margin - z, zero)
        for lane in range(min(LANES, n_paths - b0)):
            for t in range(5):
                out[t, b0 + lane] = acc[t, lane]


def threading_layer() -> str:
    """The threading layer numba chose (after a first parallel call)."""
    return numba.threading_layer()
