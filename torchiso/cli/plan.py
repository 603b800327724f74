"""``torchiso plan``: cooperative multi-UAV path planning (paper §3.2, Tables 6/8/10)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

from ..algorithms.registry import get_algorithm
from ..core.io import check_writable, write_json_atomic
from ..monitors.progress import ProgressBar
from ..uav.export import check_export_dir, export_plan
from ..uav.geo import require_pymap3d
from ..uav.planner import Planner
from ..uav.report import format_plan, plan_record
from .common import DTYPES, add_common, add_scenario_args, load_scenario, positive_int, recorder, validated


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="cooperative multi-UAV path planning (paper §3.2)")
    add_scenario_args(p)
    p.add_argument("--algorithm", default="iso")
    p.add_argument("--pop", type=positive_int, default=50, help="individuals per UAV sub-population")
    p.add_argument("--iters", type=positive_int, default=100)
    p.add_argument("--rrd", default=None, help="record every generation to this .rrd file")
    p.add_argument("--rrd-every", type=positive_int, default=1, help="log every k-th generation")
    p.add_argument("--export", default=None, metavar="DIR",
                   help="write each UAV's mission (QGC .plan and .waypoints) and fleet.geojson to DIR "
                        "(a scenario with an [origin])")
    p.add_argument("--export-frame", choices=["amsl", "relative"], default="amsl",
                   help="mission altitudes above sea level (default) or relative to each UAV's home")
    p.add_argument("--firmware", choices=["px4", "ardupilot"], default="px4",
                   help="the autopilot named in the .plan files")
    add_common(p)


def _check_export(sc, directory: str) -> None:
    """Before any work: the plan can be exported (a geographic origin, pymap3d, a directory)."""
    if sc.origin is None:
        raise ValueError("the scenario has no [origin] (lat_deg, lon_deg): its plan is in a local "
                         "frame and cannot be exported")
    require_pymap3d()
    check_export_dir(directory)


def run(args: argparse.Namespace) -> int:
    sc = load_scenario(args)
    validated("--algorithm", args.algorithm, get_algorithm)
    if args.out:
        validated("--out", args.out, check_writable)
    if args.export:
        validated("--export", args.export, lambda d: _check_export(sc, d))
    planner = validated("--algorithm", args.algorithm, lambda a: Planner(
        sc, a, args.pop, args.iters, seed=args.seed, device=args.device,
        dtype=DTYPES[args.dtype], compile=args.compile))
    label = f"case {args.case}" if args.case else str(args.scenario)

    # Ctrl-C stops at the end of the running generation, after the recorder has logged it, so
    # the recording and the result file hold the same generations; a second Ctrl-C stops at once.
    stop: list[bool] = []

    def on_sigint(signum, frame):
        if stop:
            raise KeyboardInterrupt
        stop.append(True)

    def stop_requested(p) -> None:
        if stop:
            raise KeyboardInterrupt

    error = None
    with recorder(args, f"plan {label} {planner.algorithm} seed {args.seed}") as rec:
        if rec is not None:
            rec.attach(planner)
        bar = None
        if not args.quiet:
            bar = ProgressBar(f"plan {planner.algorithm}", lambda p: f"best={p.cost.total.item():.4g}")
            planner.attach(bar)
        planner.register_generation_hook(stop_requested)  # last: after the recorder
        previous = None
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            previous = signal.signal(signal.SIGINT, on_sigint)
        start = time.perf_counter()
        try:
            result = planner.run()
        except Exception as exc:  # keep what was found; the recorder closes the file valid
            error = f"{type(exc).__name__}: {exc}".splitlines()[0]
            result = None
            if planner.generation > 0:
                try:
                    result = planner.result(time.perf_counter() - start, interrupted=True)
                except Exception:
                    result = None
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            if bar is not None:
                bar.close()
    if error is not None:
        at = f"generation {planner.generation}"
        if result is not None and args.out:
            record = plan_record(result, case=args.case)
            record["error"] = error
            write_json_atomic(args.out, record)
            print(f"wrote {args.out} (the best plan of {record['generations']} generations)")
        if args.rrd:
            print(f"wrote {args.rrd} (open with: rerun {args.rrd})")
        print(f"error: the run failed at {at}: {error}", file=sys.stderr)
        return 1
    record = plan_record(result, case=args.case)
    print(format_plan(record))
    if args.out:
        write_json_atomic(args.out, record)
        print(f"wrote {args.out}")
    if args.rrd:
        print(f"wrote {args.rrd} (open with: rerun {args.rrd})")
    if result.interrupted:
        return 130
    if not record["feasibility"].get("feasible"):
        if args.export:
            print(f"not exported to {args.export}: the plan is not feasible", file=sys.stderr)
        print("error: the plan violates its constraints (see Feasibility above)", file=sys.stderr)
        return 1
    if args.export:
        try:
            written = export_plan(sc, result.paths, args.export,
                                  arrival_time_s=record["feasibility"]["arrival_time_s"],
                                  frame=args.export_frame, firmware=args.firmware)
        except (ValueError, OSError, ImportError) as exc:
            print(f"error: --export {args.export!r}: {exc}", file=sys.stderr)
            return 1
        print(f"wrote {len(written)} files to {args.export} (arrival at "
              f"{record['feasibility']['arrival_time_s']:.1f} s, altitudes {args.export_frame})")
    return 0
