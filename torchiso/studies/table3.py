"""The benchmark study of paper §3.1: Table 3 (worst, best, mean, std over runs) and Fig. 7.

Protocol (the paper's): every algorithm runs ``runs`` (30) times on each Table 1 function,
population 30, 500 generations, D = 30; the runs of one algorithm on one function are one batched
tensor ``(runs, N, D)``. All algorithms share the seed (common random numbers). With
``shifted=True`` each function's optimum is moved to a seeded random point
(:mod:`torchiso.problems.benchmarks`); reporting both keeps the origin bias of GWO-type updates
visible.

The study stops and resumes one record (function, algorithm) at a time: ``save(state)`` receives
``{"done": [records]}``, ``state=`` skips them, and a :class:`~torchiso.core.stop.StopFlag` or
Ctrl-C returns the finished records. The rules: docs/MODEL.md, "Studies", "Stopping and resuming".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import torch

from ..algorithms.registry import get_algorithm
from ..core.stop import StopFlag
from ..monitors.progress import ProgressBar
from ..problems.benchmarks import FUNCTIONS, get_function, shift_vector, shifted
from ..workflows.minimize import minimize


def run_study(
    algorithms: Sequence[str] = ("iso", "so", "gwo", "pso"),
    functions: Sequence[str] = ("f1", "f2", "f3", "f4"),
    *,
    runs: int = 30,
    pop_size: int = 30,
    iters: int = 500,
    dim: int = 30,
    shifted_optimum: bool = False,
    seed: int = 0,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    progress: bool = False,
    recorder: Any = None,
    record_runs: bool = False,
    callback: Callable[[Any], None] | None = None,
    stop: StopFlag | None = None,
    state: dict[str, Any] | None = None,
    save: Callable[[dict[str, Any]], None] | None = None,
    save_every: int = 1,
) -> list[dict[str, Any]]:
    """Run the protocol; one record per (function, algorithm), ranks by mean within a function.

    ``params`` maps an algorithm to hyper-parameters other than its defaults. ``recorder`` (a
    :class:`~torchiso.monitors.rerun.RerunRecorder`) receives the convergence curves of each function
    (log10 of the best-so-far; every run too with ``record_runs``; the mean only for the records a
    resumed study had finished). ``callback(optimizer)`` runs after every generation. ``stop``,
    ``state``, ``save``, ``save_every``: see the module docstring and docs/MODEL.md, "Stopping and
    resuming".
    """
    for name, value in (("runs", runs), ("pop_size", pop_size), ("iters", iters), ("dim", dim)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    algos = [get_algorithm(a).name for a in algorithms]
    fns = [get_function(f) for f in functions]
    bar = ProgressBar("bench", total=len(algos) * len(fns) * iters) if progress else None
    records: list[dict[str, Any]] = []
    done = {(r["function"], r["algorithm"]): r for r in (state or {}).get("done", [])}
    finished: list[dict[str, Any]] = []  # in the order they finished, for save()

    def saved() -> None:
        if save is not None:
            save({"done": [dict(r) for r in finished]})

    try:
        for fn in fns:
            objective = fn.fn
            if shifted_optimum:
                # seeded by the function's place in Table 1, not in the list asked for, so that
                # a function has the same optimum whichever others run with it
                k = list(FUNCTIONS).index(fn.name)
                offset = shift_vector(fn, dim, seed + 1000 + k, device=device,
                                      dtype=dtype or torch.get_default_dtype())
                objective = shifted(fn, offset)
            group = []
            histories: dict[str, torch.Tensor] = {}
            for alg in algos:
                if (fn.name, alg) in done:
                    rec = dict(done[fn.name, alg])
                    group.append(rec)
                    finished.append(rec)
                    histories[alg] = torch.tensor(rec["curve"])
                    continue
                if bar is not None:
                    bar.status = (lambda o, alg=alg, fn=fn:
                                  f"{fn.name} {alg} best={o.best_f.min().item():.3g}")

                try:
                    res = minimize(objective, fn.low, fn.high, alg, pop_size, iters, dim=dim,
                                   batch_shape=(runs,), seed=seed, device=device, dtype=dtype,
                                   monitors=() if bar is None else (bar,), callback=callback,
                                   stop=stop, **(params or {}).get(alg, {}))
                except KeyboardInterrupt:
                    res = None
                if res is None or res.interrupted:
                    records.extend(group)
                    saved()
                    return records
                final = res.best_f.double().cpu()
                curve = res.history.double().mean(dim=-1).cpu()
                rec = {
                    "function": fn.name,
                    "algorithm": alg,
                    "shifted": shifted_optimum,
                    "worst": final.max().item(),
                    "best": final.min().item(),
                    "mean": final.mean().item(),
                    "std": final.std().item() if runs > 1 else 0.0,
                    "rank": None,
                    "seconds": res.seconds,
                    "evaluations": res.evaluations,
                    "curve": curve.tolist(),
                    "finals": final.tolist(),
                }
                group.append(rec)
                finished.append(rec)
                if len(finished) % save_every == 0:
                    saved()
                histories[alg] = res.history.double().cpu().T  # (runs, iters)
            if recorder is not None:
                recorder.log_curves(f"{fn.name}{' shifted' if shifted_optimum else ''}",
                                    histories, runs=record_runs, log10=True)
            _rank(group)
            records.extend(group)
        saved()
    finally:
        if bar is not None:
            bar.close()
    return records


def check_state(state: dict[str, Any], algorithms: Sequence[str], functions: Sequence[str]) -> None:
    """A one-line ``ValueError`` unless ``state`` (what ``save`` received) can resume a study of
    ``algorithms`` on ``functions``."""
    done = state.get("done")
    if not isinstance(done, list) or not all(isinstance(r, dict) for r in done):
        raise ValueError("the study state lacks its finished records")
    algos = {get_algorithm(a).name for a in algorithms}
    fns = {get_function(f).name for f in functions}
    for r in done:
        if r.get("algorithm") not in algos or r.get("function") not in fns:
            raise ValueError(f"the study state holds a record of {r.get('algorithm')!r} on "
                             f"{r.get('function')!r}, not of this study")


def _rank(group: list[dict[str, Any]]) -> None:
    """Rank by mean final value (1 = best); ties share the smaller rank."""
    means = [r["mean"] if not math.isnan(r["mean"]) else math.inf for r in group]
    for r, m in zip(group, means, strict=True):
        r["rank"] = 1 + sum(other < m for other in means)


def format_table(records: list[dict[str, Any]]) -> str:
    """Table 3's layout: per function the worst/best/mean/std rows, algorithms as columns."""
    algos = list(dict.fromkeys(r["algorithm"] for r in records))
    fns = list(dict.fromkeys(r["function"] for r in records))
    by = {(r["function"], r["algorithm"]): r for r in records}
    width = 12
    head = f"{'F':<4}{'Result':<8}" + "".join(f"{a.upper():>{width}}" for a in algos)
    lines = [head, "-" * len(head)]
    for fn in fns:
        for row in ("worst", "best", "mean", "std"):
            label = fn if row == "worst" else ""
            cells = "".join(f"{by[fn, a][row]:>{width}.4g}" for a in algos)
            lines.append(f"{label:<4}{row.capitalize():<8}{cells}")
        ranks = "".join(f"{by[fn, a]['rank']:>{width}d}" for a in algos)
        secs = "".join(f"{by[fn, a]['seconds']:>{width}.2f}" for a in algos)
        lines.append(f"{'':<4}{'Rank':<8}{ranks}")
        lines.append(f"{'':<4}{'Seconds':<8}{secs}")
    return "\n".join(lines)
