"""``torchiso plan``: cooperative multi-UAV path planning (paper §3.2, Tables 6/8/10).

Long runs: SIGINT and SIGTERM stop at the end of the running generation (:mod:`.signals`), with
the result, the checkpoint and the recording written; ``--checkpoint`` saves the whole run state
(:mod:`torchiso.workflows.checkpoint`: the scenario, the settings, ``Planner.state_dict``) every
``--checkpoint-every`` generations and when the run stops, for whatever reason; ``--resume``
continues it bit for bit (same device).

The command reads its options once (:func:`read_options`: every flag checked, one line and exit 2
for a bad one, before any work) into a :class:`PlanOptions`; the run itself reads only that.
"""

from __future__ import annotations

import argparse
import sys
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ..algorithms.registry import get_algorithm
from ..core.io import check_writable, write_json_atomic
from ..monitors.progress import ProgressBar
from ..uav.flight.simulate import format_flight
from ..uav.geo import require_pymap3d
from ..uav.mission import check_export_dir, export_plan
from ..uav.planner import Planner
from ..uav.recording import PlanRows
from ..uav.report import format_plan, plan_record
from ..uav.scenario import Scenario
from ..workflows.checkpoint import Checkpoint, save_checkpoint
from .common import (
    DTYPES,
    add_checkpoint_args,
    add_common,
    add_scenario_args,
    check_pop,
    check_resumed_recording,
    checkpoint_target,
    load_scenario,
    non_negative_int,
    positive_int,
    prepare_compile,
    recorder,
    report_compile,
    resume_from,
    settings_of,
    validated,
    write_outputs,
)
from .fly import FlyOptions, add_flight_args, check_envelopes, fly
from .signals import Stop, stopping

# What defines a run; a resumed run takes them from its checkpoint.
SETTINGS = ("case", "scenario", "waypoints", "algorithm", "pop", "iters", "seed", "device", "dtype",
            "compile", "polish")


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="cooperative multi-UAV path planning (paper §3.2)")
    add_scenario_args(p)
    p.add_argument("--algorithm", default="gwo",
                   help="the engine (default gwo: the measured choice for real plans, see the README; "
                        "iso is the paper's)")
    p.add_argument("--pop", type=positive_int, default=50, help="individuals per UAV sub-population")
    p.add_argument("--iters", type=positive_int, default=100, help="generations")
    p.add_argument("--rrd", default=None, help="record every generation to this .rrd file")
    p.add_argument("--rrd-every", type=positive_int, default=1, help="log every k-th generation")
    p.add_argument("--polish", type=non_negative_int, default=0, metavar="K",
                   help="K gradient steps on the final plan (smooth cost; never worse, and a plan "
                        "that passes the dense feasibility check still passes it)")
    add_checkpoint_args(p, "generations")
    p.add_argument("--export", default=None, metavar="DIR",
                   help="write each UAV's mission (QGC .plan and .waypoints) and fleet.geojson to DIR "
                        "(a scenario with an [origin])")
    p.add_argument("--export-frame", choices=["amsl", "relative"], default="amsl",
                   help="mission altitudes above sea level (default) or relative to each UAV's home")
    p.add_argument("--firmware", choices=["px4", "ardupilot"], default="px4",
                   help="the autopilot named in the .plan files")
    add_flight_args(p, "fly-")
    add_common(p)


class Checkpointer:
    """Saves the planner to the checkpoint file: a generation hook (every ``every`` generations)
    and :meth:`save` when the run stops."""

    def __init__(self, path: Path, every: int, settings: dict[str, Any], planner: Planner) -> None:
        self.path, self.every, self.settings, self.planner = path, every, settings, planner
        self.saved_at = -1

    def __call__(self, planner: Planner) -> None:
        if planner.generation % self.every == 0:
            self.save()

    def save(self) -> None:
        p = self.planner
        if p.generation == self.saved_at or not p.consistent:  # a failed generation: keep the last
            return
        save_checkpoint(self.path, "plan", self.settings,
                        {"scenario": p.scenario.to_dict(), "planner": p.state_dict()})
        self.saved_at = p.generation


