"""Polygon zones with many edges, as real airspace has: their validity check and their depth.

Two measurements, each before / after side by side:

- **Depth** (``ZoneSet.deepest``, what the cost's no-fly term calls): ``--points`` points against
  one wavy polygon of ``E`` edges, in one process, alternating the points in blocks (the code) and
  all points in one block (``block_rows`` patched to one block: the code before blocks), with the
  peak resident memory of each kind from a fresh child process.
- **Validity** (``PolygonZone(...)``, whose simple-polygon check pairs every two edges): fresh
  processes of the two trees (``--before``, ``--after``) alternating, each building the polygon of
  each ``E``.

    python experiments/speed/zones.py --before OLD_CHECKOUT --repeats 5

Prints one line per measurement and the medians.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]


def wavy_ring(edges: int, radius_m: float = 3000.0) -> tuple[tuple[float, float], ...]:
    """A simple ring of ``edges`` vertices: a circle with seven waves of a tenth of its radius."""
    out = []
    for k in range(edges):
        t = 2 * math.pi * k / edges
        r = radius_m * (1 + 0.1 * math.sin(7 * t))
        out.append((r * math.cos(t), r * math.sin(t)))
    return tuple(out)


def depth_child(edges: int, points: int, mode: str, repeats: int) -> dict[str, float]:
    import torch

    import torchiso.uav.zones as zones

    if mode == "whole":
        zones.block_rows = lambda *a: 1 << 62
    zs = zones.ZoneSet([zones.PolygonZone((wavy_ring(edges),))])
    g = torch.Generator().manual_seed(0)
    x, y = (torch.rand(points, generator=g) * 10000 - 5000 for _ in range(2))
    z = torch.rand(points, generator=g) * 100
    zs.deepest(x, y, z)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        zs.deepest(x, y, z)
        times.append(time.perf_counter() - t)
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"s": statistics.median(times), "peak_rss_mib": peak_mib}


def validity_child(edges: list[int]) -> dict[str, float]:
    from torchiso.uav.zones import PolygonZone

    out = {}
    for e in edges:
        ring = wavy_ring(e)
        t = time.perf_counter()
        PolygonZone((ring,))
        out[str(e)] = time.perf_counter() - t
    return out


def child(argv: list[str], tree: str | None = None) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": tree or str(ROOT)}
    out = subprocess.run([sys.executable, str(HERE), "--child", *argv], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default=None, help="the tree to compare the validity check with")
    ap.add_argument("--after", default=str(ROOT))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--points", type=int, default=61440, help="points a depth call (512 paths' samples)")
    ap.add_argument("--depth-edges", type=int, nargs="+", default=[50, 1000])
    ap.add_argument("--check-edges", type=int, nargs="+", default=[500, 2000, 5000])
    ap.add_argument("--child", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        kind, *rest = args.child
        if kind == "depth":
            row = depth_child(int(rest[0]), int(rest[1]), rest[2], int(rest[3]))
        else:
            row = validity_child([int(e) for e in rest])
        print(json.dumps(row))
        return
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)
    for edges in args.depth_edges:
        rows: dict[str, list[dict[str, float]]] = {"blocks": [], "whole": []}
        for _ in range(args.repeats):
            for mode in rows:
                rows[mode].append(child(["depth", str(edges), str(args.points), mode, "3"]))
        med = {m: statistics.median(r["s"] for r in rs) for m, rs in rows.items()}
        rss = {m: statistics.median(r["peak_rss_mib"] for r in rs) for m, rs in rows.items()}
        print(f"depth, {edges} edges, {args.points} points: blocks {1e3 * med['blocks']:.1f} ms "
              f"({rss['blocks']:.0f} MiB peak), one block {1e3 * med['whole']:.1f} ms "
              f"({rss['whole']:.0f} MiB): {med['whole'] / med['blocks']:.2f}x", flush=True)
    if args.before is None:
        return
    trees = {"before": args.before, "after": args.after}
    checks: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            checks[name].append(child(["validity", *map(str, args.check_edges)], tree))
    for e in map(str, args.check_edges):
        b = statistics.median(r[e] for r in checks["before"])
        a = statistics.median(r[e] for r in checks["after"])
        print(f"validity check, {e} edges: before {1e3 * b:.1f} ms, after {1e3 * a:.1f} ms: {b / a:.2f}x")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
