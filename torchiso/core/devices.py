"""A device named as the tensors made on it name theirs.

``torch.device("cuda")`` is not equal to the ``cuda:0`` of a tensor made there. An object that
keeps the device it was given and compares it with its inputs' (a terrain surface, whose 0-dim
constants serve inputs of its own device and dtype; the encoding's cache of surfaces, keyed by
device) would take its own inputs for foreign ones: a second copy of its tensors, and the slower
branch for every input. :func:`resolve_device` gives an accelerator named without an index the
index torch makes its tensors on, the current one; every other device stays as it is.
"""

from __future__ import annotations

import torch

__all__ = ["resolve_device"]


def resolve_device(device: torch.device | str | None = None) -> torch.device:
    """``device`` (``None``: the CPU) with the current index of its accelerator where it names
    none (``"cuda"`` -> ``cuda:0`` while device 0 is current); a device torch has no accelerator
    for here is returned as given, for the first tensor made there to refuse."""
    dev = torch.device("cpu") if device is None else torch.device(device)
    if dev.index is not None or dev.type in ("cpu", "meta"):
        return dev
    current = torch.accelerator.current_accelerator(check_available=True)
    if current is None or current.type != dev.type:
        return dev
    return torch.device(dev.type, torch.accelerator.current_device_index())
