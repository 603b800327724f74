"""ISO-TI's changes undone one at a time on UAV case 3 (paper budget: 150 generations, pop 50),
to see which of them costs it on the planner.

    python experiments/comparison_anchors/iso_ti_case3.py [runs]   # writes data/iso_ti_case3.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from torchiso.studies.comparison import run_comparison
from torchiso.uav import Scenario

HERE = Path(__file__).resolve().parent
VARIANTS = {
    "iso-ti": {},
    "greedy off": {"greedy": False},
    "paper lead": {"lead": "paper"},
    "paper Lévy (X, 0.01)": {"levy_length": "origin", "levy_scale": 0.01},
    "levy_scale 0.01": {"levy_scale": 0.01},
    "levy_scale 0.5": {"levy_scale": 0.5},
    "levy_scale 1.0": {"levy_scale": 1.0},
    "all undone (= iso)": {"greedy": False, "lead": "paper", "levy_length": "origin", "levy_scale": 0.01},
}


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    sc = Scenario.paper_case(3)
    out = {}
    for name, params in VARIANTS.items():
        r = run_comparison(sc, ["iso-ti"], runs=runs, iters=150, pop_size=50,
                           params={"iso-ti": params})["algorithms"]["iso-ti"]
        out[name] = {"params": params, "mean": r["mean"], "std": r["std"], "best": r["best"],
                     "feasible_share": r["feasible_share"], "finals": r["finals"]}
        print(f"| {name} | {r['mean']:.4f} | {r['std']:.4f} | {r['best']:.4f} | "
              f"{100 * r['feasible_share']:.0f}% |", flush=True)
    (HERE / "data" / "iso_ti_case3.json").write_text(json.dumps({"runs": runs, "variants": out}, indent=1))


if __name__ == "__main__":
    main()
