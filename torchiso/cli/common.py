"""What every command shares: the one-line usage errors, argument types, the scenario, recorder
and checkpoint options."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from ..algorithms.registry import get_algorithm
from ..core.compile import BREAK_EVEN_EVALUATIONS, CompileStats, repays_compile, use_persistent_cache
from ..core.io import check_writable, write_json_atomic
from ..monitors.rerun import RerunRecorder
from ..monitors.rerun.stream import partial_path
from ..uav import Scenario
from ..workflows.checkpoint import Checkpoint, CheckpointError, load_checkpoint
from ..workflows.distributed import DEFAULT_TIMEOUT, is_main
from .signals import Stop

# the arguments that name files a command writes: under torchrun only rank 0 writes them
OUTPUT_ARGS = ("out", "rrd", "plot", "export")

DTYPES = {"float32": torch.float32, "float64": torch.float64}


class UsageError(Exception):
    """A bad argument: printed as one line, exit code 2."""


def write_outputs(out: str | None, record: dict[str, Any], rrd: str | None) -> None:
    """Write ``record`` to ``out`` (JSON, atomically) and say so, and name the recording ``rrd``
    that the run wrote, with how to open it; either may be absent."""
    if out:
        write_json_atomic(out, record)
        print(f"wrote {out}")
    if rrd:
        print(f"wrote {rrd} (open with: rerun {rrd})")


def shown_default(value: Any) -> str:
    """A default as it is typed: lists comma-separated, a run of integers as ``first-last``."""
    if isinstance(value, list | tuple):
        if len(value) > 2 and all(isinstance(v, int) for v in value) \
                and list(value) == list(range(value[0], value[0] + len(value))):
            return f"{value[0]}-{value[-1]}"
        return ",".join(map(str, value))
    return f"{value:g}" if isinstance(value, float) else str(value)


class HelpFormatter(argparse.HelpFormatter):
    """``--help`` states every option's default (the README's Commands list states the same)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (not action.option_strings or "default" in text
                or any(action.default is v for v in (None, False, argparse.SUPPRESS))):
            return text
        shown = shown_default(action.default).replace("%", "%%")
        return f"{text} (default {shown})" if text else f"default {shown}"


class Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def csv_list(value: str) -> list[str]:
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"empty list {value!r}")
    return items


def _integer_at_least(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    def parse(value: str) -> int:
        try:
            n = int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {value!r}") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {n}")
        if maximum is not None and n > maximum:
            raise argparse.ArgumentTypeError(f"must be <= {maximum}, got {n}")
        return n

    return parse


positive_int = _integer_at_least(1)
non_negative_int = _integer_at_least(0)
# torch seeds its generators with 64 bits; a signed 64-bit seed leaves the studies room for the
# offsets they add per function and dimension, and fits every file format that stores it
seed_int = _integer_at_least(0, 2**63 - 1)


def check_pop(command: str, pop: int, algorithms: Sequence[str], unit: str = "") -> None:
    """Before any work: ``--pop`` is at least what each algorithm needs (``unit``: " per UAV")."""
    for name in algorithms:
        cls = get_algorithm(name)
        if pop < cls.min_pop_size:
            raise UsageError(f"torchiso {command}: --pop: {cls.name} needs at least "
                             f"{cls.min_pop_size} individuals{unit}, got {pop}")


