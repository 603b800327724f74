"""Checkpoint files: the whole state of a run in one file, to continue it exactly.

A checkpoint is one ``torch.save`` file of plain Python values and tensors, so that
``torch.load(weights_only=True)`` reads it (no pickled objects, nothing executed on load)::

    {"format": "torchiso.checkpoint", "version": 1,   # this layout
     "torchiso": "0.2.0",                              # the package that wrote it
     "kind": "plan" | "compare" | "bench" | ...,       # what wrote it
     "settings": {...},                                # what defines the run (JSON-ready)
     "state": {...}}                                   # the kind's state: optimizer/planner
                                                       # state_dicts, finished records

It is written atomically (:func:`torchiso.core.io.write_atomic`): the file on disk is the previous
checkpoint or the new one, never a part, however the process ends. :func:`load_checkpoint`
checks the layout before anything else reads it; every failure is one line naming the file
(``FileNotFoundError`` for a missing file, ``ValueError`` otherwise). Whether the state fits the
run it is loaded into is the loader's check (``Optimizer.load_state_dict``,
``Planner.load_state_dict``).
"""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from .._version import __version__
from ..core.io import write_atomic

FORMAT = "torchiso.checkpoint"
VERSION = 1


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: what wrote it (``kind``, torchiso ``version``), the run's
    ``settings`` and its ``state``."""

    path: Path
    kind: str
    version: str
    settings: dict[str, Any]
    state: dict[str, Any]


def save_checkpoint(path: str | os.PathLike, kind: str, settings: Mapping[str, Any],
                    state: Mapping[str, Any]) -> int:
    """Write a checkpoint atomically; returns its size in bytes."""
    payload = {"format": FORMAT, "version": VERSION, "torchiso": __version__, "kind": kind,
               "settings": dict(settings), "state": dict(state)}
    buffer = io.BytesIO()
    torch.save(payload, buffer)  # serialised first: a failure leaves no temporary file behind
    data = buffer.getbuffer()
    write_atomic(path, lambda fh: fh.write(data))
    return len(data)


def load_checkpoint(path: str | os.PathLike, kind: str) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` for ``kind``, tensors on the CPU."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"checkpoint {str(p)!r} does not exist")
    if p.is_dir():
        raise ValueError(f"checkpoint {str(p)!r} is a directory")
    try:
        data = torch.load(p, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile,
            pickle.UnpicklingError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"checkpoint {str(p)!r} cannot be read (truncated or corrupt: {reason})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"checkpoint {str(p)!r} is not a torchiso checkpoint")
    version = data.get("version")
    if version != VERSION:
        raise ValueError(f"checkpoint {str(p)!r} has format version {version!r}; this torchiso "
                         f"({__version__}) reads version {VERSION}")
    if data.get("kind") != kind:
        raise ValueError(f"checkpoint {str(p)!r} is a {data.get('kind')!r} checkpoint, not {kind!r}")
    settings, state = data.get("settings"), data.get("state")
    if not isinstance(settings, dict) or not isinstance(state, dict):
        raise ValueError(f"checkpoint {str(p)!r} lacks its settings or state")
    return Checkpoint(p, kind, str(data.get("torchiso")), settings, state)
