"""How many torchiso modules one ``torchiso plan --case 3`` run passes through, from ``cli/plan.py``
``run(args)`` through one generation (``--iters 1``), and how often it returns to one already visited.

    python experiments/architecture/call_path.py [--case 3] [--depth N]

Method: ``sys.setprofile`` records every Python ``call`` event while ``run(args)`` runs. A call
counts when its code file is under ``torchiso/`` and its caller's module is another torchiso module
(a module transition; calls inside one module, and calls into torch or the standard library, do not
count, nor what those call back). ``--depth N`` keeps only transitions at most N torchiso frames
below ``run(args)`` (default 1: the calls ``run(args)`` itself makes, the figure of the main path).
Reported: the transitions, the modules entered, the transitions into a module already visited,
the entries per module, and, for the one generation, the calls the co-evolution loop makes into
the problem (``uav/problem.py``) per evaluation round.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import sys
from pathlib import Path

import torchiso
from torchiso.cli import plan as cli_plan
from torchiso.cli.main import build_parser, given_options

PACKAGE = Path(torchiso.__file__).resolve().parent


def module_of(filename: str) -> str | None:
    if filename.startswith("<"):
        return None
    try:
        name = str(Path(filename).resolve().relative_to(PACKAGE.parent))
        return name if name.startswith("torchiso/") else None
    except ValueError:
        return None


def _is_step(frame, module: str | None) -> bool:
    """A generation of the planner or of the co-evolution loop it runs (``step``)."""
    return frame.f_code.co_qualname in ("Planner.step", "CoEvolution.step") and module is not None


def trace(argv: list[str], depth: int) -> dict:
    args = build_parser().parse_args(argv)
    args.given = given_options(argv)
    transitions: list[tuple[str, str, str]] = []  # (caller module, callee module, function)
    into_problem: list[tuple[int, str, str]] = []  # (round, caller module, problem method)
    stack: list[str | None] = []  # the torchiso module of each live frame (None: outside)
    steps = [0, 0]  # step() frames live, generations begun so far

    def profile(frame, event, arg):
        if event == "call":
            callee = module_of(frame.f_code.co_filename)
            caller = next((m for m in reversed(stack) if m is not None), None)
            level = sum(m is not None for m in stack)  # run(args) is level 1
            if callee is not None and caller is not None and callee != caller and level <= depth:
                transitions.append((caller, callee, frame.f_code.co_qualname))
            if callee is not None and caller is not None and callee.endswith("uav/problem.py") \
                    and not caller.endswith("uav/problem.py") and steps[0]:
                into_problem.append((steps[1], caller, frame.f_code.co_qualname))
            if _is_step(frame, callee):
                steps[1] += steps[0] == 0  # Planner.step runs CoEvolution.step: one generation
                steps[0] += 1
            stack.append(callee)
        elif event == "return" and stack:
            if _is_step(frame, stack.pop()):
                steps[0] -= 1

    sys.setprofile(profile)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            rc = cli_plan.run(args)
    finally:
        sys.setprofile(None)
    seen: set[str] = {"torchiso/cli/plan.py"}
    returns = 0
    entries: collections.Counter[str] = collections.Counter()
    for _, callee, _ in transitions:
        entries[callee] += 1
        if callee in seen:
            returns += 1
        seen.add(callee)
    return {"rc": rc, "transitions": len(transitions), "modules": len(seen - {"torchiso/cli/plan.py"}),
            "returns": returns, "entries": entries, "into_problem": into_problem}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", type=int, default=3)
    ap.add_argument("--depth", type=int, default=1)
    ap.add_argument("--iters", type=int, default=1, help="generations (the difference of two counts "
                    "is what one more generation costs)")
    a = ap.parse_args()
    out = trace(["plan", "--case", str(a.case), "--iters", str(a.iters), "--quiet"], a.depth)
    rounds = trace(["plan", "--case", str(a.case), "--iters", "3", "--quiet"], 0)["into_problem"]
    print(f"torchiso plan --case {a.case} --iters {a.iters} (exit {out['rc']}), depth {a.depth}:")
    print(f"  {out['transitions']} calls into other torchiso modules, {out['modules']} modules "
          f"entered, {out['returns']} returns to a module already visited")
    for mod, n in out["entries"].most_common():
        print(f"    {n:4d}  {mod}")
    print("  calls into uav/problem.py from outside it, per generation (one evaluation round each):")
    for g in sorted({r for r, _, _ in rounds}):
        calls = [f"{fn} ({caller.removeprefix('torchiso/')})" for r, caller, fn in rounds if r == g]
        print(f"    generation {g}: {len(calls)}: {', '.join(calls)}")


if __name__ == "__main__":
    main()
