"""Tables and PNGs of the population study from its results.json (see run.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

BUDGETS = {"a": "equal generations (150)", "b": "equal evaluations per UAV (50 x 150)",
           "c": "equal wall time (that of N=500 x 30 generations)"}
BEGIN, END = "<!-- tables: begin -->", "<!-- tables: end -->"


def cells_of(data: dict[str, Any], budget: str) -> list[dict[str, Any]]:
    """The cells of one budget."""
    out = [c for c in data["cells"] if c["budget"] == budget]
    return sorted(out, key=lambda c: (c["alg"], c["n"]))


def table(cells: list[dict[str, Any]]) -> str:
    lines = ["| alg | N | generations | runs | fleet cost mean ± std | best | feasible | seconds |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for c in cells:
        lines.append(f"| {c['alg'].upper()} | {c['n']} | {c['iters']} | {c['runs']} | "
                     f"{c['mean']:.4f} ± {c['std']:.4f} | {c['best']:.4f} | "
                     f"{100 * c['feasible_share']:.0f}% | {c['seconds']:.1f} |")
    return "\n".join(lines)


def plot(data: dict[str, Any], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for budget, title in BUDGETS.items():
        cells = cells_of(data, budget)
        if not cells:
            continue
        algs = sorted({c["alg"] for c in cells})
        # one colour per algorithm in every panel, also where a size lacks some algorithm
        colour = {a: f"C{k}" for k, a in enumerate(sorted({c["alg"] for c in data["cells"]}))}
        sizes = sorted({c["n"] for c in cells})
        fig, axes = plt.subplots(1, len(sizes) + 1, figsize=(4.2 * (len(sizes) + 1), 3.8))
        for ax, n in zip(axes[:-1], sizes, strict=True):
            for c in (c for c in cells if c["n"] == n):
                # SO and IGWO evaluate more than N per generation: the rate from the counter
                per_gen = (c["evaluations_per_uav"] - n) / max(c["iters"] - 1, 1)
                evals = [n + k * per_gen for k in range(len(c["curve"]))]
                ax.plot(evals, c["curve"], label=c["alg"].upper(), color=colour[c["alg"]],
                        marker="." if len(evals) < 5 else None)
            ax.set_xscale("log")
            ax.set_title(f"N = {n} per UAV")
            ax.set_xlabel("evaluations per UAV")
            ax.set_ylabel("mean fleet cost")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        ax = axes[-1]
        for alg in algs:
            row = [c for c in cells if c["alg"] == alg]
            ax.errorbar([c["n"] for c in row], [c["mean"] for c in row], [c["std"] for c in row],
                        label=alg.upper(), color=colour[alg], capsize=3, marker="o", ms=3)
        ax.set_xscale("log")
        ax.set_xlabel("population per UAV N")
        ax.set_ylabel("final fleet cost (mean ± std)")
        ax.set_title("final cost against N")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.suptitle(f"case 3, {title}")
        fig.tight_layout()
        name = f"population_{budget}.png"
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        written.append(name)
    return written


def report(results: Path, out: Path) -> None:
    data = json.loads(results.read_text())
    parts = [BEGIN]
    for budget, title in BUDGETS.items():
        cells = cells_of(data, budget)
        if cells:
            parts += [f"### ({budget}) {title}", "", table(cells), "", f"![](population_{budget}.png)", ""]
    loads = [c["load"] for c in data["cells"]]
    if loads:
        parts.append(f"1-minute load average seen at the end of each cell: {min(loads):.2f} to "
                     f"{max(loads):.2f} (2 cores, shared).")
    parts.append(END)
    plot(data, out)
    readme = out / "README.md"
    text = readme.read_text() if readme.exists() else f"# Population study\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    readme.write_text(head + "\n".join(parts) + tail)
