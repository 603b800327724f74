"""The BBOB study: every paper algorithm, iso-ti and CMA-ES (IPOP) on COCO's bbob suite.

    python experiments/bbob/run.py run --algorithms iso,so,... --dims 2,5,10   # COCO data + records
    python experiments/bbob/run.py pycma --dims 2,5,10 --functions 1,8,10,15,21  # the pycma anchor
    python experiments/bbob/run.py report                                     # tables, ECDF, cocopp

``run`` writes COCO's folders to ``data/coco/<algorithm>/`` (not committed: about 30 kB a run;
rerun to regenerate) and the per-run records to ``data/records_<algorithm>.json``. ``report`` reads
COCO's data back with cocopp (``cocopp.pproc.DataSetList``: the targets reached and when), writes
``data/summary.json`` and ``ecdf.png``, and runs cocopp itself on the whole folder
(``data/cocopp/``, not committed) as the check that the output is what cocopp post-processes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from torchiso.studies.bbob import FUNCTION_GROUPS, parse_int_list, run_bbob

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
COCO = DATA / "coco"
ALGORITHMS = ("iso", "so", "gwo", "pso", "de", "igwo", "cgwo", "iso-ti", "cmaes")
#: the ECDF's targets: 51 log-spaced precisions from 1e2 to 1e-8, COCO's default for runtime ECDFs
TARGETS = 10.0 ** np.linspace(2, -8, 51)


def cmd_run(args: argparse.Namespace) -> None:
    for alg in args.algorithms:
        t0 = time.perf_counter()
        study = run_bbob([alg], args.dims, args.instances, args.functions,
                         budget_multiplier=args.budget_multiplier, out=COCO, seed=0,
                         log=lambda s, t0=t0: print(f"{time.perf_counter() - t0:7.1f}s {s}", flush=True))
        (DATA / f"records_{alg}.json").write_text(json.dumps(study, indent=1))


def cmd_pycma(args: argparse.Namespace) -> None:
    """pycma's IPOP-CMA-ES on the same problems and budget, unobserved (COCO's final target and
    budget decide when it stops); the records are what the report sets beside ours."""
    import cma
    import cocoex

    suite = cocoex.Suite("bbob", f"instances: {','.join(map(str, args.instances))}",
                         f"dimensions: {','.join(map(str, args.dims))} "
                         f"function_indices: {','.join(map(str, args.functions))}")
    records = []
    t0 = time.perf_counter()
    for p in suite:
        budget = int(args.budget_multiplier * p.dimension)
        x0 = np.random.default_rng(p.id_instance).uniform(-4, 4, p.dimension)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cma.fmin(p, x0, 2.0, restarts=9, incpopsize=2, bipop=False,
                     options={"bounds": [-5, 5], "maxfevals": budget, "verbose": -9,
                              "ftarget": -math.inf, "termination_callback": lambda es, p=p, b=budget: (
                                  p.final_target_hit or p.evaluations >= b)},
                     eval_initial_x=False)
        records.append({"function": p.id_function, "dim": p.dimension, "instance": p.id_instance,
                        "evaluations": int(p.evaluations), "final_target_hit": bool(p.final_target_hit)})
        print(f"{time.perf_counter() - t0:7.1f}s {p.id}: {records[-1]}", flush=True)
    (DATA / "records_pycma.json").write_text(json.dumps(records, indent=1))


def load_runs(alg: str):
    """cocopp's view of an algorithm's folder: {(dim, function): DataSet}."""
    from cocopp.pproc import DataSetList

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {(ds.dim, ds.funcId): ds for ds in DataSetList(str(COCO / alg))}


def success(ds, target: float) -> list[bool]:
    """Per run: whether it reached ``f - f_opt <= target`` (cocopp's detEvals: nan = never)."""
    return [not math.isnan(e) for e in ds.detEvals([target])[0]]


def cmd_report(args: argparse.Namespace) -> None:
    algs = [a for a in ALGORITHMS if (COCO / a).exists()]
    data = {a: load_runs(a) for a in algs}
    dims = sorted({d for a in algs for d, _ in data[a]})
    summary: dict = {"dims": dims, "algorithms": algs, "success": {}, "ranks": {}, "seconds": {}}
    for a in algs:
        rec = json.loads((DATA / f"records_{a}.json").read_text())
        summary["seconds"][a] = rec["seconds"][a]
        summary["success"][a] = {}
        for d in dims:
            row = {}
            for group, fns in {**FUNCTION_GROUPS, "all": tuple(range(1, 25))}.items():
                for t in (1e-2, 1e-8):
                    hits = [s for f in fns if (d, f) in data[a] for s in success(data[a][(d, f)], t)]
                    row[f"{group} {t:g}"] = (sum(hits), len(hits))
            summary["success"][a][d] = row
    # mean rank per dimension: on each (function, instance) the algorithms are ranked by (first
    # evaluation reaching 1e-8, else final precision), ties averaged
    for d in dims:
        ranks = {a: [] for a in algs}
        for f in range(1, 25):
            if not all((d, f) in data[a] for a in algs):
                continue
            keys = {}
            for a in algs:
                ds = data[a][(d, f)]
                evals = ds.detEvals([1e-8])[0]
                order = np.argsort(ds.instancenumbers)
                keys[a] = [(0, evals[i]) if not math.isnan(evals[i]) else (1, ds.finalfunvals[i])
                           for i in order]
            for k in range(len(keys[algs[0]])):
                vals = sorted((keys[a][k], a) for a in algs)
                for a in algs:
                    ahead = sum(v < keys[a][k] for v, _ in vals)
                    tied = sum(v == keys[a][k] for v, _ in vals)
                    ranks[a].append(1 + ahead + (tied - 1) / 2)
        summary["ranks"][d] = {a: float(np.mean(r)) for a, r in ranks.items() if r}
    pycma = DATA / "records_pycma.json"
    if pycma.exists():
        summary["pycma"] = _anchor(json.loads(pycma.read_text()),
                                   json.loads((DATA / "records_cmaes.json").read_text())["runs"])
    (DATA / "summary.json").write_text(json.dumps(summary, indent=1))
    _print_tables(summary)
    _plot_ecdf(data, algs, dims)
    if not args.no_cocopp:
        import cocopp

        cocopp.genericsettings.figure_file_formats = ["png"]
        t0 = time.perf_counter()
        cocopp.main(f"-o {DATA / 'cocopp'} " + " ".join(str(COCO / a) for a in algs))
        print(f"cocopp post-processed {len(algs)} algorithms in {time.perf_counter() - t0:.0f} s")


def _anchor(pycma: list[dict], ours: list[dict]) -> dict:
    """pycma and our CMA-ES on the same (function, dim, instance): hits and median evaluations."""
    key = lambda r: (r["dim"], r["function"])  # noqa: E731
    out = {}
    for k in sorted({key(r) for r in pycma}):
        a = [r for r in pycma if key(r) == k]
        b = [r for r in ours if key(r) == k]
        out[f"f{k[1]} D={k[0]}"] = {
            name: {"hits": sum(r["final_target_hit"] for r in rs), "runs": len(rs),
                   "median_evals": float(np.median([r["evaluations"] for r in rs]))}
            for name, rs in (("pycma", a), ("torchiso", b))}
    return out


def _print_tables(summary: dict) -> None:
    for t in ("1e-08", "0.01"):
        print(f"\nsuccess at {t} (runs reaching f - f_opt <= {t}, %)")
        groups = [*FUNCTION_GROUPS, "all"]
        for d in summary["dims"]:
            print(f"| D={d} | " + " | ".join(groups) + " | mean rank |")
            print("|---" * (len(groups) + 2) + "|")
            for a in summary["algorithms"]:
                row = summary["success"][a][d]
                cells = [f"{100 * h / n:.0f}" if n else "—" for h, n in (row[f"{g} {t}"] for g in groups)]
                print(f"| {a} | " + " | ".join(cells) + f" | {summary['ranks'][d].get(a, math.nan):.2f} |")


def _plot_ecdf(data: dict, algs: list[str], dims: list[int]) -> None:
    """Runtime ECDF (COCO's: share of (function, instance, target) pairs reached by evals / D)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(dims), figsize=(5 * len(dims), 4), squeeze=False)
    for ax, d in zip(axes[0], dims, strict=True):
        for a in algs:
            times = []
            for f in range(1, 25):
                if (d, f) in data[a]:
                    times.extend(data[a][(d, f)].detEvals(list(TARGETS)))
            t = np.concatenate(times) / d
            t = np.sort(np.where(np.isnan(t), np.inf, t))
            ax.step(t, np.arange(1, len(t) + 1) / len(t), where="post", label=a,
                    lw=2 if a in ("cmaes", "iso-ti") else 1.2)
        ax.set_xscale("log")
        ax.set_xlim(1, 2e4)
        ax.set_ylim(0, 1)
        ax.set_xlabel("evaluations / D")
        ax.set_title(f"bbob f1-24, D={d}, 51 targets 1e2..1e-8")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of (function, instance, target) reached")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "ecdf.png", dpi=100)
    plt.close(fig)


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("run", "pycma"):
        s = sub.add_parser(name)
        s.add_argument("--algorithms", type=lambda v: v.split(","), default=list(ALGORITHMS))
        s.add_argument("--dims", type=lambda v: parse_int_list("dims", v), default=[2, 5, 10])
        s.add_argument("--instances", type=lambda v: parse_int_list("instances", v), default=[1, 2, 3, 4, 5])
        s.add_argument("--functions", type=lambda v: parse_int_list("functions", v),
                       default=list(range(1, 25)))
        s.add_argument("--budget-multiplier", type=float, default=1e4)
    r = sub.add_parser("report")
    r.add_argument("--no-cocopp", action="store_true")
    args = p.parse_args(argv)
    DATA.mkdir(parents=True, exist_ok=True)
    {"run": cmd_run, "pycma": cmd_pycma, "report": cmd_report}[args.cmd](args)


if __name__ == "__main__":
    main(sys.argv[1:])
