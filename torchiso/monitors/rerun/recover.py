"""Recovering a recording that a hard kill cut short: ``<path>.partial`` -> a whole ``.rrd``.

After ``kill -9`` a recording streamed by :mod:`.stream` is a stream without its RRD footer: whole
messages, possibly followed by the first bytes of one more. :func:`recover` reads it with Rerun's
own reader, up to its last complete message, and writes it again with Rerun's own writer, which
adds the footer, into a temporary file beside the output. It keeps the result only if Rerun's
reader loads its footer, it holds every row of the ``.partial``, entity by entity, and ``rerun rrd
verify`` accepts it; then it moves it into place (:func:`torchiso.core.io.write_path_atomic`) and
only then removes the ``.partial`` (unless asked to keep it). A ``.partial`` that a live run is
still writing (it holds the lock of :func:`.stream.lock_partial`) is refused.

Key choice: the footer is written once, when the stream ends, and recovered afterwards, rather
than kept current as the file grows. Why, and what a recovered file lacks: docs/MODEL.md, "Rerun
recordings", "Recovery".
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...core.io import write_path_atomic
from .read import timeline_values
from .stream import lock_partial, release, rerun_module

PARTIAL_SUFFIX = ".partial"

# The CLI that ships with the Rerun SDK, found as ``python -m rerun_cli`` finds it; called so, as
# ``python -m rerun_cli`` itself drops the exit code (0 even when ``rrd verify`` fails).
RERUN_CLI = "import sys; from rerun_cli.__main__ import main; sys.exit(main())"


class RecoveryError(RuntimeError):
    """The rewritten file did not pass the checks; nothing was moved into place or removed."""


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` wrote: the recording ``path``, the ``generations`` it holds (the
    distinct values of its ``generation`` timeline), its ``rows`` (temporal and static) and
    whether the ``.partial`` was removed."""

    path: Path
    generations: np.ndarray
    rows: int
    partial_removed: bool


def default_output(partial: Path) -> Path:
    """``run.rrd`` for ``run.rrd.partial``."""
    if partial.name.endswith(PARTIAL_SUFFIX) and len(partial.name) > len(PARTIAL_SUFFIX):
        return partial.with_name(partial.name[:-len(PARTIAL_SUFFIX)])
    raise ValueError(f"{str(partial)!r} does not end with {PARTIAL_SUFFIX!r}: name the output")


def recover(partial: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, *,
            keep_partial: bool = False) -> Recovered:
    """Write every complete message of ``partial`` as a whole recording ``out`` (default:
    ``partial`` without ``.partial``), checked as the module docstring says, then remove
    ``partial`` unless ``keep_partial``.

    Bad input is a one-line ``ValueError``/``OSError`` naming the file, before anything is
    written: ``partial`` missing or not an RRD stream, holding no recording or several, being
    written by a live run; ``out`` existing or not writable. A rewritten file that fails a check
    is a :class:`RecoveryError`; ``out`` is then not created and ``partial`` is kept.
    """
    src = Path(partial)
    dst = default_output(src) if out is None else Path(out)
    if not src.is_file():
        raise FileNotFoundError(f"{str(src)!r}: no such file" if not src.exists()
                                else f"{str(src)!r} is not a file")
    if dst.resolve() == src.resolve():
        raise ValueError(f"the output {str(dst)!r} is the file to recover")
    if dst.exists() or dst.is_symlink():
        raise FileExistsError(f"{str(dst)!r} exists: it is never overwritten (name another output)")
    parent = dst.parent if str(dst.parent) else Path(".")
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise PermissionError(f"{str(dst)!r}: directory {str(parent)!r} is not a writable directory")

    lock = lock_partial(src)  # held to the end: no run can start writing it meanwhile
    try:
        store, rows = _contents(src)
        write_path_atomic(dst, lambda tmp: _rewrite(src, store, rows, tmp))
        if not keep_partial:
            src.unlink()
    finally:
        release(lock)
    return Recovered(dst, timeline_values(dst), sum(rows.values()), not keep_partial)


def _read(path: Path) -> Any:
    """Rerun's reader on ``path``, its warning about a missing footer silenced (expected here)."""
    rr = rerun_module()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return rr.chunk.RrdReader(str(path))


def _contents(path: Path) -> tuple[Any, Counter[tuple[str, bool]]]:
    """The one recording store of ``path`` and its rows per ``(entity, static)``."""
    try:
        reader = _read(path)
        stores = reader.recordings()
    except (RuntimeError, OSError) as exc:
        reason = str(exc).rsplit(": ", 1)[-1]
        raise ValueError(f"{str(path)!r} is not a readable RRD stream ({reason})") from None
    if not stores:
        raise ValueError(f"{str(path)!r} holds no complete message of a recording: nothing to "
                         "recover")
    if len(stores) > 1:
        raise ValueError(f"{str(path)!r} holds {len(stores)} recordings, where a recorder writes "
                         "one (rerun rrd merge combines recordings)")
    return stores[0], _rows(reader.stream(store=stores[0]))


def _rows(chunks: Any) -> Counter[tuple[str, bool]]:
    rows: Counter[tuple[str, bool]] = Counter()
    for chunk in chunks:
        rows[chunk.entity_path, chunk.is_static] += chunk.num_rows
    return rows


def _rewrite(src: Path, store: Any, rows: Counter[tuple[str, bool]], tmp: Path) -> None:
    """Write ``src``'s recording to ``tmp`` with its footer and check it (module docstring)."""
    try:
        _read(src).stream(store=store).write_rrd(
            tmp, application_id=store.application_id, recording_id=store.recording_id)
    except Exception as exc:  # Rerun's writer raises its own errors (a full disk among them)
        raise RecoveryError(f"recovering {str(src)!r}: writing the new file failed: {exc}") from None
    try:
        reader = _read(tmp)
        reader.store()  # loads the footer's manifest; raises without one
        written = _rows(reader.stream())
    except Exception as exc:
        raise RecoveryError(f"recovering {str(src)!r}: the rewritten file does not read back: "
                            f"{exc}") from None
    if written != rows:
        raise RecoveryError(f"recovering {str(src)!r}: the rewritten file holds "
                            f"{sum(written.values())} rows where it holds {sum(rows.values())}")
    verify_rrd(tmp, what=f"recovering {str(src)!r}")


def verify_rrd(path: Path, *, what: str) -> None:
    """``rerun rrd verify path`` (footer checks on), through the CLI that ships with the Rerun
    SDK; :class:`RecoveryError` with Rerun's own last line if it refuses the file."""
    out = subprocess.run([sys.executable, "-c", RERUN_CLI, "rrd", "verify", str(path)],
                         capture_output=True, text=True, env={**os.environ, "RUST_LOG": "error"})
    if out.returncode != 0:
        lines = (out.stderr or out.stdout).strip().splitlines() or [f"exit {out.returncode}"]
        raise RecoveryError(f"{what}: rerun rrd verify refuses the rewritten file: {lines[-1]}")
