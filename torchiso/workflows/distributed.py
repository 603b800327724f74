"""One run across processes: the evaluation and the update's rows split over the ranks of a
``torch.distributed`` process group.

Every rank holds the whole population and runs the same optimizer from the same seed. Rank ``r`` of
``P`` evaluates ``torch.tensor_split(x, P, dim=-2)[r]`` and the values are gathered; and the
row-separable moves of the update (``map_rows(..., split=True)``: GWO and its variants, ISO, PSO,
DE, SO's lead) are computed by each rank for its rows, drawing through windows of the whole draws,
and the rows are shared (:class:`_RowShare`: shared memory on one machine, else an all-gather).
What couples the population (leaders, pairs, CMA-ES) runs whole on every rank. :func:`init` joins
the group torchrun describes (gloo on the CPU, NCCL on CUDA) and is the opt-in; :func:`is_main`
tells who prints and writes files. A rank that dies or no longer answers makes the others fail with
a :class:`DistributedError` within the timeout.

Key choice: a row's value and move depend on that row and the shared inputs alone, and each rank
draws what one process draws, so the run is the single-process run, bit for bit on the CPU.
Launching, the exchanges, the draws and the opt-in: docs/MODEL.md, "One run across processes".
"""

from __future__ import annotations

import contextlib
import datetime
import mmap
import os
import socket
import tempfile
from collections.abc import Callable, Iterator, Sequence

import torch
import torch.distributed as dist
from torch import Tensor

from ..core import blocks

DEFAULT_TIMEOUT = 60.0

Evaluator = Callable[[Tensor], Tensor]

_timeout = DEFAULT_TIMEOUT
_enabled = False  # set by init(): the opt-in
_joined = False  # whether init() joined the group (shutdown() then leaves it)


class DistributedError(RuntimeError):
    """A rank failed or stopped answering; the message is one line naming this rank and why."""


def launched() -> bool:
    """Whether this process was started by torchrun (or alike) as one of several ranks."""
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


def active() -> bool:
    """Whether torchiso's runs are sharded: :func:`init` was called and the group it found or
    joined has more than one rank."""
    return _enabled and dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def rank() -> int:
    """This process's rank (0 when not distributed)."""
    return dist.get_rank() if active() else 0


def world_size() -> int:
    """The number of ranks (1 when not distributed)."""
    return dist.get_world_size() if active() else 1


def is_main() -> bool:
    """Whether this process prints and writes files: rank 0, or the only process."""
    return rank() == 0


def init(device: torch.device | str = "cpu", timeout: float = DEFAULT_TIMEOUT) -> torch.device:
    """Join the process group described by torchrun's environment variables (``RANK``,
    ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``); returns the device this rank
    computes on (``cuda:LOCAL_RANK`` for a CUDA device given without an index).

    A group already initialized is used as it is (its own timeout holds); without one and without
    torchrun's variables, nothing is joined and runs stay in this process. ``timeout`` (seconds)
    bounds the rendezvous and every exchange.
    """
    global _timeout, _enabled, _joined
    device = torch.device(device)
    if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not timeout > 0:
        raise ValueError(f"the distributed timeout must be a positive number of seconds, got {timeout!r}")
    if not (dist.is_available() and (dist.is_initialized() or launched())):
        return device
    if device.type == "cuda" and device.index is None:
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    if device.type == "cuda":
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        try:
            dist.init_process_group(backend, timeout=datetime.timedelta(seconds=timeout),
                                    device_id=device if device.type == "cuda" else None)
        except (RuntimeError, ValueError) as exc:
            raise DistributedError(f"rank {os.environ.get('RANK', '?')}: could not join the process "
                                   f"group within {timeout:g} s: {_first_line(exc)}") from None
        _timeout, _joined = float(timeout), True
    _enabled = True
    if active():
        blocks.set_row_exchange(_RowShare(world_size(), rank()))
    return device


def shutdown() -> None:
    """Stop sharding; leave the process group if :func:`init` joined it."""
    global _enabled, _joined
    _enabled = False
    blocks.set_row_exchange(None)
    if _joined and dist.is_initialized():
        _joined = False
        with contextlib.suppress(Exception):  # a dead peer must not turn the exit into an error
            dist.destroy_process_group()


