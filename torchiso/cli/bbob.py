"""``torchiso bbob``: registered algorithms on COCO's BBOB suite (:mod:`torchiso.studies.bbob`)."""

from __future__ import annotations

import argparse

from ..core.io import check_writable, write_json_atomic
from ..studies.bbob import (
    SettingError,
    check_settings,
    format_summary,
    import_cocoex,
    parse_int_list,
    run_bbob,
)
from .common import UsageError, add_seed, csv_list, device_arg, positive_float, positive_int, validated

# the flag of each parameter of check_settings
FLAGS = {"algorithms": "--algorithms", "dims": "--dims", "instances": "--instances",
         "functions": "--functions", "budget_multiplier": "--budget-multiplier", "pop_size": "--pop",
         "out": "--out"}


def _ints(flag: str):
    def parse(value: str) -> list[int]:
        try:
            return parse_int_list(flag, value)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse


def add_parser(sub) -> None:
    b = sub.add_parser("bbob", help="algorithms on COCO's BBOB suite (needs torchiso[bbob])")
    b.add_argument("--algorithms", type=csv_list, default=["iso", "cmaes"], help="comma-separated names")
    b.add_argument("--dims", type=_ints("--dims"), default=[2, 5, 10],
                   help="dimensions D, of 2,3,5,10,20,40")
    b.add_argument("--instances", type=_ints("--instances"), default=[1, 2, 3, 4, 5],
                   help="instances, as 1-5 or 1,3")
    b.add_argument("--functions", type=_ints("--functions"), default=list(range(1, 25)),
                   help="functions of 1-24, as 1-5 or 1,3,20-24")
    b.add_argument("--budget-multiplier", type=positive_float, default=1e4,
                   help="evaluations per run = this x D (default 1e4)")
    b.add_argument("--pop", type=positive_int, default=50,
                   help="population of the swarm algorithms (CMA-ES: 4 + 3 ln D with IPOP)")
    b.add_argument("--out", required=True, help="folder for COCO's data (one subfolder per algorithm)")
    b.add_argument("--records", default=None, help="also write the per-run records as JSON here")
    add_seed(b)
    b.add_argument("--device", type=device_arg, default="cpu", help="cpu, cuda, cuda:1")
    b.add_argument("--quiet", action="store_true", help="no line per function")


def run(args: argparse.Namespace) -> int:
    try:
        check_settings(args.algorithms, args.dims, args.instances, args.functions,
                       args.budget_multiplier, args.pop, args.out)
    except SettingError as exc:
        raise UsageError(f"torchiso bbob: {FLAGS[exc.name]}: {exc.reason}") from None
    if args.records:
        validated("--records", args.records, check_writable)
    try:
        import_cocoex()
    except ImportError as exc:
        raise UsageError(f"torchiso bbob: {exc}") from None
    study = run_bbob(args.algorithms, args.dims, args.instances, args.functions,
                     budget_multiplier=args.budget_multiplier, out=args.out, pop_size=args.pop,
                     seed=args.seed, device=args.device, log=None if args.quiet else print)
    print(format_summary(study))
    if args.records:
        write_json_atomic(args.records, study)
        print(f"wrote {args.records}")
    return 0
