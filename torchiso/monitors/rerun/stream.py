"""The Rerun stream of a recording and its crash safety; shared styling and column batching.

The data go to ``<path>.partial`` while the run lasts; :func:`close_stream` sends what is held back
and the layout, writes the RRD footer and renames the file to ``path``. It runs once, from the
recorder's ``close``, an ``atexit`` handler or garbage collection, so ``path`` never holds a
half-written file; after a hard kill :func:`~.recover.recover` makes the ``.partial`` whole. While
the recording is open the recorder holds an exclusive ``flock`` on ``<path>.partial``
(:func:`lock_partial`), so a ``.partial`` that is not locked is the remains of a killed run.
:class:`Columns` holds rows back and sends them as columns, once a second
(:data:`COLUMN_SECONDS`); row producers register with it. Rerun is imported only when a recorder
is created (:func:`rerun_module`).

Key choice: one ``send_columns`` per entity once a second, since per-generation ``log`` calls
would cost more than a planner's generation. When each step runs, the lock and the batching:
docs/MODEL.md, "Rerun recordings", "Crash safety".
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, Protocol

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; the existence checks still hold
    fcntl = None  # type: ignore[assignment]

import numpy as np
import torch

from ...core.io import check_writable as check_output_path

# Distinct colours for UAVs / algorithms (RGB), cycled.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (230, 25, 75), (0, 130, 200), (60, 180, 75), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (0, 128, 128), (170, 110, 40),
)
TOTAL_COLOR = (40, 40, 40)

# Seconds between two sends of the held-back rows (see Columns).
COLUMN_SECONDS = 1.0


def rerun_module() -> Any:
    import rerun

    return rerun


def to_numpy(x: Any, dtype: type = np.float64) -> np.ndarray:
    """One host copy of a tensor (``.detach().cpu().numpy()``) or array-like, as ``dtype``."""
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=dtype)


def color(i: int, alpha: int = 255) -> tuple[int, int, int, int]:
    return (*PALETTE[i % len(PALETTE)], alpha)


def check_recording_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a ``Path`` if a recording can be written there, else a one-line error naming it:
    :func:`torchiso.core.io.check_writable` with a real write of the ``.partial`` file the stream
    goes to. A ``.partial`` already there is never overwritten: it is being written by a running
    recording, or it is all that is left of a killed one (recover it, or remove it)."""
    p = Path(path)
    partial = partial_path(p)
    if partial.exists():
        try:
            release(lock_partial(partial))
        except PartialInUse as exc:
            raise PartialInUse(f"cannot record to {str(p)!r}: {exc}") from None
        raise FileExistsError(f"cannot record to {str(p)!r}: {str(partial)!r} exists, left by a "
                              f"killed run (torchiso recover {str(partial)!r}, or remove it)")
    return check_output_path(p, "cannot record to", probe=partial)


def partial_path(path: Path) -> Path:
    """Where a recording is streamed until it is closed."""
    return path.with_name(path.name + ".partial")


class PartialInUse(ValueError):
    """A ``.partial`` file that a live recorder holds (:func:`lock_partial`)."""


def lock_partial(partial: Path) -> IO[bytes] | None:
    """An exclusive, non-blocking ``flock`` on ``partial`` (which must exist), held until the
    returned file is closed (:func:`release`) or the process ends, whatever ends it;
    :class:`PartialInUse` if another holds it. ``None`` where the platform has no ``flock``."""
    if fcntl is None:
        return None
    fh = open(partial, "rb")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise PartialInUse(f"{str(partial)!r} is being written by a running recording") from None
    return fh


def release(lock: IO[bytes] | None) -> None:
    if lock is not None:
        lock.close()


def close_stream(stream: Any, partial: Path, final: Path, final_blueprint: Callable[[], Any],
                  columns: Columns | None = None, lock: IO[bytes] | None = None) -> None:
    """Send the held-back rows and the layout, flush, write the footer, move the file into place
    and release ``lock`` (:func:`lock_partial`; runs once)."""
    try:
        if columns is not None:
            try:
                columns.send()
            except Exception as exc:  # e.g. the device failed: keep what was sent before
                warnings.warn(f"recording {str(final)!r}: the last rows could not be written: {exc}",
                              RuntimeWarning, stacklevel=2)
        blueprint = final_blueprint()
        if blueprint is not None:
            stream.send_blueprint(blueprint, make_active=True, make_default=True)
        stream.flush()
    finally:
        stream.disconnect()
        try:
            if partial.exists():
                os.replace(partial, final)
        finally:
            release(lock)


