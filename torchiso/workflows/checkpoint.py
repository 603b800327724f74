"""Checkpoint files: the whole state of a run in one file, to continue it exactly.

A checkpoint is one ``torch.save`` file of plain Python values and tensors (``format``,
``version``, ``torchiso``, ``kind``, ``settings``, ``state``), written atomically
(:func:`torchiso.core.io.write_atomic`): the file on disk is the previous checkpoint or the new
one, never a part. :func:`load_checkpoint` checks the file before anything else reads it; every
failure is one line naming the file (``FileNotFoundError`` for a missing file,
:class:`CheckpointError`, a ``ValueError``, otherwise). Whether the state fits the run it is loaded
into is the loader's check (``Optimizer.load_state_dict``, ``Planner.load_state_dict``).

Key choice: plain values only, so that ``torch.load(weights_only=True)`` reads it (no pickled
objects, nothing executed on load). The layout and the checks: docs/MODEL.md, "Checkpoint files".
"""

from __future__ import annotations

import io
import os
import pickle
import re
import warnings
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


class CheckpointError(ValueError):
    """A file that is not a checkpoint this run can continue: ``reason`` says why in one line."""

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"checkpoint {str(path)!r}: {reason}")
        self.path, self.reason = path, reason


# a ZIP archive's first local file header: how every torch.save file since torch 1.6 begins
_ZIP_MAGIC = b"PK\x03\x04"
# how torch's weights-only unpickler names a function or class it refuses to import
_UNSAFE_GLOBAL = re.compile(r"\bGLOBAL ([\w.]+)")


def load_checkpoint(path: str | os.PathLike, kind: str) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` for ``kind``, tensors on the CPU."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"checkpoint {str(p)!r} does not exist")
    if p.is_dir():
        raise CheckpointError(p, "a directory, not a checkpoint file")
    _check_archive(p)
    data = _unpickle(p)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(p, "not a torchiso checkpoint (a torch.save file of something else)")
    version = data.get("version")
    if version != VERSION:
        raise CheckpointError(p, f"format version {version!r}; this torchiso ({__version__}) reads "
                                 f"version {VERSION}")
    if data.get("kind") != kind:
        raise CheckpointError(p, f"a {data.get('kind')!r} checkpoint, not {kind!r}")
    settings, state = data.get("settings"), data.get("state")
    if not isinstance(settings, dict) or not isinstance(state, dict):
        raise CheckpointError(p, "the checkpoint lacks its settings or state")
    return Checkpoint(p, kind, str(data.get("torchiso")), settings, state)


def _check_archive(p: Path) -> None:
    """The file is a whole ZIP archive whose members pass their CRC-32, checked before torch reads
    it: torch.load neither checks the CRCs (a flipped bit would load as a wrong number) nor says
    more than ``[Errno 22]`` for a file cut short, and a file that is no archive (a pickle) is
    refused without being unpickled at all."""
    try:
        with open(p, "rb") as fh:
            head = fh.read(len(_ZIP_MAGIC))
    except OSError as exc:
        raise CheckpointError(p, f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    if not head:
        raise CheckpointError(p, "truncated or corrupt checkpoint (the file is empty)")
    if head != _ZIP_MAGIC:
        raise CheckpointError(p, "not a torchiso checkpoint (not the ZIP archive torch.save writes; "
                                 "not unpickled)")
    size = p.stat().st_size
    try:
        with zipfile.ZipFile(p) as archive:
            bad = archive.testzip()
            names = archive.namelist()
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, NotImplementedError):
        # the archive's directory sits at its end: what a file cut short loses first
        raise CheckpointError(p, f"truncated or corrupt checkpoint ({size} bytes; its ZIP directory "
                                 "is missing or damaged)") from None
    if bad is not None:
        raise CheckpointError(p, f"truncated or corrupt checkpoint (the CRC-32 of {bad!r} does not "
                                 "match its data)")
    if not any(n == "data.pkl" or n.endswith("/data.pkl") for n in names):
        raise CheckpointError(p, "not a torchiso checkpoint (a ZIP archive, but not one torch.save "
                                 "writes)")


def _unpickle(p: Path) -> Any:
    """``torch.load(weights_only=True)``: only tensors and plain Python values are built, anything
    else is refused unbuilt. torch's warnings and its multi-line advice to load the file unsafely
    are replaced by one line."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.load(p, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:  # what the weights-only unpickler refuses to build
        found = _UNSAFE_GLOBAL.search(str(exc))
        what = f" ({found.group(1)})" if found else ""
        raise CheckpointError(p, "not a torchiso checkpoint: it holds objects a checkpoint may not "
                                 f"hold{what}; not loaded") from None
    except Exception as exc:  # noqa: BLE001 - damaged data fails torch's reader in any way at all
        raise CheckpointError(p, f"truncated or corrupt checkpoint ({type(exc).__name__})") from None