def positive_float(value: str) -> float:
    """A finite number > 0."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value!r}") from None
    if not 0 < x < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {value!r}")
    return x


def device_arg(value: str) -> torch.device:
    try:
        dev = torch.device(value)
    except (RuntimeError, ValueError):
        raise argparse.ArgumentTypeError(f"unknown device {value!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise argparse.ArgumentTypeError(f"device {value!r} requested but CUDA is not available")
    return dev


def add_seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=seed_int, default=0, help="random seed, 0 to 2^63 - 1 (default 0)")


def add_common(p: argparse.ArgumentParser) -> None:
    add_seed(p)
    p.add_argument("--device", type=device_arg, default=torch.device("cpu"), help="cpu, cuda, cuda:1")
    p.add_argument("--dtype", choices=sorted(DTYPES), default="float32", help="the floating-point type")
    p.add_argument("--out", default=None, help="write results as JSON to this file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    if p.prog.split()[-1] in ("plan", "compare"):
        p.add_argument("--compile", action="store_true", help=COMPILE_HELP)
        p.add_argument("--dist-timeout", type=positive_float, default=DEFAULT_TIMEOUT,
                       help="under torchrun: seconds after which a rank that does not answer stops "
                            f"every rank (default {DEFAULT_TIMEOUT:g})")


COMPILE_HELP = (
    "run the fitness through torch.compile (eager fallback with a warning). It costs a one-time "
    "compilation in every process: 1-2 min with a cold cache, 5-20 s with a warm one, on a 2-core "
    "CPU (the on-disk cache: $TORCHINDUCTOR_CACHE_DIR, default ~/.cache/torchiso/inductor); it "
    f"repays that only from about {BREAK_EVEN_EVALUATIONS:,} evaluations (pop x iters x UAVs, a "
    "study's algorithms and runs included; it warns below). Its floats differ from eager's at "
    "rounding level, so the plan found may differ from eager's")


def compile_warning(evaluations: int, counted: str = "pop x iters x UAVs") -> str | None:
    """The one-line warning for a ``--compile`` run of ``evaluations`` candidate evaluations
    (``counted``: the product they are) that cannot repay its compilation
    (:func:`~torchiso.core.compile.repays_compile`), else ``None``."""
    if repays_compile(evaluations):
        return None
    return (f"warning: --compile: {evaluations:,} evaluations ({counted}) are too few to "
            f"repay the one-time compilation (break-even about {BREAK_EVEN_EVALUATIONS:,}); "
            "this run will likely take longer than without --compile")


def prepare_compile(compile: bool, evaluations: int | None = None,
                    counted: str = "pop x iters x UAVs") -> None:
    """With ``--compile`` (``compile``), before any work: the persistent compile cache, and on
    rank 0 the warning of :func:`compile_warning` (stderr) when ``evaluations`` is given."""
    if not compile:
        return
    use_persistent_cache()
    message = None if evaluations is None else compile_warning(evaluations, counted)
    if message is not None and is_main():
        print(message, file=sys.stderr)


def report_compile(stats: CompileStats | None) -> None:
    """On rank 0, one line on stderr: what compiling the fitness cost and the cache's state."""
    if stats is not None and stats.graphs and is_main():
        print(stats.summary(), file=sys.stderr)


def report_study_compile(study: Mapping[str, Any]) -> None:
    """On rank 0, one line on stderr for a compiled study: each algorithm's compile time and
    cache state (its record's ``compile``; a resumed study's earlier algorithms keep theirs). A
    polished row repeats its search's record, and its compilation is not named again."""
    parts = [f"{name} {r['compile']['seconds']:.1f} s ({r['compile']['cache']})"
             for name, r in study["algorithms"].items()
             if r.get("compile", {}).get("graphs") and "polish" not in r]
    if parts and is_main():
        print(f"compiled the fitness: {', '.join(parts)}", file=sys.stderr)


def add_scenario_args(p: argparse.ArgumentParser, default_case: int | None = None) -> None:
    # not required by the parser: a resumed run takes its scenario from the checkpoint
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", type=int, choices=[1, 2, 3], default=default_case,
                     help="paper case (Tables 5, 7, 9)")
    src.add_argument("--scenario", default=None, help="a scenario file (TOML or JSON)")
    p.add_argument("--waypoints", type=positive_int, default=None,
                   help="free waypoints per path (default: the scenario's, 10 in the paper)")


def load_scenario(args: argparse.Namespace, checkpoint: Checkpoint | None = None) -> Scenario:
    """The scenario of ``--case``/``--scenario``, or the one a resumed checkpoint holds."""
    if checkpoint is not None:
        return validated("--resume", str(checkpoint.path), lambda _: Scenario.from_dict(
            checkpoint.state["scenario"]))
    if args.scenario is None and args.case is None:
        raise UsageError(f"torchiso {args.command}: one of the arguments --case --scenario is required")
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


@contextlib.contextmanager
def recorder(args: argparse.Namespace, name: str, stop: Stop | None = None) -> Iterator[Any]:
    """A RerunRecorder for ``--rrd`` (checked before any work), or ``None``. It is closed in
    ``stop.shielded()``, so that a second signal cannot cut its footer."""
    if not getattr(args, "rrd", None):
        yield None
        return
    props = {k: (str(v) if not isinstance(v, int | float | str | bool) else v)
             for k, v in vars(args).items() if v is not None and k != "given"}
    rec = validated("--rrd", args.rrd, lambda p: RerunRecorder(
        p, recording_name=name, properties=props, every=getattr(args, "rrd_every", 1)))
    try:
        yield rec
    finally:
        with stop.shielded() if stop is not None else contextlib.nullcontext():
            rec.close()


