"""Registered algorithms on COCO's BBOB suite, through COCO's own ``cocoex`` (problems, targets, logger).

The experiment of Hansen et al., "COCO: a platform for comparing continuous optimizers in a
black-box setting" (Optim. Methods Softw. 36, 2021), and of the BBOB workshops: the 24 noiseless
functions of the ``bbob`` suite in dimension ``D``, several instances each, ``budget_multiplier *
D`` evaluations per run, every evaluation seen by COCO's ``bbob`` observer (the folder layout that
``cocopp`` post-processes), a run ending at the final target ``1e-8`` above the optimum or at its
budget. The instances of one (function, dimension) are the batch entries of one optimizer
``(instances, N, D)``; COCO takes one point at a time, so every instance has its own observer and
its candidates are evaluated one row after another, in the order the algorithm asked for them.

Key choice: every algorithm's schedule horizon ``iters`` is the number of generations its budget
allows, so schedules run their whole course; float64 throughout; common random numbers. The
batching, the rows not evaluated and the settings: docs/MODEL.md, "Studies", "BBOB".
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..algorithms.registry import get_algorithm
from ..core.optimizer import Optimizer
from ..core.optional import require

#: The dimensions of COCO's ``bbob`` suite.
BBOB_DIMS = (2, 3, 5, 10, 20, 40)
#: The functions of the ``bbob`` suite and its five groups.
BBOB_FUNCTIONS = tuple(range(1, 25))
FUNCTION_GROUPS: dict[str, tuple[int, ...]] = {
    "separable": (1, 2, 3, 4, 5),
    "low/moderate conditioning": (6, 7, 8, 9),
    "high conditioning": (10, 11, 12, 13, 14),
    "multimodal, adequate structure": (15, 16, 17, 18, 19),
    "multimodal, weak structure": (20, 21, 22, 23, 24),
}
#: Algorithms whose population follows the dimension and restarts (IPOP) instead of ``pop_size``.
STRATEGIES = ("cmaes", "sep-cmaes")


def import_cocoex():
    """``cocoex``, or a one-line install hint."""
    return require("cocoex", "the BBOB study", "bbob")


def parse_int_list(name: str, value: str | Sequence[int]) -> list[int]:
    """``"1-5"``, ``"2,5,10"``, ``"1-3,7"`` or a sequence of ints; one-line error naming ``name``."""
    if not isinstance(value, str):
        items = list(value)
        if not items or any(isinstance(v, bool) or not isinstance(v, int) for v in items):
            raise ValueError(f"{name} must be a non-empty list of integers, got {value!r}")
        return items
    out: list[int] = []
    for part in value.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise ValueError(f"{name} must be integers and ranges like 1-5,7, got {value!r}")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        out.extend(range(lo, hi + 1))
    return out


class SettingError(ValueError):
    """A bad setting of the study: ``name`` (the parameter) and ``reason``, in one line."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"{name}: {reason}")
        self.name, self.reason = name, reason


def check_settings(algorithms: Sequence[str], dims: Sequence[int], instances: Sequence[int],
                   functions: Sequence[int], budget_multiplier: float, pop_size: int,
                   out: str | Path) -> list[str]:
    """Validate every argument before any work (one-line :class:`SettingError`); returns the
    algorithm names."""
    try:
        names = [get_algorithm(a).name for a in algorithms]
    except ValueError as exc:
        raise SettingError("algorithms", str(exc)) from None
    if len(set(names)) != len(names):
        raise SettingError("algorithms", f"must be distinct, got {list(algorithms)}")
    for d in dims:
        if d not in BBOB_DIMS:
            raise SettingError("dims", f"{d} is not a bbob dimension ({', '.join(map(str, BBOB_DIMS))})")
    for f in functions:
        if f not in BBOB_FUNCTIONS:
            raise SettingError("functions", f"{f} is not a bbob function (1-24)")
    for i in instances:
        if not 1 <= i <= 100:
            raise SettingError("instances", f"{i} is not a bbob instance (1-100)")
    for name, items in (("dims", dims), ("instances", instances), ("functions", functions)):
        if len(set(items)) != len(items):
            raise SettingError(name, f"must be distinct, got {list(items)}")
    if (isinstance(budget_multiplier, bool) or not isinstance(budget_multiplier, int | float)
            or not math.isfinite(budget_multiplier) or budget_multiplier <= 0):
        raise SettingError("budget_multiplier", f"must be a finite number > 0, got {budget_multiplier!r}")
    if dims and int(budget_multiplier * min(dims)) < 1:  # the budget of a run: int(this x D)
        raise SettingError("budget_multiplier", f"{budget_multiplier:g} x D leaves no evaluation at "
                                                f"D = {min(dims)}; give at least {1 / min(dims):g}")
    if isinstance(pop_size, bool) or not isinstance(pop_size, int) or pop_size < 4:
        raise SettingError("pop_size", f"must be an integer >= 4, got {pop_size!r}")
    folder = Path(out)
    if re.search(r"\s", str(folder.resolve())):
        raise SettingError("out", f"must be a path without spaces (COCO's option syntax), got {str(out)!r}")
    if folder.exists() and not folder.is_dir():
        raise SettingError("out", f"{str(out)!r} is not a folder")
    for a in names:
        if (folder / a).exists():
            raise SettingError("out", f"{str(folder / a)!r} exists; COCO would write beside it, give a "
                                      "new folder")
    return names


