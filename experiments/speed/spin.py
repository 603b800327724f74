"""torchiso's process settings against a baseline: GNU OpenMP's spin after a parallel region
(torchiso's against the runtime's default), or another setting given with ``--baseline``.

Fresh processes, alternating, each importing torchiso before torch (as ``torchiso plan`` does):
``GOMP_SPINCOUNT`` left to torchiso (``torchiso._openmp.SPIN_ROUNDS``) against ``300000``
(GNU OpenMP's own default, set as a user would, which torchiso leaves alone). Each process
measures:

- ``spin_ms``: the CPU time a parallel torch operation leaves behind, a worker spinning on its
  core after the region (CPU time per region minus twice its wall time, 40 regions 50 ms apart);
- ``plan_s``: the default case-3 plan (``Planner``, GWO, 50 x 100, seed 0; median of 5 after one);
- ``eager_N`` / ``fused_N``: case 3's fleet fitness of N random paths in torch and through the
  default dispatch (the fused kernel above ``MIN_PATHS``), alternating call by call, paths/s;
- ``gen_s``: a GWO generation at 10^5 paths (16,667 per UAV), the mean of 4 after 3.

    python experiments/speed/spin.py --rounds 6 [--json spin.json]
    python experiments/speed/spin.py --baseline NUMBA_THREADING_LAYER=workqueue   # TBB against it

Prints one line a process and the medians of each setting with their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]
DEFAULT = "300000"  # GNU OpenMP's spin rounds when neither it nor OMP_WAIT_POLICY is set


def child() -> None:
    import torchiso  # noqa: F401  (first, as the CLI: its settings precede torch's load)

    # isort: split
    import torch

    sys.path.insert(0, str(HERE.parent))
    from fused import modes, population

    from torchiso.uav import PlanningProblem, Scenario
    from torchiso.uav.planner import Planner

    med = statistics.median
    out: dict[str, float | str] = {"GOMP_SPINCOUNT": os.environ.get("GOMP_SPINCOUNT", "-"),
                                   "layer": "?"}

    big = torch.ones(4_000_000)
    for _ in range(5):
        big.mul_(1.0)
        time.sleep(0.05)
    c0 = time.process_time()
    for _ in range(40):
        big.mul_(1.0)
        time.sleep(0.05)
    cpu = (time.process_time() - c0) / 40
    t0 = time.perf_counter()
    for _ in range(40):
        big.mul_(1.0)
    out["spin_ms"] = 1e3 * (cpu - 2 * (time.perf_counter() - t0) / 40)

    sc = Scenario.paper_case(3)
    Planner(sc, "gwo", 50, 100, seed=0).run()
    plans = []
    for _ in range(5):
        t0 = time.perf_counter()
        Planner(sc, "gwo", 50, 100, seed=0).run()
        plans.append(time.perf_counter() - t0)
    out["plan_s"] = med(plans)

    problem = PlanningProblem(sc, dtype=torch.float32)
    for n, repeat in ((10_000, 12), (100_000, 4)):
        calls = modes(problem, population(problem, n // problem.n_uavs), None)
        for fn in calls.values():
            fn()
        times: dict[str, list[float]] = {"eager": [], "fused": []}
        for _ in range(repeat):
            for name in times:
                t0 = time.perf_counter()
                calls[name]()
                times[name].append(time.perf_counter() - t0)
        for name, ts in times.items():
            out[f"{name}_{n}"] = n / med(ts)

    Planner(sc, "gwo", 16_667, 3, seed=0).run()
    t0 = time.perf_counter()
    Planner(sc, "gwo", 16_667, 4, seed=0).run()
    out["gen_s"] = (time.perf_counter() - t0) / 4
    import numba

    out["layer"] = numba.threading_layer()
    print(json.dumps(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--json", type=Path, default=None, help="write every process's line here")
    ap.add_argument("--baseline", nargs="+", default=[f"GOMP_SPINCOUNT={DEFAULT}"], metavar="KEY=VALUE",
                    help="the environment of the baseline processes (default: GNU OpenMP's spin)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child()
        return
    base = {k: v for k, v in os.environ.items()
            if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY", "NUMBA_THREADING_LAYER")}
    base["PYTHONPATH"] = str(ROOT)
    settings = {"torchiso": {}, "default": dict(kv.split("=", 1) for kv in args.baseline)}
    rows: list[dict] = []
    print(f"load average {os.getloadavg()[0]:.2f}")
    for _ in range(args.rounds):
        for label, env in settings.items():
            proc = subprocess.run([sys.executable, str(HERE), "--child"], env={**base, **env},
                                  capture_output=True, text=True, check=True)
            row = {"setting": label, **json.loads(proc.stdout.strip().splitlines()[-1])}
            rows.append(row)
            print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}))
    print(f"load average {os.getloadavg()[0]:.2f}")
    keys = [k for k in rows[0] if isinstance(rows[0][k], float)]
    meds = {label: {k: statistics.median(r[k] for r in rows if r["setting"] == label) for k in keys}
            for label in settings}
    print(f"\nmedians of {args.rounds} processes each")
    print(f"{'':10s}" + "".join(f"{k:>14s}" for k in keys))
    for label, m in meds.items():
        print(f"{label:10s}" + "".join(f"{m[k]:14.4g}" for k in keys))
    # above 1: torchiso's setting is the faster (or spins less)
    gain = {k: (meds["default"][k] / meds["torchiso"][k] if k.endswith(("_s", "_ms"))
                else meds["torchiso"][k] / meds["default"][k]) for k in keys}
    print(f"{'speed-up':10s}" + "".join(f"{gain[k]:14.3f}" for k in keys))
    if args.json:
        args.json.write_text(json.dumps({"machine": machine(), "rows": rows, "medians": meds}, indent=1))


def machine() -> str:
    sys.path.insert(0, str(HERE.parent))
    from fused import machine as describe

    return describe()


if __name__ == "__main__":
    main()