@contextlib.contextmanager
def session(device: torch.device | str = "cpu", timeout: float = DEFAULT_TIMEOUT) -> Iterator[torch.device]:
    """:func:`init` on entry, :func:`shutdown` on exit; yields this rank's device."""
    try:
        yield init(device, timeout)
    finally:
        shutdown()


def shard_sizes(m: int, parts: int) -> list[int]:
    """Lengths of ``torch.tensor_split`` of ``m`` items into ``parts``: the first ``m % parts``
    one longer."""
    return [m // parts + (1 if r < m % parts else 0) for r in range(parts)]


def evaluate(fn: Evaluator, x: Tensor) -> Tensor:
    """``fn(x)`` for candidates ``x (*batch, M, D)``, each rank computing its slice along ``M``.

    ``fn`` maps ``(*batch, m, D)`` to ``(*batch, m)`` and must give each candidate a value that
    depends on that candidate alone. The gathered fitness is in ``x``'s dtype and on its device
    (what :meth:`~torchiso.core.optimizer.Optimizer.tell` converts it to anyway). Without an active
    process group this is ``fn(x)``.
    """
    if not active():
        return fn(x)
    parts, me = world_size(), rank()
    batch, m = tuple(x.shape[:-2]), x.shape[-2]
    sizes = shard_sizes(m, parts)
    width = sizes[0]
    error: BaseException | None = None
    local = x.new_zeros((*batch, width))
    try:
        mine = torch.tensor_split(x, parts, dim=-2)[me]
        if sizes[me]:
            f = fn(mine)
            if not isinstance(f, Tensor) or tuple(f.shape) != (*batch, sizes[me]):
                got = tuple(f.shape) if isinstance(f, Tensor) else type(f).__name__
                raise ValueError(f"objective must return shape {(*batch, sizes[me])} (*batch, N) "
                                 f"for input {tuple(mine.shape)}, got {got}")
            local[..., : sizes[me]] = f
    except Exception as exc:  # still take part in the exchange, so the others learn of it
        error = exc
    flag = x.new_full((1,), 0.0 if error is None else 1.0)
    rows = _all_gather(torch.cat([local.reshape(-1), flag]))
    if error is not None:
        raise error
    failed = [r for r, flag in enumerate(rows[:, -1].tolist()) if flag != 0]  # one copy to the host
    if failed:
        names = ", ".join(map(str, failed))
        raise DistributedError(f"rank {me} of {parts}: rank {names} failed evaluating its share of the "
                               f"candidates (its own message says why)")
    pieces = [rows[r, :-1].reshape(*batch, width)[..., : sizes[r]] for r in range(parts)]
    return torch.cat(pieces, dim=-1)


def sharded(fn: Evaluator) -> Evaluator:
    """``fn`` evaluated across the ranks (see :func:`evaluate`)."""
    return lambda x: evaluate(fn, x)


def _all_gather(t: Tensor, what: str = "fitness") -> Tensor:
    """``(P, *t.shape)``: every rank's ``t``; a lost rank raises :class:`DistributedError`."""
    parts = world_size()
    try:
        if dist.get_backend() == "nccl":
            out = t.new_empty((parts, *t.shape))
            dist.all_gather_into_tensor(out, t)
            return out
        rows = [torch.empty_like(t) for _ in range(parts)]
        dist.all_gather(rows, t)
        return torch.stack(rows)
    except (RuntimeError, ValueError) as exc:  # gloo/NCCL errors (DistBackendError is one)
        raise DistributedError(
            f"rank {rank()} of {parts}: the {what} exchange failed (a rank died or did not answer "
            f"within {_timeout:g} s): {_first_line(exc)}") from None


class _RowShare:
    """The rows of a split update (:func:`torchiso.core.blocks.map_rows`), shared among the ranks:
    through two shared-memory buffers used in turn where all ranks run on one machine's CPU, else
    by an all-gather. A buffer is written again only two exchanges later, after every rank passed
    the barrier of the exchange between, so that no rank still reads it."""

    ALIGN = 64  # bytes: each output starts on a cache line of the buffer

    def __init__(self, parts: int, me: int) -> None:
        self.parts, self.rank = parts, me
        self._local: bool | None = None  # all ranks on this machine (decided at the first exchange)
        self._base = ""
        self._made = 0
        self._buffers: list[Tensor | None] = [None, None]
        self._turn = 0

    def share(self, outs: Sequence[Tensor], dims: Sequence[int], bounds: Sequence[int]) -> None:
        try:
            if outs[0].device.type == "cpu" and self._one_machine():
                self._through_memory(outs, dims, bounds)
            else:
                self._gathered(outs, dims, bounds)
        except DistributedError:
            raise
        except (RuntimeError, ValueError, OSError) as exc:
            raise DistributedError(
                f"rank {self.rank} of {self.parts}: the exchange of the update's rows failed (a rank "
                f"died or did not answer within {_timeout:g} s): {_first_line(exc)}") from None

    def _one_machine(self) -> bool:
        if self._local is None:
            shm = "/dev/shm" if os.path.isdir("/dev/shm") else tempfile.gettempdir()
            seen: list[object] = [None] * self.parts
            dist.all_gather_object(seen, (socket.gethostname(), shm))
            base = [os.path.join(shm, f"torchiso-rows-{os.getpid()}-{os.urandom(4).hex()}")]
            dist.broadcast_object_list(base, src=0)
            self._local, self._base = len(set(seen)) == 1, base[0]
        return self._local

    def _buffer(self, size: int) -> Tensor:
        turn, self._turn = self._turn, self._turn ^ 1
        buf = self._buffers[turn]
        if buf is None or buf.numel() < size:
            self._buffers[turn] = None
            size = -(-size // (1 << 20)) << 20
            name = f"{self._base}-{self._made}"
            self._made += 1
            fd = os.open(name, os.O_RDWR | os.O_CREAT, 0o600)
            try:
                os.ftruncate(fd, size)  # the same size on every rank: no rank's data is cut
                mapped = mmap.mmap(fd, size)
            finally:
                os.close(fd)
            dist.barrier()  # every rank has it mapped: the name can go
            if self.rank == 0:
                os.unlink(name)
            buf = self._buffers[turn] = torch.frombuffer(mapped, dtype=torch.uint8)
        return buf

    def _through_memory(self, outs: Sequence[Tensor], dims: Sequence[int], bounds: Sequence[int]) -> None:
        offsets, size = [], 0
        for o in outs:
            offsets.append(size)
            size += -(-o.numel() * o.element_size() // self.ALIGN) * self.ALIGN
        buf = self._buffer(size)
        lo, hi = bounds[self.rank], bounds[self.rank + 1]
        views = []
        for o, at, dim in zip(outs, offsets, dims, strict=True):
            v = buf[at : at + o.numel() * o.element_size()].view(o.dtype).view(o.shape)
            v.narrow(dim, lo, hi - lo).copy_(o.narrow(dim, lo, hi - lo))
            views.append(v)
        dist.barrier()
        for o, v, dim in zip(outs, views, dims, strict=True):
            for r in range(self.parts):
                a, b = bounds[r], bounds[r + 1]
                if r != self.rank and b > a:
                    o.narrow(dim, a, b - a).copy_(v.narrow(dim, a, b - a))

    def _gathered(self, outs: Sequence[Tensor], dims: Sequence[int], bounds: Sequence[int]) -> None:
        width = max(b - a for a, b in zip(bounds, bounds[1:], strict=False))
        lo, hi = bounds[self.rank], bounds[self.rank + 1]
        for o, dim in zip(outs, dims, strict=True):
            wire = o.view(torch.uint8) if o.dtype == torch.bool else o
            shape = list(wire.shape)
            shape[dim] = width
            local = wire.new_zeros(shape)
            local.narrow(dim, 0, hi - lo).copy_(wire.narrow(dim, lo, hi - lo))
            rows = _all_gather(local.reshape(-1), "update's rows")
            for r in range(self.parts):
                a, b = bounds[r], bounds[r + 1]
                if r != self.rank and b > a:
                    wire.narrow(dim, a, b - a).copy_(rows[r].view(shape).narrow(dim, 0, b - a))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


__all__ = ["DEFAULT_TIMEOUT", "DistributedError", "active", "evaluate", "init", "is_main", "launched",
           "rank", "session", "shard_sizes", "shutdown", "sharded", "world_size"]
