"""ISO-TI ablation by ablation: from the paper's ISO to iso-ti one change at a time, on BBOB (D=10,
a few functions, COCO's data read back with cocopp) and on the shifted Table 3 functions.

    python experiments/bbob/ablation.py            # writes data/ablation.json and prints the table
    python experiments/bbob/ablation.py run "3 with a = 4"   # (re)runs some steps into it
    python experiments/bbob/ablation.py table

Every step is ``iso-ti`` with some of its changes undone; step 0 (all undone) is the paper's ISO
draw for draw (tests/algorithms/test_iso_ti.py checks that).
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from torchiso.studies.bbob import run_bbob
from torchiso.studies.table3 import run_study

HERE = Path(__file__).resolve().parent
PAPER = {"levy_length": "origin", "levy_scale": 0.01, "lead": "paper", "greedy": False}
STEPS = {
    "0 paper ISO": PAPER,
    "1 Lévy x spread": {**PAPER, "levy_length": "spread", "levy_scale": 0.1},
    "1' Lévy x (X - P)": {**PAPER, "levy_length": "bellwether", "levy_scale": 0.1},
    "2 = 1 + relative lead": {**PAPER, "levy_length": "spread", "levy_scale": 0.1, "lead": "relative"},
    "3 = 2 + greedy (iso-ti)": {},
    "3 without relative lead": {"lead": "paper"},
    "3 with levy_scale 0.01": {"levy_scale": 0.01},
    "3 with levy_scale 0.5": {"levy_scale": 0.5},
    "3 with a = 3": {"a": 3.0},
    "3 with a = 4": {"a": 4.0},
}
FUNCTIONS = (1, 2, 3, 8, 10, 15, 21)
TABLE3 = ("f1", "f2", "f3", "f4")


def bbob_step(params: dict, work: Path, budget_multiplier: float) -> dict:
    from cocopp.pproc import DataSetList

    out = work / f"s{len(list(work.iterdir()))}"
    run_bbob(["iso-ti"], [10], [1, 2, 3, 4, 5], FUNCTIONS, budget_multiplier=budget_multiplier,
             out=out, params={"iso-ti": params})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = DataSetList(str(out / "iso-ti"))
    res = {}
    for ds in sorted(data, key=lambda d: d.funcId):
        hit = [[not math.isnan(e) for e in ds.detEvals([t])[0]] for t in (1e-2, 1e-8)]
        res[f"f{ds.funcId}"] = {"hits_1e-2": sum(hit[0]), "hits_1e-8": sum(hit[1]),
                                "median_log10_df": float(np.median(np.log10(np.maximum(ds.finalfunvals,
                                                                                       1e-300))))}
    return res


def main(names: list[str]) -> None:
    budget = 1e4
    work = Path(tempfile.mkdtemp(prefix="isoti-"))
    out = {"settings": {"bbob": {"dim": 10, "instances": "1-5", "functions": FUNCTIONS,
                                 "budget_multiplier": budget, "pop_size": 50},
                        "table3": {"functions": TABLE3, "runs": 10, "dim": 30, "pop_size": 30,
                                   "iters": 500, "shifted_optimum": True}},
           "steps": {}}
    path = HERE / "data" / "ablation.json"
    if names and path.exists():
        out["steps"] = json.loads(path.read_text())["steps"]
    try:
        for name in names or list(STEPS):
            params = STEPS[name]
            t0 = time.perf_counter()
            bbob = bbob_step(params, work, budget)
            recs = run_study(["iso-ti"], TABLE3, runs=10, shifted_optimum=True, params={"iso-ti": params})
            out["steps"][name] = {"params": params, "bbob": bbob,
                                  "table3_shifted_mean": {r["function"]: r["mean"] for r in recs},
                                  "seconds": time.perf_counter() - t0}
            print(name, json.dumps(out["steps"][name]), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    out["steps"] = {k: out["steps"][k] for k in STEPS if k in out["steps"]}
    path.write_text(json.dumps(out, indent=1))
    print_table(out)


def print_table(out: dict) -> None:
    fns = [f"f{f}" for f in FUNCTIONS]
    print("| step | " + " | ".join(f"{f} 1e-8 / 1e-2 (med log10 Δf)" for f in fns)
          + " | " + " | ".join(f"T3 {f} shifted" for f in TABLE3) + " |")
    print("|---" * (1 + len(fns) + len(TABLE3)) + "|")
    for name, s in out["steps"].items():
        b = s["bbob"]
        cells = [f"{b[f]['hits_1e-8']}/{b[f]['hits_1e-2']} ({b[f]['median_log10_df']:.1f})" for f in fns]
        t3 = [f"{s['table3_shifted_mean'][f]:.2g}" for f in TABLE3]
        print(f"| {name} | " + " | ".join(cells) + " | " + " | ".join(t3) + " |")


if __name__ == "__main__":
    if sys.argv[1:2] == ["table"]:
        print_table(json.loads((HERE / "data" / "ablation.json").read_text()))
    else:
        main(sys.argv[2:] if sys.argv[1:2] == ["run"] else [])
