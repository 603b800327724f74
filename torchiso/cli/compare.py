"""``torchiso compare``: the comparison study of paper §3.3 (Figs. 14-15)."""

from __future__ import annotations

import argparse

from ..core.io import check_writable, write_json_atomic
from ..studies.comparison import (
    DEFAULT_ALGORITHMS,
    expand_algorithms,
    format_comparison,
    plot_comparison,
    run_comparison,
)
from .common import (
    DTYPES,
    add_common,
    add_scenario_args,
    csv_list,
    load_scenario,
    positive_int,
    recorder,
    validated,
)


def add_parser(sub) -> None:
    c = sub.add_parser("compare", help="comparison study of paper §3.3 (Figs. 14-15)")
    add_scenario_args(c, default_case=3)
    c.add_argument("--algorithms", type=csv_list, default=list(DEFAULT_ALGORITHMS),
                   help="comma-separated names, or all (every registered algorithm); default the paper's")
    c.add_argument("--runs", type=positive_int, default=30)
    c.add_argument("--iters", type=positive_int, default=150)
    c.add_argument("--pop", type=positive_int, default=50)
    c.add_argument("--plot", default=None, help="write Figs. 14-15 to this PNG (needs matplotlib)")
    c.add_argument("--rrd", default=None, help="record the cost curves to this .rrd file")
    c.add_argument("--rrd-runs", action="store_true", help="record every run's curve too")
    add_common(c)


def run(args: argparse.Namespace) -> int:
    sc = load_scenario(args)
    for a in args.algorithms:
        validated("--algorithms", a, lambda name: expand_algorithms([name]))
    args.algorithms = expand_algorithms(args.algorithms)
    for flag in ("out", "plot"):
        if getattr(args, flag):
            validated(f"--{flag}", getattr(args, flag), check_writable)
    if args.plot:
        validated("--plot", args.plot, lambda _: __import__("matplotlib"))
    with recorder(args, f"compare {sc.name or args.scenario} seed {args.seed}") as rec:
        study = run_comparison(sc, args.algorithms, runs=args.runs, iters=args.iters,
                               pop_size=args.pop, seed=args.seed, device=args.device,
                               dtype=DTYPES[args.dtype], progress=not args.quiet,
                               compile=args.compile, recorder=rec, record_runs=args.rrd_runs)
    if args.scenario is None:
        study["case"] = args.case
    print(format_comparison(study))
    if args.out:
        write_json_atomic(args.out, study)
        print(f"wrote {args.out}")
    if args.plot:
        plot_comparison(study, args.plot)
        print(f"wrote {args.plot}")
    return 0