def property_value(v: Any) -> Any:
    if isinstance(v, torch.Tensor):
        v = v.detach().cpu().tolist()
    if isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, (list, tuple)) and v and all(
            isinstance(e, (int, float)) and not isinstance(e, bool) for e in v):
        return list(v)
    return str(v)


class RowProducer(Protocol):
    """What queues its held-back rows into :class:`Columns` at each send (the UAV plan rows)."""

    def queue(self, cols: Columns) -> None: ...


class Columns:
    """Rows held back and sent as columns, one ``send_columns`` per entity (see the module
    docstring). Sent once a second (:data:`COLUMN_SECONDS`), on the recorder's ``flush`` and on
    close (also by the ``atexit`` handler and at garbage collection, which hold this object, not
    the recorder).

    Rows are added in blocks ``(generations (n,), elapsed (n,), values)``: scalars ``(n, k)``,
    strips ``(n, m, points, 3)`` in display units (``m`` strips per row), geo strips ``(n, m,
    points, 2)`` in latitude/longitude degrees (WGS 84), text a list of ``n`` lines."""

    def __init__(self, stream: Any, rr: Any, scale: np.ndarray) -> None:
        self.stream, self.rr = stream, rr
        self.scale = scale  # metres -> display units, (3,)
        self.blocks: dict[str, tuple[str, list[tuple[Any, Any, Any]]]] = {}
        self.producers: list[RowProducer] = []
        self.last_send = time.perf_counter()

    def add(self, entity: str, kind: str, gens: Any, elapsed: Any, values: Any) -> None:
        self.blocks.setdefault(entity, (kind, []))[1].append((gens, elapsed, values))

    def maybe_send(self, now: bool = False) -> None:
        if now or time.perf_counter() - self.last_send >= COLUMN_SECONDS:
            self.send()
            if now:
                self.stream.flush()

    def send(self) -> None:
        rr = self.rr
        for producer in self.producers:
            producer.queue(self)
        blocks, self.blocks = self.blocks, {}
        self.last_send = time.perf_counter()
        for entity, (kind, parts) in blocks.items():
            gens = np.concatenate([np.asarray(g, np.int64).reshape(-1) for g, _, _ in parts])
            secs = np.concatenate([np.asarray(t, np.float64).reshape(-1) for _, t, _ in parts])
            indexes = [rr.TimeColumn("generation", sequence=gens),
                       rr.TimeColumn("elapsed", duration=secs)]
            if kind == "scalars":
                columns = rr.Scalars.columns(scalars=np.concatenate([v for _, _, v in parts]))
            elif kind == "strips":
                lengths = np.concatenate([np.full(len(v), v.shape[1]) for _, _, v in parts])
                strips = np.concatenate([v.reshape(-1, *v.shape[2:]) for _, _, v in parts])
                columns = rr.LineStrips3D.columns(strips=strips_array(strips)).partition(lengths)
            elif kind == "geo_strips":
                # (n, m, points, 2) latitude/longitude degrees, for a map view
                lengths = np.concatenate([np.full(len(v), v.shape[1]) for _, _, v in parts])
                strips = np.concatenate([v.reshape(-1, *v.shape[2:]) for _, _, v in parts])
                columns = rr.GeoLineStrings.columns(line_strings=strips).partition(lengths)
            else:
                text = [line for _, _, v in parts for line in v]
                columns = rr.TextLog.columns(text=text, level=["INFO"] * len(text))
            self.stream.send_columns(entity, indexes=indexes, columns=columns)


def strips_array(strips: np.ndarray) -> Any:
    """``(m, points, 3)`` equal-length strips as a Rerun ``LineStrip3D`` Arrow array (built
    directly: Rerun's own conversion loops over the strips in Python)."""
    import pyarrow as pa
    import rerun.components as rrc

    dtype = rrc.LineStrip3DBatch._ARROW_DATATYPE
    m, points = strips.shape[:2]
    inner = pa.FixedSizeListArray.from_arrays(
        pa.array(np.ascontiguousarray(strips, np.float32).reshape(-1)), type=dtype.value_type)
    offsets = pa.array(np.arange(0, (m + 1) * points, points, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, inner, type=dtype)