def _check_export(sc, directory: str) -> None:
    """Before any work: the plan can be exported (a geographic origin, pymap3d, a directory)."""
    if sc.origin is None:
        raise ValueError("the scenario has no [origin] (lat_deg, lon_deg): its plan is in a local "
                         "frame and cannot be exported")
    require_pymap3d()
    check_export_dir(directory)


@dataclass(frozen=True)
class PlanOptions:
    """What ``torchiso plan`` was asked, read and checked once (:func:`read_options`)."""

    scenario: Scenario
    label: str  # "case 3" or the scenario file, for the recording's name
    case: int | None
    algorithm: str
    pop: int
    iters: int
    seed: int
    device: torch.device | None
    dtype: torch.dtype
    compile: bool
    polish: int
    resumed: Checkpoint | None  # the checkpoint ``--resume`` continues
    checkpoint: Path | None  # where checkpoints go (rank 0), every ``checkpoint_every`` generations
    checkpoint_every: int | None
    settings: dict[str, Any]  # the run-defining settings a checkpoint stores
    out: str | None
    rrd: str | None
    export: str | None
    export_frame: str
    firmware: str
    fly: int  # wind draws to fly the plan in the flight simulation (0: none)
    fly_gust: float
    quiet: bool
    args: argparse.Namespace  # for the recording's properties

    def recording(self, stop: Stop) -> AbstractContextManager[Any]:
        """The ``--rrd`` recorder (``None`` without it), closed shielded from a second signal."""
        return recorder(self.args, f"plan {self.label} {self.algorithm} seed {self.seed}", stop)

    def planner(self) -> Planner:
        """The planner of these options, loaded from the resumed checkpoint if any."""
        planner = validated("--algorithm", self.algorithm, lambda a: Planner(
            self.scenario, a, self.pop, self.iters, seed=self.seed, device=self.device,
            dtype=self.dtype, compile=self.compile, polish=self.polish))
        if self.resumed is not None:
            validated("--resume", self.args.resume, lambda _: load_planner(planner, self.resumed.state))
        return planner


def read_options(args: argparse.Namespace) -> PlanOptions:
    """Every option of ``torchiso plan``, checked before any work: a bad one is a one-line
    :class:`~torchiso.cli.common.UsageError` (exit 2) naming the flag and its value."""
    resumed = resume_from(args, SETTINGS)  # a resumed run takes its settings from the checkpoint
    sc = load_scenario(args, resumed)
    validated("--algorithm", args.algorithm, get_algorithm)
    check_pop("plan", args.pop, [args.algorithm], " per UAV")
    if args.out:
        validated("--out", args.out, check_writable)
    if args.export:
        validated("--export", args.export, lambda d: _check_export(sc, d))
    target = checkpoint_target(args, "generations")
    check_resumed_recording(args)
    if args.fly:
        check_envelopes(sc)
    return PlanOptions(
        scenario=sc, label=f"case {args.case}" if args.case else str(args.scenario), case=args.case,
        algorithm=args.algorithm, pop=args.pop, iters=args.iters, seed=args.seed,
        device=args.device, dtype=DTYPES[args.dtype], compile=args.compile, polish=args.polish,
        resumed=resumed, checkpoint=target, checkpoint_every=args.checkpoint_every,
        settings=settings_of(args, SETTINGS), out=args.out, rrd=args.rrd, export=args.export,
        export_frame=args.export_frame, firmware=args.firmware, fly=args.fly, fly_gust=args.fly_gust,
        quiet=args.quiet, args=args)


