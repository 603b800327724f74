"""``torchiso mission``: a closed-loop mission (:mod:`torchiso.uav.closedloop`). The fleet flies
its plan in the batched flight simulation, meets the events of ``--events`` at their times and
re-plans when it learns of them, each re-plan under the wall-time deadline ``--replan-budget``;
the flown outcome, every decision and what it cost are printed, written (``--out``), recorded
(``--rrd``: planned, re-planned and flown tracks and the events on ``mission_time``, each re-plan's
cost on ``generation``) and exported (``--export-dir``: each re-plan as mission updates, numbered
in upload order).

Every option is checked before any work (one line, exit 2), the events file like a scenario.
SIGINT and SIGTERM end the mission after the running step with the result so far (exit 130/143);
``--checkpoint`` saves it after every ``--checkpoint-every`` decisions and when it stops, and
``--resume`` continues it bit for bit when the re-plans end at their generation cap.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..algorithms.registry import get_algorithm
from ..core.io import check_writable
from ..uav.closedloop import POLICIES, EventError, Events, Mission, events_from_dict
from ..uav.closedloop.events import read_raw
from ..uav.closedloop.timeline import MissionRecording
from ..uav.closedloop.updates import check_updates, export_updates
from ..uav.scenario import Scenario
from ..workflows.checkpoint import Checkpoint, save_checkpoint
from .common import (
    UsageError,
    add_checkpoint_args,
    add_seed,
    check_pop,
    check_resumed_recording,
    checkpoint_target,
    positive_float,
    positive_int,
    recorder,
    resume_from,
    settings_of,
    validated,
    write_outputs,
)
from .fly import check_envelopes, step_s
from .signals import stopping

# What defines a mission; a resumed one takes them from its checkpoint.
SETTINGS = ("case", "scenario", "policy", "replan_budget", "replan_iters", "algorithm", "pop",
            "iters", "seed", "dt")


def add_parser(sub) -> None:
    p = sub.add_parser("mission", help="fly a plan, meet events, re-plan in time (closed loop)")
    p.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO",
                   help="the scenario file (TOML or JSON); or --case")
    p.add_argument("--case", type=int, choices=[1, 2, 3], default=None, help="a paper case instead")
    p.add_argument("--events", default=None, metavar="EVENTS.toml",
                   help="what happens in the air, and when the fleet learns of it (docs/MODEL.md, "
                        "'Closed-loop missions')")
    p.add_argument("--replan-budget", type=positive_float, default=0.5, metavar="SECONDS",
                   help="the wall-time deadline of a re-plan; the fleet flies the old plan as long")
    p.add_argument("--replan-iters", type=positive_int, default=1000, metavar="N",
                   help="the generation cap of a re-plan (a run is deterministic when each re-plan "
                        "ends here before its deadline)")
    p.add_argument("--policy", choices=POLICIES, default="warm",
                   help="re-plan from what is left of the plan (warm), from scratch (cold), or not")
    p.add_argument("--algorithm", default="gwo", help="the engine")
    p.add_argument("--pop", type=positive_int, default=30, help="individuals per UAV sub-population")
    p.add_argument("--iters", type=positive_int, default=100, help="generations of the first plan")
    p.add_argument("--dt", type=step_s, default=0.1, help="the simulation's step, s (0.01 to 0.1)")
    p.add_argument("--rrd", default=None, help="record the mission to this .rrd file")
    p.add_argument("--export-dir", default=None, metavar="DIR",
                   help="write the first plan and each re-plan's remaining items per UAV (.plan, "
                        ".waypoints) to DIR/<NN>-t<seconds>s/ (a scenario with an [origin])")
    p.add_argument("--firmware", choices=["px4", "ardupilot"], default="px4",
                   help="the autopilot named in the .plan files")
    add_checkpoint_args(p, "decisions")
    add_seed(p)
    p.add_argument("--out", default=None, help="write the mission's summary as JSON to this file")
    p.add_argument("--quiet", action="store_true", help="print the summary only")


@dataclass(frozen=True)
class MissionOptions:
    scenario: Scenario
    events: Events
    raw_events: dict[str, Any]
    label: str
    resumed: Checkpoint | None
    checkpoint: Path | None
    args: argparse.Namespace

    def mission(self) -> Mission:
        a = self.args
        m = Mission(self.scenario, self.events, policy=a.policy, replan_budget_s=a.replan_budget,
                    replan_iters=a.replan_iters, pop=a.pop, algorithm=a.algorithm, plan_iters=a.iters,
                    seed=a.seed, dt_s=a.dt)
        if self.resumed is not None:
            validated("--resume", a.resume, lambda _: m.load_state_dict(self.resumed.state["mission"]))
        return m


def read_options(args: argparse.Namespace) -> MissionOptions:
    """Every option, checked before any work (one-line :class:`UsageError`, exit 2)."""
    resumed = resume_from(args, SETTINGS)
    if resumed is not None:
        sc = validated("--resume", args.resume, lambda _: Scenario.from_dict(resumed.state["scenario"]))
        raw = resumed.state["events"]
    else:
        if (args.scenario is None) == (args.case is None):
            raise UsageError("torchiso mission: give a SCENARIO file or --case (one of them)")
        if args.events is None:
            raise UsageError("torchiso mission: --events EVENTS.toml is required")
        sc = (validated("SCENARIO", args.scenario, Scenario.from_file) if args.scenario
              else validated("--case", args.case, Scenario.paper_case))
        raw = validated("--events", args.events, read_raw)
    try:
        events = events_from_dict(raw, sc)
    except EventError as err:
        raise UsageError(f"torchiso: --events {args.events or args.resume!r}: {err}") from None
    validated("--algorithm", args.algorithm, get_algorithm)
    check_pop("mission", args.pop, [args.algorithm], " per UAV")
    check_envelopes(sc)
    if args.out:
        validated("--out", args.out, check_writable)
    if args.export_dir:
        validated("--export-dir", args.export_dir, lambda d: check_updates(sc, d))
    target = checkpoint_target(args, "decisions")
    check_resumed_recording(args)
    label = f"case {args.case}" if args.case else str(args.scenario)
    return MissionOptions(sc, events, raw, label, resumed, target, args)


def run(args: argparse.Namespace) -> int:
    opts = read_options(args)
    mission = opts.mission()
    saved = {"n": -1}

    def save(m: Mission) -> None:
        if opts.checkpoint is None:
            return
        n = len(m.decisions) + len(m.plans)
        if n == saved["n"]:
            return
        save_checkpoint(opts.checkpoint, "mission", settings_of(args, SETTINGS),
                        {"scenario": opts.scenario.to_dict(), "events": opts.raw_events,
                         "mission": m.state_dict()})
        saved["n"] = n

    def after(m: Mission) -> None:
        if not args.quiet and m.decisions and m.decisions[-1]["index"] > after.shown:  # type: ignore[attr-defined]
            after.shown = m.decisions[-1]["index"]  # type: ignore[attr-defined]
            print(_decision_line(m.decisions[-1]), flush=True)
        if opts.checkpoint is not None and len(m.decisions) % args.checkpoint_every == 0:
            save(m)

    after.shown = len(mission.decisions)  # type: ignore[attr-defined]
    with stopping() as stop, recorder(args, f"mission {opts.label} {args.policy} seed {args.seed}",
                                      stop) as rec:
        stopped = mission.run(stop.flag, after)
        save(mission)
        if rec is not None:
            MissionRecording(rec).log(mission)
    summary = mission.summary()
    summary["scenario"] = opts.label
    summary["stopped"] = stopped
    print(format_summary(summary))
    write_outputs(args.out, summary, args.rrd)
    if opts.checkpoint is not None and saved["n"] >= 0:
        print(f"wrote {opts.checkpoint} (continue with --resume {opts.checkpoint})")
    if args.export_dir and mission.plans:
        try:
            written = export_updates(mission, args.export_dir, firmware=args.firmware)
        except (ValueError, OSError, ImportError) as exc:
            print(f"error: --export-dir {args.export_dir!r}: {exc}", file=sys.stderr)
            return 1
        print(f"wrote {len(written)} mission updates to {args.export_dir}")
    if stopped:
        print(f"stopped by {stop.name or 'SIGINT'} at {mission.t_s:.1f} s of mission", file=sys.stderr)
        return stop.exit_code or 130
    return 0


def _decision_line(d: dict[str, Any]) -> str:
    what = "; ".join(d["labels"])
    if d["status"] == "kept":
        return f"{d['known_s']:7.1f} s  {what}: kept the plan"
    acts = ", ".join(f"UAV {u} {a}" for u, a in zip(d["uavs"], d["actions"], strict=True))
    return (f"{d['known_s']:7.1f} s  {what}: {d['status']} in {d['wall_s']:.2f} s "
            f"({d['generations']} generations; switch at {d['switch_s']:.1f} s, arrival "
            f"{d['arrival_s']:.1f} s): {acts}")


def format_summary(s: dict[str, Any]) -> str:
    """The text of :meth:`Mission.summary`."""
    def num(x: Any, fmt: str = ".1f") -> str:
        return "-" if x is None else format(x, fmt)

    lines = [f"Mission {s['scenario']} ({s['policy']} re-plans, deadline {s['replan_budget_s']:g} s): "
             f"{len(s['events'])} events, {len(s['decisions'])} decisions, ended at {s['time_s']:.1f} s"]
    walls = s["replan_wall_s"]
    if walls:
        ordered = sorted(walls)
        lines.append(f"Re-plan latency: median {ordered[len(ordered) // 2]:.3f} s, worst {ordered[-1]:.3f} s")
    fallbacks = [d for d in s["decisions"] if d["status"] == "fallback"]
    for d in fallbacks:
        lines.append(f"Fallback at {d['known_s']:.1f} s: " + ", ".join(
            f"UAV {u} {a}" for u, a in zip(d["uavs"], d["actions"], strict=True))
            + (f" (best plan found: {d['violations'][0]})" if d["violations"] else ""))
    lines.append("Lost: " + (", ".join(f"UAV {u} at {t:.1f} s" for u, t in s["lost"].items()) or "none")
                 + "; landed away from the target: "
                 + (", ".join(f"UAV {u}" for u in s["landed_away"]) or "none"))
    lines.append(f"Arrival spread of the survivors: {num(s['arrival_spread_s'], '.2f')} s"
                 + ("" if s["all_survivors_arrived"] else " (not all arrived)"))
    entries = s["zone_entries_after_known"]
    inside = ", ".join(f"UAV {z['uav']} {z['zone']!r} {z['seconds_inside']:.0f} s" for z in entries)
    lines.append(f"Zone entries after the fleet knew: {s['zone_entries_total']} "
                 f"({s['no_fly_entries']} no-fly)"
                 + (f": {inside}" if entries else ""))
    lines.append(f"Least separation {num(s['min_separation_m'])} m, least clearance "
                 f"{num(s['min_clearance_m'])} m")
    return "\n".join(lines)
