"""``torchiso fly``: fly a plan's ``result.json`` in the batched flight simulation
(:mod:`torchiso.uav.flight.simulate`): ``--draws K`` wind draws of one fleet as one tensor, a
steady ``--wind`` plus ``--gust`` gusts, per UAV the arrival, tracking errors, clearance and zone
entries, for the fleet the spread of arrivals over the draws. Every option is checked before any
work (one line, exit 2). ``plan --fly K`` flies its plan the same way (:func:`fly_record`).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from typing import Any

import torch

from ..core.io import check_writable
from ..uav.flight.pointmass import airframes
from ..uav.flight.simulate import DT_RANGE_S, FlightResult, fly_plan, format_flight
from ..uav.flight.wind import steady_wind
from ..uav.recording import scene
from ..uav.recording.flown import log_flight
from ..uav.scenario import Scenario
from .common import (
    DTYPES,
    UsageError,
    add_common,
    non_negative_int,
    positive_int,
    recorder,
    validated,
    write_outputs,
)

#: Recorded draws and instants of a flight recording.
RECORDED_DRAWS, RECORD_EVERY_S = 8, 1.0
#: How far (metres) a result's path ends may lie from the scenario's starts and targets.
END_TOLERANCE_M = 1.0


def non_negative_float(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value!r}") from None
    if not 0 <= x < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {value!r}")
    return x


def step_s(value: str) -> float:
    x = non_negative_float(value)
    lo, hi = DT_RANGE_S
    if not lo <= x <= hi:
        raise argparse.ArgumentTypeError(f"must be in [{lo:g}, {hi:g}] s (100 to 10 Hz), got {value!r}")
    return x


def add_parser(sub) -> None:
    p = sub.add_parser("fly", help="fly a plan's result.json in the batched flight simulation")
    p.add_argument("result", metavar="RESULT.json", help="the plan (torchiso plan --out)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", type=int, choices=[1, 2, 3], default=None,
                     help="the paper case planned (default: the result's)")
    src.add_argument("--scenario", default=None, help="the scenario file planned (TOML or JSON)")
    add_flight_args(p, "")
    p.add_argument("--wind", type=non_negative_float, nargs=2, metavar=("SPEED", "FROM"),
                   default=None, help="a steady wind: its speed (m/s) and the bearing it blows from "
                                      "(degrees; default: each UAV envelope's, else calm)")
    p.add_argument("--dt", type=step_s, default=0.1, help="the step, s (0.01 to 0.1)")
    p.add_argument("--rrd", default=None, help="record the planned and flown tracks to this .rrd file")
    add_common(p)


def add_flight_args(p: argparse.ArgumentParser, prefix: str) -> None:
    """``--draws`` and ``--gust`` (``plan``: ``--fly`` and ``--fly-gust``)."""
    if prefix:
        p.add_argument("--fly", type=non_negative_int, default=0, metavar="K",
                       help="after planning, fly the plan K times in the flight simulation and print "
                            "its summary (0: not)")
    else:
        p.add_argument("--draws", type=positive_int, default=1, metavar="K", help="wind draws flown")
    p.add_argument(f"--{prefix}gust", type=non_negative_float, default=0.0, metavar="SIGMA",
                   help="gust intensity (m/s, per horizontal axis)")


@dataclass(frozen=True)
class FlyOptions:
    scenario: Scenario
    paths: torch.Tensor  # (U, P, 3) metres, float64
    arrival_s: float | None
    draws: int
    wind_mps: tuple[float, float] | None
    gust_mps: float
    seed: int
    dt_s: float
    device: torch.device
    dtype: torch.dtype
    label: str


def _record(path: str) -> dict[str, Any]:
    try:
        with open(path) as fh:
            record = json.load(fh)
    except FileNotFoundError:
        raise ValueError("the file does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"not a readable JSON file ({type(exc).__name__})") from None
    if not isinstance(record, dict) or not isinstance(record.get("uavs"), list) or not record["uavs"]:
        raise ValueError("not a plan record (torchiso plan --out): no 'uavs' list")
    for i, u in enumerate(record["uavs"]):
        if not isinstance(u, dict) or "waypoints_m" not in u:
            raise ValueError(f"uavs[{i}] has no 'waypoints_m'")
    return record


def plan_paths(record: dict[str, Any], sc: Scenario) -> torch.Tensor:
    """The record's paths ``(U, P, 3)`` checked against the scenario's fleet."""
    try:
        paths = torch.tensor([u["waypoints_m"] for u in record["uavs"]], dtype=torch.float64)
    except (TypeError, ValueError):
        raise ValueError("uavs[].waypoints_m: must be equal-length lists of [x, y, z] metres") from None
    if paths.ndim != 3 or paths.shape[-1] != 3 or paths.shape[1] < 2:
        raise ValueError(f"uavs[].waypoints_m: must be lists of [x, y, z], got shape {tuple(paths.shape)}")
    if not torch.isfinite(paths).all():
        raise ValueError("uavs[].waypoints_m: not all finite")
    if paths.shape[0] != sc.n_uavs:
        raise ValueError(f"{paths.shape[0]} paths for the scenario's {sc.n_uavs} UAVs")
    ends = torch.tensor([[u.start, u.target] for u in sc.uavs], dtype=torch.float64)
    off = torch.linalg.vector_norm(paths[:, [0, -1]] - ends, dim=-1)
    if float(off.max()) > END_TOLERANCE_M:
        u = int(off.amax(-1).argmax())
        raise ValueError(f"UAV {u + 1}'s path does not start and end at the scenario's start and "
                         f"target (off by {float(off[u].max()):.1f} m): another scenario's plan?")
    return paths


def read_options(args: argparse.Namespace) -> FlyOptions:
    """Every option, checked before any work (one-line :class:`UsageError`, exit 2)."""
    record = validated("RESULT.json", args.result, _record)
    case = args.case if args.case is not None else record.get("case")
    if args.scenario is not None:
        sc = validated("--scenario", args.scenario, Scenario.from_file)
    elif case is not None:
        sc = validated("--case", case, Scenario.paper_case)
    else:
        raise UsageError(f"torchiso fly: {args.result!r} is not a paper case: name the scenario it "
                         "planned with --scenario FILE")
    paths = validated("RESULT.json", args.result, lambda _: plan_paths(record, sc))
    wind = None
    if args.wind is not None:
        speed, frm = args.wind
        if not frm < 360.0:
            raise UsageError(f"torchiso fly: --wind: FROM must be in [0, 360) degrees, got {frm:g}")
        wind = steady_wind(speed, frm)
    check_envelopes(sc)
    if args.out:
        validated("--out", args.out, check_writable)
    arrival = (record.get("feasibility") or {}).get("arrival_time_s")
    return FlyOptions(sc, paths, None if arrival is None else float(arrival), args.draws, wind,
                      args.gust, args.seed, args.dt, args.device, DTYPES[args.dtype],
                      str(args.scenario) if args.scenario else f"case {case}")


def check_envelopes(sc: Scenario) -> None:
    """The fleet's envelopes fly the scenario's speeds (one line, exit 2, if not)."""
    envelopes = [getattr(u, "vehicle", None) for u in sc.uavs]
    validated("vehicle", "envelope", lambda _: airframes(envelopes, sc.v_min, sc.v_max))


def fly(opts: FlyOptions, rec: Any | None) -> FlightResult:
    """Fly the options' plan; with a recorder, log the flown tracks beside the planned paths."""
    result = fly_plan(opts.scenario, opts.paths, draws=opts.draws, wind_mps=opts.wind_mps,
                      gust_mps=opts.gust_mps, seed=opts.seed, dt_s=opts.dt_s, arrival_s=opts.arrival_s,
                      device=opts.device, dtype=opts.dtype,
                      record_every_s=None if rec is None else RECORD_EVERY_S,
                      record_draws=min(opts.draws, RECORDED_DRAWS))
    if rec is not None:
        log_flight(rec, result, opts.paths)
    return result


def run(args: argparse.Namespace) -> int:
    opts = read_options(args)
    with recorder(args, f"fly {opts.label}") as rec:
        if rec is not None:
            sc = opts.scenario
            surface = sc.terrain.surface("cpu", torch.float64)
            scene(rec).log_scenario(sc, lambda x, y: surface.height(x.double(), y.double()),
                                    float(surface.lowest_m))
        result = fly(opts, rec)
    summary = result.to_dict()
    print(format_flight(summary))
    write_outputs(args.out, summary, args.rrd)
    return 0
