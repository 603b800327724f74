"""The committed study data are reproduced by the code as it is now: bit for bit on the CPU kind
that made them, in distribution elsewhere.

``experiments/table3/table3.json`` (Table 3 protocol) and ``experiments/comparison/compare.json``
(the §3.3 comparison) hold every run's final value and, under ``"machine"``, the fingerprint of the
process that computed them (:mod:`torchiso.core.machine`). Float32 bits follow the CPU's vector
kernels, so:

- where this process runs the same kernels (architecture, CPU model, torch's CPU capability, torch
  and NumPy releases, threads), every rerun record must equal the committed finals bit for bit;
- elsewhere, the rerun finals must be indistinguishable from the committed ones (two-sided
  Mann-Whitney p >= ``MIN_P``), and the same code run twice side by side must agree bit for bit.

The suite reruns a representative subset (every Table 3 algorithm on one function, origin-centred,
ISO on a shifted one; ISO and GWO on case 3); ``TORCHISO_REPRODUCE=all`` reruns every record.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from torchiso.core.machine import KERNEL_KEYS, describe, same_kernels
from torchiso.studies.comparison import run_comparison
from torchiso.studies.stats import mann_whitney_u
from torchiso.studies.table3 import run_study
from torchiso.uav import Scenario

ROOT = Path(__file__).resolve().parents[2]
TABLE3 = ROOT / "experiments" / "table3" / "table3.json"
COMPARE = ROOT / "experiments" / "comparison" / "compare.json"
ALL = os.environ.get("TORCHISO_REPRODUCE") == "all"
# Runs of 30 against 30: a true difference of distribution of half a standard deviation gives
# p ~ 0.05; p < 1e-4 needs about a full standard deviation. On torch's scalar kernels the default
# subset gave p = 0.45 and 0.55 (Table 3 ISO), 0.29 and 0.70 (ISO, GWO on case 3), the other
# records the same bits (docs/MODEL.md, "Reproducibility across CPUs").
MIN_P = 1e-4


def _load(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def check_finals(got: list[float], committed: list[float], machine: dict | None, rerun) -> None:
    """Bit for bit where the kernels match; elsewhere the same distribution, and the code agrees
    with itself (``rerun()`` gives the finals again)."""
    if same_kernels(machine):
        assert got == committed
        return
    assert len(got) == len(committed)
    assert all(v == v and abs(v) != float("inf") for v in got), got
    _, p = mann_whitney_u(got, committed)
    assert p >= MIN_P, (f"rerun finals differ in distribution from the committed ones (p = {p:.2g}) "
                        f"on {describe()}; committed on {describe(machine) if machine else 'unknown'}")
    assert rerun() == got


def _table3_cases():
    data = _load(TABLE3)
    cases = []
    for variant in ("origin", "shifted"):
        for r in data.get(variant, []):
            if ALL or (r["function"] == "f3" and variant == "origin") or (
                    r["function"] == "f2" and variant == "shifted" and r["algorithm"] == "iso"):
                cases.append(pytest.param(variant, r, id=f"{variant}-{r['function']}-{r['algorithm']}"))
    return cases


def test_committed_data_name_their_machine():
    for path in (TABLE3, COMPARE):
        machine = _load(path).get("machine")
        assert machine, f"{path.name} has no machine fingerprint"
        assert set(KERNEL_KEYS) <= set(machine)


@pytest.mark.parametrize(("variant", "record"), _table3_cases())
def test_table3_finals_reproduce(variant, record):
    def rerun() -> list[float]:
        out = run_study([record["algorithm"]], [record["function"]], runs=len(record["finals"]),
                        pop_size=30, iters=500, dim=30, shifted_optimum=variant == "shifted", seed=0,
                        dtype=torch.float32)
        return out[0]["finals"]

    check_finals(rerun(), record["finals"], _load(TABLE3).get("machine"), rerun)


def _compare_cases():
    study = _load(COMPARE)
    if not study:
        return []
    names = list(study["algorithms"]) if ALL else ["iso", "gwo"]
    return [pytest.param(study, a, id=a) for a in names]


@pytest.mark.parametrize(("study", "alg"), _compare_cases())
def test_comparison_finals_reproduce(study, alg):
    s = study["settings"]
    assert s["device"] == "cpu" and s["dtype"] == "float32"

    def rerun() -> list[float]:
        out = run_comparison(Scenario.paper_case(study["case"]), [alg], runs=s["runs"],
                             iters=s["iters"], pop_size=s["pop_size"], seed=s["seed"])
        return out["algorithms"][alg]["finals"]

    check_finals(rerun(), study["algorithms"][alg]["finals"], study.get("machine"), rerun)


def test_check_finals_can_fail():
    """The check elsewhere is not a pass-through: a shifted sample or a non-deterministic rerun
    fails it, and on the committed machine one changed bit does."""
    committed = [0.42 + 0.001 * i for i in range(30)]
    other = dict.fromkeys(KERNEL_KEYS, "none")
    check_finals(list(committed), committed, other, lambda: list(committed))
    with pytest.raises(AssertionError, match="distribution"):
        check_finals([v + 0.02 for v in committed], committed, other, lambda: committed)
    with pytest.raises(AssertionError):
        check_finals(list(committed), committed, other, lambda: committed[::-1])
    from torchiso.core.machine import fingerprint
    changed = list(committed)
    changed[3] = float(torch.nextafter(torch.tensor(changed[3], dtype=torch.float64),
                                       torch.tensor(1.0, dtype=torch.float64)))
    with pytest.raises(AssertionError):
        check_finals(changed, committed, fingerprint(), lambda: changed)
