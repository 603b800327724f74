"""Cost of recording a run to Rerun: a ``minimize`` run with and without a :class:`RerunRecorder`.

ISO on the sphere (D = 30, N = 30, 100 generations, one batch entry and a batch of 32 runs), the
median of ``--repeats`` interleaved runs each, the recorder in its default mode and with
``sync=True`` (flush every generation); the recorder's times include opening and closing the file.
Also the time of one ``scene(recorder).log_plan_generation`` call
(:meth:`torchiso.uav.recording.PlanningScene.log_plan_generation`) at the paper's planning sizes
(3 UAVs, 10 waypoints, a 16-path population sample per UAV).

Path planning: the default plan of paper case 3 (6 UAVs, population 50 per UAV, 100
generations, ``Planner(Scenario.paper_case(3)).run()``) with and without a recorder attached
(``recorder.attach(planner, rows=PlanRows)``, default ``every=1``, ``population_sample=16``), the median of
``--plan-repeats`` interleaved runs each; the recorder's times include opening the file, logging
the scene and closing. Target: at most 5 % slower. Measured on a shared 2-core CPU (1 thread):
0.88 s without, 0.92 s with a recorder, ratio 1.04 (1.30 when every generation was logged with
``log`` calls as it came).

    python experiments/recording/overhead.py [--repeats 7] [--plan-repeats 5]
    python experiments/recording/overhead.py --plan-only
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch

import torchiso
from torchiso.monitors.rerun import RerunRecorder
from torchiso.problems.benchmarks import sphere
from torchiso.uav.recording import PlanRows, scene


def run(batch: tuple[int, ...], recorder_kwargs: dict | None, directory: Path, i: int) -> float:
    start = time.perf_counter()
    if recorder_kwargs is None:
        torchiso.minimize(sphere, -100.0, 100.0, "iso", 30, 100, dim=30, batch_shape=batch, seed=i)
    else:
        with RerunRecorder(directory / f"run{i}.rrd", **recorder_kwargs) as rec:
            torchiso.minimize(sphere, -100.0, 100.0, "iso", 30, 100, dim=30, batch_shape=batch,
                              seed=i, callback=rec.hook())
    return time.perf_counter() - start


def plan_generation_seconds(directory: Path, calls: int = 200) -> float:
    u, n2, s = 3, 12, 50
    best = torch.rand(u, n2, 3) * 100_000
    pop = torch.rand(u, s, n2, 3) * 100_000
    costs = torch.rand(u)
    terms = {"fuel": 1.0, "angle": 0.1, "height": 0.2, "threat": 0.0, "coop": 0.3}
    with RerunRecorder(directory / "plan.rrd") as rec:
        start = time.perf_counter()
        for g in range(1, calls + 1):
            scene(rec).log_plan_generation(g, 0.01 * g, best, pop, costs, float(costs.sum()),
                                           terms, {"a": 1.0, "levy_scale": 0.01}, [])
        return (time.perf_counter() - start) / calls


def plan_run(recorded: bool, directory: Path, i: int) -> tuple[float, float]:
    """Seconds of one case 3 default plan, and the recording's size in KiB (0 without)."""
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    planner = Planner(Scenario.paper_case(3))
    path = directory / f"plan{i}.rrd"
    start = time.perf_counter()
    if recorded:
        with RerunRecorder(path) as rec:
            rec.attach(planner, rows=PlanRows)
            planner.run()
    else:
        planner.run()
    seconds = time.perf_counter() - start
    return seconds, path.stat().st_size / 1024 if recorded else 0.0


def plan_overhead(directory: Path, repeats: int) -> None:
    plan_run(False, directory, 0)  # warm-up
    plan_run(True, directory, 0)
    times: dict[bool, list[float]] = {False: [], True: []}
    size = 0.0
    for i in range(repeats):  # interleaved
        for recorded in (False, True):
            t, kib = plan_run(recorded, directory, i)
            times[recorded].append(t)
            size = max(size, kib)
    base, rec = statistics.median(times[False]), statistics.median(times[True])
    print(f"plan, paper case 3 (6 UAVs, pop 50, 100 generations), median of {repeats} (CPU, 1 thread)")
    print(f"  without recorder  {base:.3f} s   runs {' '.join(f'{t:.3f}' for t in times[False])}")
    print(f"  with recorder     {rec:.3f} s   runs {' '.join(f'{t:.3f}' for t in times[True])}")
    print(f"  ratio {rec / base:.3f} (+{(rec - base) / 100 * 1e3:.2f} ms/generation, "
          f"{size:.0f} KiB file)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--plan-repeats", type=int, default=5)
    parser.add_argument("--plan-only", action="store_true", help="only the case 3 plan")
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        plan_overhead(directory, args.plan_repeats)
        if args.plan_only:
            return
        run((), None, directory, 0)  # warm-up
        run((), {}, directory, 0)
        print(f"ISO, sphere D=30, N=30, 100 generations, median of {args.repeats} (CPU, 1 thread)")
        variants = {"without": None, "recorder": {}, "recorder sync=True": {"sync": True}}
        for batch in ((), (32,)):
            times: dict[str, list[float]] = {k: [] for k in variants}
            sizes: dict[str, float] = {}
            for i in range(args.repeats):  # interleaved, so drifts of the machine hit all alike
                for label, kwargs in variants.items():
                    times[label].append(run(batch, kwargs, directory, i))
                    if kwargs is not None:
                        sizes[label] = (directory / f"run{i}.rrd").stat().st_size / 1024
            base = statistics.median(times["without"])
            print(f"batch {str(batch):6s} without recorder      {base:.4f} s")
            for label in ("recorder", "recorder sync=True"):
                rec = statistics.median(times[label])
                print(f"batch {str(batch):6s} with {label:18s} {rec:.4f} s  ratio {rec / base:.2f}  "
                      f"(+{(rec - base) / 100 * 1e3:.3f} ms/generation, {sizes[label]:.0f} KiB file)")
        per_call = plan_generation_seconds(directory)
        print(f"scene(rec).log_plan_generation, 3 UAVs x 12 points, 16-path sample: "
              f"{per_call * 1e3:.3f} ms/call")


if __name__ == "__main__":
    main()