def setup(algorithm: str, dim: int, budget: int, pop_size: int) -> tuple[int, dict[str, Any]]:
    """The population and parameters of ``algorithm`` in the study (docs/MODEL.md, "BBOB", "Settings")."""
    if algorithm in STRATEGIES:
        lam = 4 + int(3 * math.log(dim))
        return lam, {"ipop": True, "max_evals": budget}
    return pop_size, {}


def evaluations_per_generation(cls: type[Optimizer], dim: int, pop_size: int,
                               params: Mapping[str, Any]) -> int:
    """What one generation after the initial one costs, measured on a throwaway run."""
    probe = cls(-1.0, 1.0, pop_size, iters=3, dim=dim, seed=0, dtype=torch.float64, **params)
    for _ in range(2):
        probe.step(lambda x: (x * x).sum(-1))
    return probe.evaluations - pop_size


def run_problem(
    algorithm: str,
    problems: Sequence[Any],
    budget: int,
    pop_size: int,
    *,
    seed: int = 0,
    params: Mapping[str, Any] | None = None,
    device: torch.device | str | None = None,
) -> list[dict[str, Any]]:
    """One algorithm on the given cocoex problems (the instances of one function and dimension),
    batched over them; every problem should already be observed. Returns one record per problem."""
    cls = get_algorithm(algorithm)
    dim = problems[0].dimension
    n, extra = setup(cls.name, dim, budget, pop_size)
    extra = {**extra, **(params or {})}
    per_gen = n if cls.name in STRATEGIES else evaluations_per_generation(cls, dim, n, extra)
    iters = max(2, 1 + math.ceil((budget - n) / per_gen))
    lower = torch.tensor(np.stack([p.lower_bounds for p in problems]), dtype=torch.float64)
    upper = torch.tensor(np.stack([p.upper_bounds for p in problems]), dtype=torch.float64)
    opt = cls(lower, upper, n, iters=iters, batch_shape=(len(problems),), seed=seed, device=device,
              dtype=torch.float64, **extra)
    running = [True] * len(problems)
    start = time.perf_counter()
    generations = 0
    while any(running):
        x = opt.ask()
        rows = x.detach().cpu().numpy()
        used = _used_rows(opt, x)
        f = np.full(rows.shape[:2], np.inf)
        for i, p in enumerate(problems):
            if running[i]:
                running[i] = _evaluate(p, rows[i], used[i], f[i], budget)
        opt.tell(torch.from_numpy(f).to(device=opt.device))
        generations += 1
        running = [r and not d for r, d in zip(running, _finished(opt), strict=True)]
    seconds = time.perf_counter() - start
    return [{"function": p.id_function, "instance": p.id_instance, "dim": dim,
             "evaluations": int(p.evaluations), "final_target_hit": bool(p.final_target_hit),
             "best_f": float(p.best_observed_fvalue1), "rounds": generations,
             "pop_size": n, "iters": iters, "batch_seconds": seconds}
            for p in problems]


def _used_rows(opt: Optimizer, x: torch.Tensor) -> np.ndarray:
    """Which asked rows the algorithm will read: all, or CMA-ES's ``active`` mask under IPOP."""
    active = getattr(opt.state, "active", None) if opt.generation > 0 else None
    if active is None:
        return np.ones(x.shape[:2], dtype=bool)
    return active.detach().cpu().numpy().reshape(x.shape[:2])


def _finished(opt: Optimizer) -> list[bool]:
    """Entries whose algorithm stopped by itself (CMA-ES out of restarts or budget)."""
    strategy = getattr(opt.state, "strategy", None)
    done = getattr(strategy, "done", None)
    if done is None:
        return [False] * opt.batch_shape[0]
    return done.cpu().reshape(-1).tolist()


