"""``torchiso compare``: the comparison study of paper §3.3 (Figs. 14-15).

Long runs: SIGINT/SIGTERM stop at the end of a generation; ``--checkpoint`` holds the finished
algorithms and the state of the running one (every ``--checkpoint-every`` generations, after each
algorithm, when the study stops); ``--resume`` skips the finished ones and continues the running
one where it was (:mod:`torchiso.studies.comparison`).
"""

from __future__ import annotations

import argparse

from ..core.io import check_writable, write_json_atomic
from ..core.optional import require
from ..studies.comparison import (
    DEFAULT_ALGORITHMS,
    check_state,
    expand_algorithms,
    format_comparison,
    plot_comparison,
    run_comparison,
)
from .common import (
    DTYPES,
    add_checkpoint_args,
    add_common,
    add_scenario_args,
    check_pop,
    check_resumed_recording,
    checkpoint_target,
    csv_list,
    load_scenario,
    non_negative_int,
    positive_int,
    prepare_compile,
    recorder,
    report_study_compile,
    resume_from,
    settings_of,
    validated,
)
from .signals import stopping
from .study import StudySaver, stopped

SETTINGS = ("case", "scenario", "waypoints", "algorithms", "runs", "iters", "pop", "seed", "device",
            "dtype", "compile", "polish")


def add_parser(sub) -> None:
    c = sub.add_parser("compare", help="comparison study of paper §3.3 (Figs. 14-15)")
    add_scenario_args(c, default_case=3)
    c.add_argument("--algorithms", type=csv_list, default=list(DEFAULT_ALGORITHMS),
                   help="comma-separated names, or all (every registered algorithm)")
    c.add_argument("--runs", type=positive_int, default=30, help="independent runs per algorithm")
    c.add_argument("--iters", type=positive_int, default=150, help="generations")
    c.add_argument("--pop", type=positive_int, default=50, help="individuals per UAV sub-population")
    c.add_argument("--plot", default=None, help="write Figs. 14-15 to this PNG (needs matplotlib)")
    c.add_argument("--rrd", default=None, help="record the cost curves to this .rrd file")
    c.add_argument("--rrd-runs", action="store_true", help="record every run's curve too")
    c.add_argument("--polish", type=non_negative_int, default=0, metavar="K",
                   help="also report every algorithm's plans polished by K gradient steps (<alg>+polish)")
    add_checkpoint_args(c, "generations")
    add_common(c)


def run(args: argparse.Namespace) -> int:
    ck = resume_from(args, SETTINGS)
    sc = load_scenario(args, ck)
    for a in args.algorithms:
        validated("--algorithms", a, lambda name: expand_algorithms([name]))
    args.algorithms = expand_algorithms(args.algorithms)
    check_pop("compare", args.pop, args.algorithms, " per UAV")
    for flag in ("out", "plot"):
        if getattr(args, flag):
            validated(f"--{flag}", getattr(args, flag), check_writable)
    if args.plot:
        validated("--plot", args.plot, lambda _: require("matplotlib", "drawing the figures", "plots"))
    if ck is not None:
        validated("--resume", args.resume, lambda _: check_state(
            sc, ck.state, args.algorithms, runs=args.runs, iters=args.iters, pop_size=args.pop,
            seed=args.seed, device=args.device, dtype=DTYPES[args.dtype]))
    save = StudySaver(checkpoint_target(args, "generations"), "compare", settings_of(args, SETTINGS),
                      {"scenario": sc.to_dict()})
    check_resumed_recording(args)
    # the first algorithm's planner compiles the graph, the others' reuse it: the whole study repays it
    prepare_compile(args.compile, len(args.algorithms) * args.runs * args.pop * args.iters * sc.n_uavs,
                    "algorithms x runs x pop x iters x UAVs")
    with stopping() as stop, recorder(args, f"compare {sc.name or args.scenario} seed {args.seed}",
                                      stop) as rec:
        study = run_comparison(
            sc, args.algorithms, runs=args.runs, iters=args.iters, pop_size=args.pop, seed=args.seed,
            device=args.device, dtype=DTYPES[args.dtype], progress=not args.quiet,
            compile=args.compile, recorder=rec, record_runs=args.rrd_runs, stop=stop.flag,
            state=None if ck is None else ck.state, save=save, save_every=args.checkpoint_every,
            polish=args.polish)
    if args.scenario is None:
        study["case"] = args.case
    print(format_comparison(study))
    report_study_compile(study)
    if args.out:
        write_json_atomic(args.out, study)
        print(f"wrote {args.out}")
    if args.plot and not study["interrupted"]:
        plot_comparison(study, args.plot)
        print(f"wrote {args.plot}")
    save.report()
    if study["interrupted"]:
        return stopped(stop, f"during {list(study['algorithms'])[-1]}")
    return 0
