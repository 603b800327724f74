"""How many items an evaluation may take at once: the free memory of a device and a per-item model.

A batched evaluation of ``M`` items (candidates of a population) needs memory roughly linear in
``M``. :func:`items_per_chunk` turns a budget in bytes (default a quarter of the device's free
memory, :func:`available_memory`) and the caller's bytes per item into the chunk length; the caller
knows what an item costs (the UAV planner: bytes per path point times the points and paths of one
individual, :data:`torchiso.uav.planner.BYTES_PER_PATH_POINT`). Since every item's value depends on
that item alone, the chunk length changes the memory used, never a result.

Free memory: CUDA's ``mem_get_info``; on the CPU ``MemAvailable`` of ``/proc/meminfo`` (Linux), or
8 GiB where that cannot be read.
"""

from __future__ import annotations

import torch

FALLBACK_BYTES = 8 * 1024**3  # the CPU's free memory where /proc/meminfo cannot be read


def available_memory(device: torch.device) -> int:
    """Free memory of ``device`` in bytes (CUDA: ``mem_get_info``; CPU: ``MemAvailable``)."""
    if device.type == "cuda":
        return int(torch.cuda.mem_get_info(device)[0])
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return FALLBACK_BYTES


def items_per_chunk(chunk_size: int | None, max_memory: int | None, *, bytes_per_item: float,
                    device: torch.device) -> int:
    """Items per evaluation chunk: ``chunk_size`` if given, else what fits in ``max_memory`` bytes
    (default: a quarter of the device's free memory) at ``bytes_per_item``; at least 1."""
    if chunk_size is not None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
        return chunk_size
    if max_memory is None:
        max_memory = available_memory(device) // 4
    elif isinstance(max_memory, bool) or not isinstance(max_memory, int) or max_memory < 1:
        raise ValueError(f"max_memory must be a positive number of bytes, got {max_memory!r}")
    if not bytes_per_item > 0:
        raise ValueError(f"bytes_per_item must be positive, got {bytes_per_item!r}")
    return max(1, int(max_memory // bytes_per_item))


__all__ = ["FALLBACK_BYTES", "available_memory", "items_per_chunk"]