# --- checkpoints and resuming ---------------------------------------------------------------------
def add_checkpoint_args(p: argparse.ArgumentParser, unit: str) -> None:
    p.add_argument("--checkpoint", default=None,
                   help=f"write the whole run state to this file every --checkpoint-every {unit} "
                        "and when the run stops (default with --resume: the resumed file)")
    p.add_argument("--checkpoint-every", type=positive_int, default=None,
                   help=f"{unit} between two checkpoints (default {CHECKPOINT_EVERY[unit]})")
    p.add_argument("--resume", default=None,
                   help="continue the run a --checkpoint file holds, with its settings")


# Default spacing of periodic checkpoints: a checkpoint of case 3 at 10^4 individuals per UAV
# (5.1 MB) takes 0.03-0.05 s to write on one CPU core, where a generation takes 0.85 s; every
# 100 generations costs nothing measurable and loses at most 100 generations to a hard kill.
CHECKPOINT_EVERY = {"generations": 100, "records": 1, "decisions": 1}


def settings_of(args: argparse.Namespace, names: Sequence[str]) -> dict[str, Any]:
    """The run-defining settings ``names`` of the command line, JSON-ready."""
    return {n: (str(v) if isinstance(v, torch.device) else v)
            for n, v in ((n, getattr(args, n)) for n in names)}


def resume_from(args: argparse.Namespace, names: Sequence[str]) -> Checkpoint | None:
    """Load ``--resume`` (one-line error, exit 2, for a missing, corrupt or foreign file) and take
    the settings ``names`` from it; an option written on the command line that contradicts the
    checkpoint is an error naming it."""
    if args.resume is None:
        return None
    try:
        ck = load_checkpoint(args.resume, args.command)
    except CheckpointError as exc:  # its reason alone: the flag and the file name it already
        raise UsageError(f"torchiso: --resume {args.resume!r}: {exc.reason}") from None
    except FileNotFoundError:
        raise UsageError(f"torchiso: --resume {args.resume!r}: the file does not exist") from None
    mine = settings_of(args, names)
    for name in names:
        if name not in ck.settings:
            raise UsageError(f"torchiso: --resume {args.resume!r}: the checkpoint lacks the setting "
                             f"{name!r}")
        theirs = ck.settings[name]
        if name in getattr(args, "given", ()) and mine[name] != theirs:
            flag = "--" + name.replace("_", "-")
            raise UsageError(f"torchiso: {flag} {mine[name]!r} contradicts the checkpoint "
                             f"{args.resume!r} ({flag} {theirs!r}); a resumed run keeps its settings")
        setattr(args, name, validated("--resume", theirs, device_arg) if name == "device" else theirs)
    return ck


def checkpoint_target(args: argparse.Namespace, unit: str) -> Path | None:
    """Where checkpoints go (checked before any work): ``--checkpoint``, or the resumed file. An
    existing file that is not the one resumed is never overwritten: it holds another run. Under
    torchrun only rank 0 writes it (every rank reads a resumed one)."""
    path = args.checkpoint or args.resume
    if path is None or not is_main():
        return None
    target = validated("--checkpoint", path, lambda p: check_writable(p, "checkpoint"))
    resumed = args.resume is not None and Path(args.resume).resolve() == target.resolve()
    if target.exists() and not resumed:
        raise UsageError(f"torchiso: --checkpoint {path!r}: the file exists (continue it with "
                         f"--resume {path}, or remove it)")
    if args.checkpoint_every is None:
        args.checkpoint_every = CHECKPOINT_EVERY[unit]
    return target


def check_resumed_recording(args: argparse.Namespace) -> None:
    """A resumed run records to a new file: refuse one that exists (the first part of the run,
    or what a killed run left in ``<path>.partial``), so that no recording is overwritten."""
    if args.resume is None or not getattr(args, "rrd", None):
        return
    for p in (Path(args.rrd), partial_path(Path(args.rrd))):
        if p.exists():
            raise UsageError(f"torchiso: --rrd {args.rrd!r}: {str(p)!r} exists; a resumed run records "
                             "to a new file (its generation timeline continues where the checkpoint "
                             "stopped)")


def validated(flag: str, value, check):
    try:
        return check(value)
    except (ValueError, OSError, ImportError) as exc:
        raise UsageError(f"torchiso: {flag} {value!r}: {exc}") from None
