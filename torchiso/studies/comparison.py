"""The comparison study of paper §3.3 (Figs. 14-15): algorithms side by side on one scenario.

Each algorithm plans the scenario ``runs`` times (30), the runs being one batched tensor
``(runs, U, N, D)``; all algorithms share the seed. Per algorithm: the mean fleet cost after each
generation (Fig. 14), every run's final cost (Fig. 15), mean, std, best, worst, the share of
feasible plans, the rank by mean final cost, and a two-sided Mann-Whitney U test of its final
costs against ISO's. §3.3's settings: population 50 per UAV, 150 generations, PSO inertia
0.96 -> 0.2 (``w_max``), DE's defaults.

``save(state)`` receives the study's state after every finished algorithm, every ``save_every``
generations of the running one and when the study stops; given back as ``state=``, the study
continues bit for bit. A :class:`~torchiso.core.stop.StopFlag` or Ctrl-C stops the whole study,
marked ``interrupted``. The state's layout: docs/MODEL.md, "Studies", "Stopping and resuming".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import torch

from ..algorithms.registry import ALGORITHMS, get_algorithm
from ..core.compile import CompileStats
from ..core.optional import require
from ..core.stop import StopFlag
from ..monitors.progress import ProgressBar
from ..uav.feasibility import check_plan
from ..uav.planner import Planner, polish_plan
from ..uav.problem import PlanningProblem
from ..uav.scenario import Scenario
from .stats import mann_whitney_u

DEFAULT_ALGORITHMS = ("iso", "so", "pso", "de", "gwo", "igwo", "cgwo")
STUDY_PARAMS: dict[str, dict[str, Any]] = {"pso": {"w_max": 0.96, "w_min": 0.2}}


def expand_algorithms(names: Sequence[str]) -> list[str]:
    """The registered names of ``names``, with ``"all"`` standing for every registered algorithm (the
    paper's, the variants, the anchors); one-line error for an unknown name."""
    out: list[str] = []
    for a in names:
        for name in (ALGORITHMS if a == "all" else [get_algorithm(a).name]):
            if name not in out:
                out.append(name)
    return out


def run_comparison(
    scenario: Scenario,
    algorithms: Sequence[str] = DEFAULT_ALGORITHMS,
    *,
    runs: int = 30,
    iters: int = 150,
    pop_size: int = 50,
    seed: int = 0,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    progress: bool = False,
    compile: bool = False,
    recorder: Any = None,
    record_runs: bool = False,
    callback: Callable[[Planner], None] | None = None,
    stop: StopFlag | None = None,
    state: Mapping[str, Any] | None = None,
    save: Callable[[dict[str, Any]], None] | None = None,
    save_every: int | None = None,
    polish: int = 0,
) -> dict[str, Any]:
    """Run the study; returns a JSON-ready dict (see the module docstring). ``algorithms`` may hold
    ``"all"`` (:func:`expand_algorithms`). ``polish=K``: each algorithm's final plans are also
    polished by ``K`` gradient steps (:func:`~torchiso.uav.planner.polish_plan`), reported as a row
    of their own, ``"<alg>+polish"`` (its seconds include the search's).

    ``recorder`` (a :class:`~torchiso.monitors.rerun.RerunRecorder`) receives each algorithm's cost
    curve (the mean over runs; every run too with ``record_runs``) under ``/curves/compare``; the
    algorithms a resumed study had finished are logged from their records (the mean curve only).
    ``callback(planner)`` runs after every generation, last. ``stop``, ``state``, ``save``,
    ``save_every``: see the module docstring and docs/MODEL.md, "Stopping and resuming".
    """
    for name, value in (("runs", runs), ("iters", iters), ("pop_size", pop_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    names = expand_algorithms(algorithms)
    per_alg = {**STUDY_PARAMS, **(params or {})}
    bar = ProgressBar("compare", total=len(names) * iters) if progress else None
    problem = PlanningProblem(scenario, device=device, dtype=dtype)
    out: dict[str, Any] = {}
    done = dict(state["done"]) if state else {}
    running = state.get("running") if state else None
    interrupted = False
    try:
        for alg in names:
            if alg in done:
                out[alg] = done[alg]
                if recorder is not None:
                    recorder.log_curves(scenario.name or "compare",
                                        {alg: torch.tensor(done[alg]["curve"])})
                continue
            planner = Planner(problem, alg, pop_size, iters, runs=runs, seed=seed, compile=compile,
                              stop=stop, **per_alg.get(alg, {}))
            if running is not None and running["algorithm"] == alg:
                planner.load_state_dict(running["planner"])

            def snapshot(finished: dict[str, Any], planner: Planner = planner,
                         alg: str = alg) -> dict[str, Any]:
                return {"done": dict(finished),
                        "running": {"algorithm": alg, "planner": planner.state_dict()}}

            if bar is not None:
                bar.status = lambda p, alg=alg: f"{alg} mean={p.cost.total.mean().item():.4g}"
                planner.attach(bar)
            if save is not None and save_every:
                planner.register_generation_hook(
                    lambda p, snap=snapshot: save(snap(out)) if p.generation % save_every == 0 else None)
            if callback is not None:
                planner.register_generation_hook(callback)
            try:
                result = planner.run()
            except Exception:
                if save is not None and planner.generation > 0 and planner.consistent:
                    save(snapshot(out))
                raise
            out[alg] = _record(scenario, planner, result, runs)
            if polish and not result.interrupted:
                out[f"{alg}{POLISHED}"] = _polished_record(problem, out[alg], result, polish)
            if recorder is not None:
                recorder.log_curves(scenario.name or "compare",
                                    {alg: result.history.double().cpu().T}, runs=record_runs)
            if result.interrupted:
                interrupted = True
                if save is not None:
                    save(snapshot({a: r for a, r in out.items() if a != alg}))
                break
            if save is not None:
                save({"done": dict(out), "running": None})
    finally:
        if bar is not None:
            bar.close()
    means = {a: r["mean"] if not math.isnan(r["mean"]) else math.inf for a, r in out.items()}
    for a, r in out.items():
        r["rank"] = 1 + sum(m < means[a] for m in means.values())
        if "iso" in out and a != "iso":
            u, p = mann_whitney_u(r["finals"], out["iso"]["finals"])
            r["vs_iso"] = {"U": u, "p_value": p,
                           "iso_lower_median": out["iso"]["median"] < r["median"]}
    return {
        "scenario": scenario.name,
        "settings": {"runs": runs, "iters": iters, "pop_size": pop_size, "seed": seed,
                     "device": str(device or "cpu"), "dtype": str(dtype).replace("torch.", "")},
        "interrupted": interrupted,
        "algorithms": out,
    }


POLISHED = "+polish"


def _polished_record(problem: PlanningProblem, plain: dict[str, Any], result: Any,
                     steps: int) -> dict[str, Any]:
    """The record of an algorithm's final plans polished by ``steps`` gradient steps."""
    res = polish_plan(problem, result.best_x, steps)
    x = res.x.squeeze(-2).reshape(result.best_x.shape)
    paths = problem.decode(x)
    finals = problem.evaluate(paths).total.double().cpu()
    runs = finals.shape[0]
    feas = [check_plan(problem.scenario, paths[k])["feasible"] for k in range(runs)]
    return {**plain, "finals": finals.tolist(), "mean": finals.mean().item(),
            "std": finals.std().item() if runs > 1 else 0.0, "best": finals.min().item(),
            "worst": finals.max().item(), "median": finals.median().item(),
            "feasible_share": sum(feas) / runs, "seconds": plain["seconds"] + res.seconds,
            "polish": {"steps": steps, "seconds": res.seconds,
                       "improved_share": res.improved.double().mean().item(),
                       # the dense-check guard: runs polished only part way, or not at all
                       "truncated_share": res.truncated.double().mean().item(),
                       "refused_share": res.refused.double().mean().item()}}


def _record(scenario: Scenario, planner: Planner, result: Any, runs: int) -> dict[str, Any]:
    """The JSON-ready record of one algorithm's runs (see the module docstring)."""
    finals = result.cost.total.double().cpu()
    feas = [check_plan(scenario, result.paths[k])["feasible"] for k in range(runs)]
    return {
        "params": dict(planner.optimizer.params),
        "curve": result.history.double().mean(dim=-1).cpu().tolist(),
        "finals": finals.tolist(),
        "mean": finals.mean().item(),
        "std": finals.std().item() if runs > 1 else 0.0,
        "best": finals.min().item(),
        "worst": finals.max().item(),
        "median": finals.median().item(),
        "feasible_share": sum(feas) / runs,
        "seconds": result.seconds,
        "evaluations_per_uav": result.evaluations,
        "interrupted": result.interrupted,
        **_compile_record(planner.compile_stats),
    }


def _compile_record(stats: CompileStats | None) -> dict[str, Any]:
    """``{"compile": {seconds, graphs, cache}}`` for a compiled run (its seconds include them),
    else nothing (the records of eager runs keep their keys)."""
    if stats is None:
        return {}
    return {"compile": {"seconds": stats.seconds, "graphs": stats.graphs, "cache": stats.cache}}


def check_state(scenario: Scenario, state: Mapping[str, Any], algorithms: Sequence[str], *,
                runs: int, iters: int, pop_size: int, seed: int,
                device: torch.device | str | None = None, dtype: torch.dtype = torch.float32,
                params: Mapping[str, Mapping[str, Any]] | None = None) -> None:
    """A one-line ``ValueError`` unless ``state`` (what ``save`` received) can resume this study:
    its finished algorithms are among ``algorithms`` and its running one loads into the planner
    the study would build for it (the state of that planner is checked, then dropped)."""
    names = [get_algorithm(a).name for a in algorithms]
    done, running = state.get("done"), state.get("running")
    if not isinstance(done, Mapping) or not (running is None or isinstance(running, Mapping)):
        raise ValueError("the study state lacks its finished records or running algorithm")
    extra = sorted(set(done) - set(names) - {f"{n}{POLISHED}" for n in names})
    if extra:
        raise ValueError(f"the study state holds algorithm {extra[0]!r}, not among {names}")
    if running is not None:
        alg = running.get("algorithm")
        if alg not in names or alg in done:
            raise ValueError(f"the study state runs algorithm {alg!r}, not an unfinished one of {names}")
        per_alg = {**STUDY_PARAMS, **(params or {})}
        planner = Planner(PlanningProblem(scenario, device=device, dtype=dtype), alg, pop_size, iters,
                          runs=runs, seed=seed, **per_alg.get(alg, {}))
        try:
            planner.load_state_dict(running["planner"])
        except (KeyError, TypeError, RuntimeError, IndexError) as exc:
            raise ValueError(f"the study state of {alg} does not fit ({type(exc).__name__}: "
                             f"{exc})".splitlines()[0]) from None


def format_comparison(study: dict[str, Any]) -> str:
    """The comparison table: one row per algorithm, best mean first."""
    algs = sorted(study["algorithms"].items(), key=lambda kv: kv[1]["rank"])
    w = max([5, *(len(a) for a, _ in algs)])
    s = study["settings"]
    lines = [f"{study['scenario']}: {s['runs']} runs x {s['iters']} generations, population "
             f"{s['pop_size']} per UAV, seed {s['seed']}",
             f"{'rank':>4}  {'alg':<{w}} {'mean':>9} {'std':>9} {'best':>9} {'worst':>9} "
             f"{'feasible':>8} {'p vs ISO':>9} {'seconds':>8}"]
    for a, r in algs:
        p = r.get("vs_iso", {}).get("p_value")
        lines.append(
            f"{r['rank']:>4}  {a.upper():<{w}} {r['mean']:>9.4f} {r['std']:>9.4f} {r['best']:>9.4f} "
            f"{r['worst']:>9.4f} {100 * r['feasible_share']:>7.0f}% "
            f"{'—' if p is None else f'{p:.2g}':>9} {r['seconds']:>8.1f}")
    return "\n".join(lines)


def plot_comparison(study: dict[str, Any], path: str) -> None:
    """Figs. 14-15 side by side in one PNG (needs matplotlib: ``pip install torchiso[plots]``)."""
    require("matplotlib", "--plot", "plots").use("Agg")
    plt = require("matplotlib.pyplot", "--plot", "plots")
    algs = list(study["algorithms"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for a in algs:
        curve = study["algorithms"][a]["curve"]
        ax1.plot(range(1, len(curve) + 1), curve, label=a.upper(), lw=2 if a == "iso" else 1.2)
    ax1.set_xlabel("generation")
    ax1.set_ylabel("mean fleet cost (eq. 4)")
    ax1.set_title(f"Average cost convergence ({study['settings']['runs']} runs)")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.boxplot([study["algorithms"][a]["finals"] for a in algs], tick_labels=[a.upper() for a in algs])
    ax2.set_ylabel("final fleet cost")
    ax2.set_title("Distribution of the final cost")
    ax2.grid(alpha=0.3, axis="y")
    fig.suptitle(study["scenario"])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
