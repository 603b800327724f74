"""``torchiso bench``: the benchmark study of paper §3.1 (Table 3, Fig. 7).

Long runs: SIGINT/SIGTERM stop at the end of a generation; ``--checkpoint`` holds the finished
records (one per function and algorithm; written every ``--checkpoint-every`` records and when the
study stops); ``--resume`` runs only the missing ones (:mod:`torchiso.studies.table3`).
"""

from __future__ import annotations

import argparse

from ..algorithms.registry import get_algorithm
from ..core.io import check_writable, write_json_atomic
from ..problems.benchmarks import get_function
from ..studies.table3 import check_state, format_table, run_study
from .common import (
    DTYPES,
    add_checkpoint_args,
    add_common,
    check_pop,
    check_resumed_recording,
    checkpoint_target,
    csv_list,
    positive_int,
    recorder,
    resume_from,
    settings_of,
    validated,
)
from .signals import stopping
from .study import StudySaver, stopped

SETTINGS = ("algorithms", "functions", "runs", "pop", "iters", "dim", "shifted", "seed", "device",
            "dtype")


def add_parser(sub) -> None:
    b = sub.add_parser("bench", help="benchmark study of paper Table 3 / Fig. 7")
    b.add_argument("--algorithms", type=csv_list, default=["iso", "so", "gwo", "pso"],
                   help="comma-separated names")
    b.add_argument("--functions", type=csv_list, default=["f1", "f2", "f3", "f4"],
                   help="comma-separated functions of Table 1")
    b.add_argument("--runs", type=positive_int, default=30, help="independent runs per record")
    b.add_argument("--pop", type=positive_int, default=30, help="population size")
    b.add_argument("--iters", type=positive_int, default=500, help="generations")
    b.add_argument("--dim", type=positive_int, default=30, help="dimension D")
    b.add_argument("--shifted", action="store_true",
                   help="move each optimum to a seeded random point (see README)")
    b.add_argument("--rrd", default=None, help="record the convergence curves to this .rrd file")
    b.add_argument("--rrd-runs", action="store_true", help="record every run's curve, not only the mean")
    add_checkpoint_args(b, "records")
    add_common(b)


def run(args: argparse.Namespace) -> int:
    ck = resume_from(args, SETTINGS)
    for a in args.algorithms:
        validated("--algorithms", a, get_algorithm)
    check_pop("bench", args.pop, args.algorithms)
    for f in args.functions:
        validated("--functions", f, get_function)
    if args.out:
        validated("--out", args.out, check_writable)
    if ck is not None:
        validated("--resume", args.resume, lambda _: check_state(ck.state, args.algorithms,
                                                                  args.functions))
    save = StudySaver(checkpoint_target(args, "records"), "bench", settings_of(args, SETTINGS))
    check_resumed_recording(args)
    with stopping() as stop, recorder(args, f"bench seed {args.seed}", stop) as rec:
        records = run_study(args.algorithms, args.functions, runs=args.runs, pop_size=args.pop,
                            iters=args.iters, dim=args.dim, shifted_optimum=args.shifted,
                            seed=args.seed, device=args.device, dtype=DTYPES[args.dtype],
                            progress=not args.quiet, recorder=rec, record_runs=args.rrd_runs,
                            stop=stop.flag, state=None if ck is None else ck.state, save=save,
                            save_every=args.checkpoint_every or 1)
    kind = "shifted optimum" if args.shifted else "optimum at the origin"
    print(f"Table 3 protocol: {args.runs} runs, population {args.pop}, {args.iters} generations, "
          f"D = {args.dim}, {kind}, seed {args.seed}")
    complete = [r for r in records if r["rank"] is not None]
    if complete:
        print(format_table(complete))
    if args.out:
        write_json_atomic(args.out, records)
        print(f"wrote {args.out}")
    save.report()
    if stop.requested and len(records) < len(args.algorithms) * len(args.functions):
        return stopped(stop, f"after {len(records)} of {len(args.algorithms) * len(args.functions)} "
                             "records")
    return 0
