"""This CPU's rates of exp, sin/cos, sqrt, atan2 and FLOPs (numba, one thread), and what they imply
for case 3's fitness.

Usage: python experiments/speed/cpu_limit.py [--cores 2]

Each rate is the best of five passes over 2^20 values, through libm (``math.exp``, one call per
value: what LLVM emits without a vector math library) and through the fused kernel's own
vectorising polynomials (``torchiso.uav.fused.kernels``: ``exp_neg``, ``sincos``), float32 and
float64. The implied limit is ``cores / sum_i(count_i / rate_i)`` paths per second for two counts
per path: the direct formulation (eqs. 1-3 at every sample and waypoint: 720 exp, 600 sin/cos,
about 800 sqrt, 11 atan2 and 15,000 other flops) and the fused kernel's (the exact ground at the
waypoints and at the samples near it only; the counts are its loops').
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
import torch
from numba import njit

from torchiso.uav.fused.kernels import FASTMATH, exp_neg, sincos

N = 1 << 20
NUMBA = {"fastmath": FASTMATH, "error_model": "numpy"}


@njit(**NUMBA)
def _exp_libm(a, out):
    for i in range(a.shape[0]):
        out[i] = math.exp(-a[i])


@njit(**NUMBA)
def _exp_poly(a, out):
    for i in range(a.shape[0]):
        out[i] = exp_neg(a[i])


@njit(**NUMBA)
def _sin_libm(a, out):
    for i in range(a.shape[0]):
        out[i] = math.sin(a[i])


@njit(**NUMBA)
def _sincos_poly(a, out):
    for i in range(a.shape[0]):
        s, c = sincos(a[i])
        out[i] = s + c


@njit(**NUMBA)
def _sqrt(a, out):
    for i in range(a.shape[0]):
        out[i] = math.sqrt(a[i])


@njit(**NUMBA)
def _div(a, out):
    for i in range(a.shape[0]):
        out[i] = out[i] / a[i]


@njit(**NUMBA)
def _atan2(a, out):
    for i in range(a.shape[0]):
        out[i] = math.atan2(a[i], out[i])


@njit(**NUMBA)
def _fma(a, out):
    # 16 dependent multiply-adds per value, over independent values: the vector FMA rate
    for i in range(a.shape[0]):
        x = a[i]
        y = out[i]
        for _ in range(16):
            y = y * x + x
        out[i] = y


def rate(fn, a: np.ndarray, per: int = 1) -> float:
    out = np.full_like(a, 0.5)
    fn(a, out)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        fn(a, out)
        best = min(best, time.perf_counter() - t0)
    return per * a.shape[0] / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    import numba

    numba.set_num_threads(1)
    print(f"{os.cpu_count()} cores, ISA={torch.backends.cpu.get_cpu_capability()}, "
          f"numba {numba.__version__}, load average {os.getloadavg()[0]:.2f}; rates per core, values/s")
    rng = np.random.default_rng(0)
    for dt in (np.float32, np.float64):
        q = (rng.random(N) * 20).astype(dt)
        v = (rng.random(N) * 100).astype(dt)
        r = {
            "exp libm": rate(_exp_libm, q), "exp poly": rate(_exp_poly, q),
            "sin libm": rate(_sin_libm, v), "sincos poly": rate(_sincos_poly, v),
            "sqrt": rate(_sqrt, q + 1), "div": rate(_div, q + 1), "atan2 libm": rate(_atan2, q),
            "fma (2 flops)": rate(_fma, (q * 0 + 0.999).astype(dt), per=16),
        }
        print(f"{dt.__name__}: " + ", ".join(f"{k} {x:.2e}" for k, x in r.items()))
        flops = 2 * r["fma (2 flops)"]
        # the direct formulation, per path
        direct = (720 / r["exp libm"] + 600 / r["sin libm"] + 800 / r["sqrt"] + 11 / r["atan2 libm"]
                  + 15_000 / flops)
        direct_poly = (720 / r["exp poly"] + 600 / r["sincos poly"] + 800 / r["sqrt"] + 11 / r["atan2 libm"]
                       + 15_000 / flops)
        # the fused kernel, per path: 10 waypoints x (6 exp, 4 sincos, 1 sqrt); 110 samples x 6 cones
        # x (sqrt, div, ~25 flops); about 1.6 samples near the ground x the exact ground (libm
        # sincos and exp here, a scalar loop); 11 segments x (2 sqrt, 1 atan2)
        kernel = (60 / r["exp poly"] + 40 / r["sincos poly"] + 10 / r["sqrt"]
                  + 660 / r["sqrt"] + 660 / r["div"] + 660 * 25 / flops
                  + 1.6 * (6 / r["exp poly"] + 4 / r["sincos poly"])
                  + 22 / r["sqrt"] + 11 / r["atan2 libm"])
        print(f"  implied limit on {args.cores} cores: direct formulation {args.cores / direct:.2e} paths/s "
              f"(libm), {args.cores / direct_poly:.2e} (vector polynomials); the fused kernel's count "
              f"{args.cores / kernel:.2e} paths/s")


if __name__ == "__main__":
    main()
