"""The committed study data are reproduced bit for bit on the CPU by the code as it is now.

``experiments/table3/table3.json`` (Table 3 protocol) and ``experiments/comparison/compare.json``
(the §3.3 comparison) hold every run's final value. The suite reruns a representative subset (every
Table 3 algorithm on one function, origin-centred and shifted; ISO and GWO on case 3);
``TORCHISO_REPRODUCE=all`` reruns every record (about a minute on 2 cores).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from torchiso.studies.comparison import run_comparison
from torchiso.studies.table3 import run_study
from torchiso.uav import Scenario

ROOT = Path(__file__).resolve().parents[2]
TABLE3 = ROOT / "experiments" / "table3" / "table3.json"
COMPARE = ROOT / "experiments" / "comparison" / "compare.json"
ALL = os.environ.get("TORCHISO_REPRODUCE") == "all"


def _table3_cases():
    if not TABLE3.exists():
        return []
    data = json.loads(TABLE3.read_text())
    cases = []
    for variant, records in data.items():
        for r in records:
            if ALL or (r["function"] == "f3" and variant == "origin") or (
                    r["function"] == "f2" and variant == "shifted" and r["algorithm"] == "iso"):
                cases.append(pytest.param(variant, r, id=f"{variant}-{r['function']}-{r['algorithm']}"))
    return cases


@pytest.mark.parametrize(("variant", "record"), _table3_cases())
def test_table3_finals_bit_for_bit(variant, record):
    runs = len(record["finals"])
    out = run_study([record["algorithm"]], [record["function"]], runs=runs, pop_size=30,
                    iters=500, dim=30, shifted_optimum=variant == "shifted", seed=0,
                    dtype=torch.float32)
    assert out[0]["finals"] == record["finals"]


def _compare_cases():
    if not COMPARE.exists():
        return []
    study = json.loads(COMPARE.read_text())
    names = list(study["algorithms"]) if ALL else ["iso", "gwo"]
    return [pytest.param(study, a, id=a) for a in names]


@pytest.mark.parametrize(("study", "alg"), _compare_cases())
def test_comparison_finals_bit_for_bit(study, alg):
    s = study["settings"]
    assert s["device"] == "cpu" and s["dtype"] == "float32"
    out = run_comparison(Scenario.paper_case(study["case"]), [alg], runs=s["runs"], iters=s["iters"],
                         pop_size=s["pop_size"], seed=s["seed"])
    assert out["algorithms"][alg]["finals"] == study["algorithms"][alg]["finals"]
