"""Writing a set of mission files all or nothing.

Everything goes to a temporary directory beside the target first, each file flushed and
synced; a new target directory is then renamed into place as a whole, and an existing one
receives each finished file by an atomic rename. A failure before that leaves the target as it
was and no temporary files. :func:`check_export_dir` is the check a command runs before any
work, so that a long run does not end on a directory it cannot write.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["check_export_dir", "write_files"]


def write_files(directory: str | os.PathLike, files: dict[str, str]) -> list[Path]:
    """Write ``{name: text}`` into ``directory`` (created if missing), all or nothing; the paths
    written, in the order of ``files``."""
    directory = Path(directory)
    parent = directory.parent if not directory.exists() else directory
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".torchiso-export-", dir=parent))
    try:
        for name, text in files.items():
            with open(tmp / name, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        if not directory.exists():
            os.rename(tmp, directory)  # the whole set appears at once
            tmp = None
        else:
            for name in files:
                os.replace(tmp / name, directory / name)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return [directory / name for name in files]


def check_export_dir(directory: str | os.PathLike) -> Path:
    """Fail before any work if ``directory`` cannot receive the mission files: one line naming it
    (``ValueError`` or ``PermissionError``)."""
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise ValueError(f"export directory {str(d)!r}: exists and is not a directory")
    probe = d
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"export directory {str(d)!r}: {str(probe)!r} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise PermissionError(f"export directory {str(d)!r}: {str(probe)!r} is not writable")
    return d
