"""One rank of the split-update tests (tests/workflows/test_split_step.py), started with
torchrun's environment variables: ``python split_worker.py OUT_DIR``.

Before joining the group, the rank runs every case in this process alone (the reference); then it
joins, runs them again with the updates split across the ranks, and saves, per case, whether every
generation's candidates and the final state are the reference's bit for bit, and how many
exchanges of rows the split runs made; a few cases again through the all-gather exchange.
"""

import sys
from pathlib import Path

import torch

from torchiso.algorithms.registry import get_algorithm
from torchiso.core import blocks
from torchiso.workflows import distributed

ALGORITHMS = ("gwo", "iso", "pso", "de", "so", "cgwo", "iso-ti", "cmaes")
# (batch, D, N, block rows): one block whose draws come from SFC64 words (uniform and normal),
# and odd blocks whose small draws are plain torch draws
SHAPES = (((3,), 11, 3001, None), ((2,), 5, 1999, 700))
DTYPES = (torch.float32, torch.float64)
GATHERED = ("gwo", "iso", "de")  # run again with the all-gather exchange (DE: a bool output)


def objective(x: torch.Tensor) -> torch.Tensor:
    return (x * x).sum(-1) + torch.cos(3.0 * x).sum(-1)


def run(alg: str, shape: tuple, dtype: torch.dtype) -> list[torch.Tensor]:
    batch, dim, n, rows = shape
    opt = get_algorithm(alg)(-5.0, 5.0, n, iters=5, dim=dim, batch_shape=batch, seed=7, dtype=dtype,
                             block_rows=rows)
    seen = []
    for _ in range(5):
        target = opt.generation + 1
        while opt.generation < target:
            x = opt.ask()
            seen.append(x.clone())
            opt.tell(distributed.evaluate(objective, x))
    return [*seen, opt.best_x, opt.best_f, *(t for t in opt.state.tensors().values() if t is not None)]


def same_bits(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Equal shapes, dtypes and bytes (NaN included, which ``torch.equal`` calls unequal)."""
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    def raw(t: torch.Tensor) -> torch.Tensor:
        return t.reshape(-1).contiguous().view(torch.uint8)

    return torch.equal(raw(a), raw(b))


class Counting:
    """The process group's exchange, counted."""

    def __init__(self, inner: blocks.RowExchange) -> None:
        self.inner, self.parts, self.rank, self.calls = inner, inner.parts, inner.rank, 0

    def share(self, outs, dims, bounds) -> None:
        self.calls += 1
        self.inner.share(outs, dims, bounds)


def main() -> None:
    out = Path(sys.argv[1])
    torch.set_num_threads(1)
    blocks.MIN_SPLIT_ROWS = 256  # the test's populations are small
    cases = [(alg, shape, dtype) for alg in ALGORITHMS for shape in SHAPES for dtype in DTYPES]
    reference = [run(*case) for case in cases]
    distributed.init("cpu", 60.0)
    counting = Counting(blocks.row_exchange())
    blocks.set_row_exchange(counting)
    results = {}
    for how in ("memory", "gather"):
        if how == "gather":  # the exchange across machines, here on one
            counting.inner._local = False
        for case, ref in zip(cases, reference, strict=True):
            alg, shape, dtype = case
            if how == "gather" and (alg not in GATHERED or dtype != torch.float32):
                continue
            before = counting.calls
            got = run(*case)
            same = len(got) == len(ref) and all(same_bits(a, b) for a, b in zip(got, ref, strict=True))
            results[f"{alg} {shape[:3]} rows={shape[3]} {dtype} {how}"] = {
                "same": same, "exchanges": counting.calls - before}
    torch.save(results, out / f"split.{distributed.rank()}.pt")
    distributed.shutdown()


if __name__ == "__main__":
    main()
