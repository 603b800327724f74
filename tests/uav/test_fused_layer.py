"""The fused kernels' threading layer: TBB where its wheel is installed (loaded from the wheel's
files, which sit off the loader's path), numba's workqueue without it, a user's
NUMBA_THREADING_LAYER over both; the same results on each layer. Each case runs in a fresh
interpreter, since numba fixes its layer at its first parallel launch."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parents[2]

# one launch of the terms kernel over 5,000 random case-3 paths; prints the layer and the terms
LAUNCH = """
import json, sys
from torchiso.uav.fused import layer
if sys.argv[1] == "hide-tbb":  # as on a machine with no TBB library: a name nothing carries
    layer._LIBRARY[sys.platform] = "libtbb-absent.so.12"
import torch, numba
from torchiso.uav import PlanningProblem, Scenario, fused
p = PlanningProblem(Scenario.paper_case(3))
lo, hi = p.bounds()
g = torch.Generator().manual_seed(1)
x = lo[:, None] + (hi - lo)[:, None] * torch.rand((1, p.n_uavs, 834, lo.shape[-1]), generator=g)
reps = x[:, :, 0]
f = p.fleet_fitness(x, reps, rep_terms=p.representative_terms(reps))
assert fused.routes["fused"] > 0
print(json.dumps({"layer": numba.threading_layer(), "sum": f.double().sum().item(),
                  "bits": f.numpy().tobytes().hex()[:64]}))
"""


def _launch(how: str, **env: str) -> dict:
    base = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    env = {**base, "PYTHONPATH": str(ROOT), "TORCHISO_FUSED": "1", **env}
    out = subprocess.run([sys.executable, "-c", LAUNCH, how], env=env, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _has_tbb_wheel() -> bool:
    import importlib.metadata as md

    try:
        md.distribution("tbb")
    except md.PackageNotFoundError:
        return False
    return True


def test_tbb_where_its_wheel_is_and_workqueue_without_it_with_the_same_bits():
    default = _launch("as-installed")
    without = _launch("hide-tbb")
    chosen = _launch("as-installed", NUMBA_THREADING_LAYER="workqueue")
    assert default["layer"] == ("tbb" if _has_tbb_wheel() else "workqueue")
    assert without["layer"] == "workqueue"
    assert chosen["layer"] == "workqueue"  # the user's choice stands
    assert default["bits"] == without["bits"] == chosen["bits"]
    assert default["sum"] > 0
