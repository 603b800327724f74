"""A device named as the tensors made on it name theirs.

``torch.device("cuda")`` is not equal to the ``cuda:0`` of a tensor made there, nor
``torch.device("cpu:0")`` to a CPU tensor's ``cpu``. An object that keeps the device it was given
and compares it with its inputs' (a terrain surface, whose 0-dim constants serve inputs of its own
device and dtype; the encoding's cache of surfaces, keyed by device) would take its own inputs for
foreign ones: a second copy of its tensors, and the slower branch for every input.
:func:`resolve_device` names a device as its tensors do: the CPU without an index, an accelerator
named without one with the index torch makes its tensors on (the current one of its device
module, ``torch.cuda.current_device()``); every other device stays as it is.
"""

from __future__ import annotations

import torch

__all__ = ["resolve_device"]


def resolve_device(device: torch.device | str | None = None) -> torch.device:
    """``device`` (``None``: the CPU) as its tensors name it (``"cuda"`` -> ``cuda:0`` while device
    0 is current, ``"cpu:0"`` -> ``cpu``); an accelerator that is not available here is returned
    as given, for the first tensor made there to refuse."""
    dev = torch.device("cpu") if device is None else torch.device(device)
    if dev.type == "cpu":
        return torch.device("cpu")
    if dev.index is not None:
        return dev
    # the device module (torch.cuda, torch.xpu, ...): on every torch release torchiso supports,
    # where torch.accelerator is newer
    module = getattr(torch, dev.type, None)
    available = getattr(module, "is_available", None)
    current = getattr(module, "current_device", None)
    if available is None or current is None or not available():
        return dev
    return torch.device(dev.type, current())
