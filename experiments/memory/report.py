"""The table of experiments/memory/README.md from results.jsonl (see run.py): one row per
algorithm, what and size; the last measurement of each kind wins."""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).parent


def main() -> None:
    rows: dict[tuple, dict] = {}
    for line in (HERE / "results.jsonl").read_text().splitlines():
        r = json.loads(line)
        rows[(r["what"], r["algorithm"], r["n_per_uav"], r["code"])] = r
    print("| what | algorithm | N per UAV | code | resident B/individual | peak B/individual | peak MiB "
          "| load |")
    print("|---|---|---:|---|---:|---:|---:|---:|")
    for (what, alg, n, code), r in sorted(rows.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2],
                                                                         kv[0][3] != "after")):
        print(f"| {what} | {alg} | {n:,} | {code} | {r['resident_bytes_per_individual']:.0f} | "
              f"{r['peak_bytes_per_individual']:.0f} | {r['peak_mib']:.0f} | {r['load']:.1f} |")


if __name__ == "__main__":
    main()
