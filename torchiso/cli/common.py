"""What every command shares: the one-line usage errors, argument types, the scenario and recorder
options."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses

import torch

from ..monitors.rerun import RerunRecorder
from ..uav import Scenario
from ..workflows.distributed import DEFAULT_TIMEOUT

# the arguments that name files a command writes: under torchrun only rank 0 writes them
OUTPUT_ARGS = ("out", "rrd", "plot")

DTYPES = {"float32": torch.float32, "float64": torch.float64}


class UsageError(Exception):
    """A bad argument: printed as one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def csv_list(value: str) -> list[str]:
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"empty list {value!r}")
    return items


def positive_int(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {value!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def positive_float(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value!r}") from None
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return x


def device_arg(value: str) -> torch.device:
    try:
        dev = torch.device(value)
    except (RuntimeError, ValueError):
        raise argparse.ArgumentTypeError(f"unknown device {value!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise argparse.ArgumentTypeError(f"device {value!r} requested but CUDA is not available")
    return dev


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--device", type=device_arg, default=torch.device("cpu"), help="cpu, cuda, cuda:1")
    p.add_argument("--dtype", choices=sorted(DTYPES), default="float32")
    p.add_argument("--out", default=None, help="write results as JSON to this file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    if p.prog.split()[-1] in ("plan", "compare"):
        p.add_argument("--compile", action="store_true",
                       help="run the fitness through torch.compile (eager fallback with a warning)")
        p.add_argument("--dist-timeout", type=positive_float, default=DEFAULT_TIMEOUT,
                       help="under torchrun: seconds after which a rank that does not answer stops "
                            f"every rank (default {DEFAULT_TIMEOUT:g})")


def add_scenario_args(p: argparse.ArgumentParser, default_case: int | None = None) -> None:
    src = p.add_mutually_exclusive_group(required=default_case is None)
    src.add_argument("--case", type=int, choices=[1, 2, 3], default=default_case,
                     help="paper case (Tables 5, 7, 9)")
    src.add_argument("--scenario", default=None, help="a scenario file (TOML or JSON)")
    p.add_argument("--waypoints", type=positive_int, default=None,
                   help="free waypoints per path (default: the scenario's, 10 in the paper)")


def load_scenario(args: argparse.Namespace):
    if args.scenario is None:
        sc = validated("--case", args.case, Scenario.paper_case)
    else:
        sc = validated("--scenario", args.scenario, Scenario.from_file)
    if args.waypoints is not None:
        sc = validated("--waypoints", args.waypoints,
                        lambda n: dataclasses.replace(sc, n_waypoints=n))
    return sc


def quiet_rank(args: argparse.Namespace) -> None:
    """Under torchrun, on every rank but 0: no progress bar and no output files."""
    args.quiet = True
    for name in OUTPUT_ARGS:
        if hasattr(args, name):
            setattr(args, name, None)


def recorder(args: argparse.Namespace, name: str):
    """A RerunRecorder for ``--rrd`` (checked before any work), or a null context."""
    if not getattr(args, "rrd", None):
        return contextlib.nullcontext(None)
    props = {k: (str(v) if not isinstance(v, int | float | str | bool) else v)
             for k, v in vars(args).items() if v is not None}
    return validated("--rrd", args.rrd, lambda p: RerunRecorder(
        p, recording_name=name, properties=props, every=getattr(args, "rrd_every", 1)))


def validated(flag: str, value, check):
    try:
        return check(value)
    except (ValueError, OSError, ImportError) as exc:
        raise UsageError(f"torchiso: {flag} {value!r}: {exc}") from None