def _evaluate(problem: Any, rows: np.ndarray, used: np.ndarray, out: np.ndarray, budget: int) -> bool:
    """Evaluate the used rows in order into ``out`` until the budget or the final target; returns
    whether the run goes on. The loop over rows is COCO's: its problems take one point a call."""
    for r in np.flatnonzero(used):
        out[r] = problem(rows[r])
        if problem.final_target_hit or problem.evaluations >= budget:
            return False
    return True


def run_bbob(
    algorithms: Sequence[str],
    dims: Sequence[int] = (2, 5, 10),
    instances: Sequence[int] = (1, 2, 3, 4, 5),
    functions: Sequence[int] = BBOB_FUNCTIONS,
    *,
    budget_multiplier: float = 1e4,
    out: str | Path = "bbob-out",
    pop_size: int = 50,
    seed: int = 0,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    device: torch.device | str | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the experiment; returns the settings and one record per run (JSON-ready).

    COCO's data lands in ``out/<algorithm>/i<instance>/``; ``cocopp out/<algorithm> ...``
    post-processes it. ``log`` receives one line per (algorithm, dimension, function).
    """
    names = check_settings(algorithms, dims, instances, functions, budget_multiplier, pop_size, out)
    cocoex = import_cocoex()
    folder = Path(out).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    suite = cocoex.Suite("bbob", f"instances: {','.join(map(str, instances))}",
                         f"dimensions: {','.join(map(str, dims))} "
                         f"function_indices: {','.join(map(str, functions))}")
    records: list[dict[str, Any]] = []
    seconds: dict[str, dict[int, float]] = {}
    for alg in names:
        observers = [cocoex.Observer("bbob", f"outer_folder: {folder} result_folder: {alg}/i{i:02d} "
                                     f"algorithm_name: {alg} algorithm_info: torchiso")
                     for i in instances]
        seconds[alg] = {}
        for d in dims:
            start = time.perf_counter()
            for fn in functions:
                problems = [suite.get_problem_by_function_dimension_instance(fn, d, i) for i in instances]
                for p, o in zip(problems, observers, strict=True):
                    p.observe_with(o)
                try:
                    recs = run_problem(alg, problems, int(budget_multiplier * d), pop_size,
                                       seed=seed + 100 * d + fn, params=(params or {}).get(alg),
                                       device=device)
                finally:
                    for p in problems:
                        p.free()
                for r in recs:
                    r["algorithm"] = alg
                records.extend(recs)
                if log is not None:
                    hits = sum(r["final_target_hit"] for r in recs)
                    log(f"{alg} d={d} f{fn}: {hits}/{len(recs)} to 1e-8, "
                        f"{sum(r['evaluations'] for r in recs)} evaluations")
            seconds[alg][d] = time.perf_counter() - start
        # cocoex 2.8's Observer.free() raises; dropping the last reference closes the observer
        del observers
    return {"settings": {"algorithms": names, "dims": list(dims), "instances": list(instances),
                         "functions": list(functions), "budget_multiplier": budget_multiplier,
                         "pop_size": pop_size, "seed": seed, "out": str(folder)},
            "seconds": seconds, "runs": records}


def format_summary(study: dict[str, Any]) -> str:
    """Per algorithm and dimension: runs that reached the final target ``1e-8``, and wall time."""
    st = study["settings"]
    lines = [f"bbob: functions {_ranges(st['functions'])}, instances {_ranges(st['instances'])}, "
             f"budget {st['budget_multiplier']:g} x D, population {st['pop_size']} "
             f"(CMA-ES: 4 + 3 ln D, IPOP), seed {st['seed']}",
             f"{'alg':<10} " + " ".join(f"{f'D={d} 1e-8':>12} {'s':>6}" for d in st["dims"])]
    for alg in st["algorithms"]:
        cells = []
        for d in st["dims"]:
            runs = [r for r in study["runs"] if r["algorithm"] == alg and r["dim"] == d]
            hits = sum(r["final_target_hit"] for r in runs)
            cells.append(f"{f'{hits}/{len(runs)}':>12} {study['seconds'][alg][d]:>6.1f}")
        lines.append(f"{alg:<10} " + " ".join(cells))
    lines.append(f"COCO data in {st['out']}/<algorithm> (post-process: python -m cocopp ...)")
    return "\n".join(lines)


def _ranges(items: Sequence[int]) -> str:
    items = sorted(items)
    if items == list(range(items[0], items[-1] + 1)) and len(items) > 2:
        return f"{items[0]}-{items[-1]}"
    return ",".join(map(str, items))


__all__ = ["BBOB_DIMS", "BBOB_FUNCTIONS", "FUNCTION_GROUPS", "check_settings", "format_summary",
           "parse_int_list", "run_bbob", "run_problem"]
