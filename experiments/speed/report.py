"""Render experiments/speed/README.md from a JSON file of experiments/speed/run.py.

    python experiments/speed/report.py [experiments/speed/speed_cpu.json] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HERE = Path(__file__).parent

TARGETS_CPU = [
    ("case 3 default plan (s)", "protocols", "case3_default_plan_s", 1.0, "<="),
    ("Table 3 protocol (s)", "protocols", "table3_protocol_s", 10.0, "<="),
    ("comparison protocol (s)", "protocols", "comparison_protocol_s", 60.0, "<="),
]


def chunk_paths(d: dict) -> str:
    sizes = {r["chunk_paths"] for r in d["fitness"]["rows"] if "chunk_paths" in r}
    return ", ".join(f"{c:,}" for c in sorted(sizes)) or "(none)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json", nargs="?", default=str(HERE / "speed_cpu.json"), help="run.py output")
    ap.add_argument("--out", default=str(HERE / "README.md"), help="report to write (Markdown)")
    args = ap.parse_args()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    src = Path(args.json)
    d = json.loads(src.read_text())
    m = d["meta"]
    out = [f"# Speed and memory ({m['device']})", "",
           f"    {m['command']}", "",
           f"One full run, {m['started']}, torch {m['torch']}, {m['threads']} threads on "
           f"{m['cpus']} cores, {m['seconds']:.0f} s; load average before "
           f"{m['loadavg_before'][0]:.2f}, after {m['loadavg_after'][0]:.2f} (the machine was "
           f"otherwise idle). Medians of repeated runs. Raw numbers: `{src.name}`. Rendered by "
           "`python experiments/speed/report.py`.", "",
           "**No GPU was available to this measurement.** On a CUDA machine run, from the "
           "repository root, `OUT=/some/dir bash experiments/speed/gpu_check.sh`: the test suite on "
           "CUDA (`TORCHISO_DEVICE=cuda python -m pytest tests -q`) and "
           "`experiments/speed/run.py --device cuda --quick --out $OUT/speed_cuda.json`, within 5 "
           "minutes.",
           "", "## Targets", "", "| what | measured | target | met? |", "|---|---:|---:|---|"]
    rows = [(t["what"], f"{t['measured']:.4g}", f"{t['target']:.4g}", t["met"])
            for t in d["targets"]]
    for what, sec, key, target, _ in TARGETS_CPU:
        v = d[sec][key]
        rows.append((what, f"{v:.3g}", f"{target:.3g}", v <= target))
    iso = {r["n"]: r["median_s"] for r in d["iso_generation"]}
    if 10_000 in iso:
        rows.append(("one ISO generation, 10^4 x 30 (ms)", f"{1e3 * iso[10_000]:.3g}", "5",
                     iso[10_000] <= 0.005))
    for what, measured, target, met in rows:
        out.append(f"| {what} | {measured} | {target} | {'yes' if met else 'no'} |")
    out.append("| path evals/s on an H100 | not measured | 1e+08 | no GPU here |")
    out += ["", "## UAV path evaluations (`fleet_fitness`, case 3, U = 6, D = 20, 12 points, "
            "6 peaks)", "",
            "`compiled`: `torch.compile` of the whole call (static shapes, compiled per size; "
            + " ".join(d["fitness"].get("notes", [])) + "); `compiled_chunked`: one static "
            f"compilation on chunks of {chunk_paths(d)} paths looped by the caller. Compile time "
            "is excluded from paths/s.", "",
            "| mode | dtype | paths | median s | paths/s | compile s |",
            "|---|---|---:|---:|---:|---:|"]
    for r in d["fitness"]["rows"]:
        c = r.get("compile_s")
        out.append(f"| {r['mode']} | {r['dtype']} | {r['paths']:,} | {r['median_s']:.4g} | "
                   f"{r['paths_per_s']:,.0f} | {'' if c is None else f'{c:.1f}'} |")
    out += ["", "## One ISO generation (`ISO(...).step(f1)`, D = 30, float32)", "",
            "| N x D | median ms |", "|---|---:|"]
    for r in d["iso_generation"]:
        out.append(f"| {r['n']:,} x {r['dim']} | {1e3 * r['median_s']:.3g} |")
    mem = d["memory"]
    out += ["", "## Memory", "", mem["method"], "",
            "One `fleet_fitness` call:", "", "| dtype | N per UAV | paths | peak MiB | B per path "
            "point |", "|---|---:|---:|---:|---:|"]
    for r in mem["fitness"]:
        out.append(f"| {r['dtype']} | {r['n_per_uav']:,} | {r['paths']:,} | "
                   f"{r['peak_bytes'] / 2**20:.1f} | {r['bytes_per_path_point']:.0f} |")
    out += ["", f"Planner generations, case 3, float32, ISO, default memory budget (chunks from "
            f"`BYTES_PER_PATH_POINT = {mem['bytes_per_path_point_model']}`); per individual = per "
            "decision vector, 6 N of them. *ask peak*: the optimizer's proposal alone; *step "
            "peak*: evaluation and `tell` (chunked fitness).", "",
            "| N per UAV | chunk | s/gen | resident B/ind | ask peak B/ind | step peak B/ind | "
            "total peak GiB | process peak RSS GiB |", "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in mem["planner"]:
        out.append(f"| {r['n_per_uav']:,} | {r['chunk_size']:,} | "
                   f"{r['seconds_per_generation']:.3g} | {r['resident_bytes_per_individual']:.0f} | "
                   f"{r['ask_peak_bytes_per_individual']:.0f} | "
                   f"{r['step_peak_bytes_per_individual']:.0f} | "
                   f"{r['total_peak_bytes'] / 2**30:.2f} | {r['process_peak_rss'] / 2**30:.2f} |")
    e = mem["estimate_1e7_per_uav"]
    out += ["", f"Estimate for 10^7 individuals per UAV on a GPU: {e['bytes_per_individual']:.0f} B "
            f"per individual x {e['individuals']:,} = {e['bytes'] / 1e9:.0f} GB ({e['note']}). "
            "Not measured.", "",
            "## Why the missed targets are missed", ""]
    missed = " ".join(row[0] for row in rows if not row[3])
    why = {
        "10^4 x 30": "- **ISO generation, 10^4 x 30.** It needs 1.2 x 10^6 random numbers (two uniforms "
        "for eqs. 18-19 and two normals for eq. 24 per coordinate), which PyTorch's CPU generator "
        "(one Mersenne twister behind a lock) draws in about 4.5 ms on one core: most of the "
        "generation. `torchiso.core.random` splits draws of 2^21 numbers and more into seeded streams "
        "filled by several threads (10^6 x 30: 1.12 s before, the figure above now), but at "
        "10^4 x 30 the split measured slower (8.6 ms against 7.6): between two operations "
        "PyTorch's OpenMP worker keeps spinning on the other core, and a filling thread competes "
        "with it. The arithmetic is about 20 in-place passes.",
        "compiled": "- **Compiled fitness.** One fused Inductor kernel takes nearly all of the "
        "compiled time. A path needs about 2,100 evaluations of exp, sqrt, sin or cos (110 "
        "threat samples x (6 peaks x (exp + sqrt) + the base terrain's 4 trigonometric "
        "functions and a square root), plus the waypoints), so 1.3 us per path on 2 cores is "
        "about 1.2 ns per evaluation and core; 10^6 paths/s needs 1.3x more.",
        "comparison protocol": "- **Comparison protocol.** 7 algorithms x 30 runs x 150 generations is "
        "1.2 x 10^7 path evaluations (SO and IGWO evaluate 2N per generation), most of the "
        "time at the eager rate above.",
    }
    out += [text for key, text in why.items() if key in missed] or ["None on this device."]
    out.append("")
    # the fused kernel's measurements (experiments/speed/fused.py), kept in their own file
    fused = HERE / "fused.md"
    if fused.exists():
        out += [fused.read_text().rstrip(), ""]
    Path(args.out).write_text("\n".join(out))
    print("\n".join(out))


if __name__ == "__main__":
    main()