def run(args: argparse.Namespace) -> int:
    opts = read_options(args)
    prepare_compile(opts.compile, opts.pop * opts.iters * opts.scenario.n_uavs)
    planner = opts.planner()
    checkpointer = None if opts.checkpoint is None else Checkpointer(
        opts.checkpoint, opts.checkpoint_every, opts.settings, planner)

    error = None
    with stopping(planner.stop) as stop, opts.recording(stop) as rec:
        if rec is not None:
            # its timeline continues at the generation a checkpoint holds
            rec.attach(planner, rows=PlanRows)
        bar = None
        if not opts.quiet:
            bar = ProgressBar(f"plan {planner.algorithm}", lambda p: f"best={p.cost.total.item():.4g}")
            planner.attach(bar)
        if checkpointer is not None:
            planner.register_generation_hook(checkpointer)
        try:
            result = planner.run()
        except Exception as exc:  # keep what was found; the recorder closes the file valid
            error = f"{type(exc).__name__}: {exc}".splitlines()[0]
            result = None
            if planner.generation > 0 and planner.consistent:
                try:
                    result = planner.result(interrupted=True)
                except Exception:
                    result = None
        finally:
            if bar is not None:
                bar.close()
        if checkpointer is not None:
            checkpointer.save()
        flight = None
        if opts.fly and error is None and result is not None and not result.interrupted:
            flight = _fly(opts, result, rec)
    report_compile(planner.compile_stats)
    if checkpointer is not None and checkpointer.saved_at >= 0:
        print(f"wrote {checkpointer.path} (generation {checkpointer.saved_at}; continue with "
              f"--resume {checkpointer.path})")
    if error is not None:
        return _failed(opts, planner, result, error)
    return _report(opts, result, stop, flight)


def _fly(opts: PlanOptions, result: Any, rec: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fly the plan ``opts.fly`` times (``--fly``; into the recording with ``--rrd``): the plan's
    record and the flight's summary."""
    record = plan_record(result, case=opts.case)
    fo = FlyOptions(opts.scenario, result.paths.detach().double().cpu(),
                    record["feasibility"]["arrival_time_s"], opts.fly, None, opts.fly_gust, opts.seed,
                    0.1, opts.device or torch.device("cpu"), opts.dtype, opts.label)
    return record, fly(fo, rec).to_dict()


def _failed(opts: PlanOptions, planner: Planner, result: Any, error: str) -> int:
    """A run that failed: the best plan so far written to ``--out``, the error on stderr."""
    if result is not None and opts.out:
        record = plan_record(result, case=opts.case)
        record["error"] = error
        write_json_atomic(opts.out, record)
        print(f"wrote {opts.out} (the best plan of {record['generations']} generations)")
    if opts.rrd:
        print(f"wrote {opts.rrd} (open with: rerun {opts.rrd})")
    print(f"error: the run failed at generation {planner.generation}: {error}", file=sys.stderr)
    return 1


def _report(opts: PlanOptions, result: Any, stop: Stop,
            flight: tuple[dict[str, Any], dict[str, Any]] | None = None) -> int:
    """The plan's tables (and its flight's, with ``--fly``), ``--out``, the recording's name,
    then the exit code: a stopped run's signal code, 1 for a plan that violates its constraints,
    else the export's outcome."""
    record = plan_record(result, case=opts.case) if flight is None else flight[0]
    print(format_plan(record))
    if flight is not None:
        record["flight"] = flight[1]
        print(format_flight(flight[1]))
    write_outputs(opts.out, record, opts.rrd)
    if result.interrupted:
        print(f"stopped by {stop.name or 'SIGINT'} at generation {result.history.shape[0]}",
              file=sys.stderr)
        return stop.exit_code or 130
    if not record["feasibility"].get("feasible"):
        if opts.export:
            print(f"not exported to {opts.export}: the plan is not feasible", file=sys.stderr)
        print("error: the plan violates its constraints (see Feasibility above)", file=sys.stderr)
        return 1
    if opts.export:
        return _export(opts, result, record["feasibility"]["arrival_time_s"])
    return 0


def _export(opts: PlanOptions, result: Any, arrival_time_s: float) -> int:
    try:
        written = export_plan(opts.scenario, result.paths, opts.export, arrival_time_s=arrival_time_s,
                              frame=opts.export_frame, firmware=opts.firmware)
    except (ValueError, OSError, ImportError) as exc:
        print(f"error: --export {opts.export!r}: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {len(written)} files to {opts.export} (arrival at {arrival_time_s:.1f} s, "
          f"altitudes {opts.export_frame})")
    return 0


def load_planner(planner: Planner, state: dict[str, Any]) -> None:
    """Load a checkpoint's planner state; a state that does not fit is one ``ValueError`` line."""
    try:
        planner.load_state_dict(state["planner"])
    except (KeyError, TypeError, RuntimeError, IndexError) as exc:
        raise ValueError(f"the checkpoint's planner state does not fit ({type(exc).__name__}: "
                         f"{exc})".splitlines()[0]) from None
