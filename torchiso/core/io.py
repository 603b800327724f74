"""Result files: written atomically, so an interrupted run never leaves half a file behind."""

from __future__ import annotations

import json
import os
import secrets
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO


def check_writable(path: str | os.PathLike, what: str = "output file", *,
                   probe: str | os.PathLike | None = None) -> Path:
    """Fail before any work if ``path`` cannot be written; one line naming the path
    (``ValueError``, or an ``OSError`` subclass for a missing directory or permissions).

    ``probe``: a file to create now (empty) as a real test of the directory, which catches what
    permission bits do not tell (a read-only mount, a quota): the recorder's ``.partial`` stream."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{what} {str(p)!r}: it is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise FileNotFoundError(f"{what} {str(p)!r}: directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise ValueError(f"{what} {str(p)!r}: {str(parent)!r} is not a directory")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise PermissionError(f"{what} {str(p)!r} is not writable")
    if probe is not None:
        try:
            with open(probe, "wb"):
                pass
        except OSError as e:
            raise OSError(e.errno, f"{what} {str(p)!r}: {e.strerror}") from None
    return p


def write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> None:
    """Write a file through ``write(fh)`` into a temporary file beside ``path``, flushed to disk,
    then renamed into place: ``path`` holds the old file or the whole new one, never a part,
    whatever stops the process (an exception, a signal, ``kill -9``, a power cut).

    Where the system allows it (Linux's ``O_TMPFILE``), the file has no name while it is written,
    so a process killed mid-write leaves nothing behind; it is given a name only for the instant
    between its link and its rename."""
    p = Path(path)
    directory = p.parent if str(p.parent) else Path(".")
    fd = _open_unnamed(directory)
    if fd is None:
        def by_path(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                write(fh)

        write_path_atomic(path, by_path)
        return
    with os.fdopen(fd, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
        dir_fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            tmp = _link_beside(fh.fileno(), p.name, dir_fd)
            try:
                os.replace(tmp, p.name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
            except BaseException:
                os.unlink(tmp, dir_fd=dir_fd)
                raise
            try:
                os.fsync(dir_fd)
            except OSError:
                pass
        finally:
            os.close(dir_fd)


def write_path_atomic(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """:func:`write_atomic` for writers that take a file name (``write(tmp)`` writes the whole
    file ``tmp``, beside ``path``, and may check it; an exception leaves ``path`` untouched and
    removes ``tmp``)."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent or ".")
    try:
        # mkstemp creates 0600; give the file the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.close(fd)
        write(Path(tmp))
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_directory(p.parent if str(p.parent) else Path("."))


def _open_unnamed(directory: Path) -> int | None:
    """A writable file without a name in ``directory`` (Linux ``O_TMPFILE``, created with the
    permissions a plain ``open()`` gives), or None where the system or file system has none or
    ``/proc`` cannot name it for the link."""
    flag = getattr(os, "O_TMPFILE", None)
    if flag is None or os.link not in os.supports_dir_fd:
        return None
    try:
        fd = os.open(directory, flag | os.O_WRONLY | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError:  # EOPNOTSUPP, EISDIR or EINVAL: the file system has no unnamed files
        return None
    if not os.path.exists(f"/proc/self/fd/{fd}"):
        os.close(fd)
        return None
    return fd


def _link_beside(fd: int, name: str, dir_fd: int) -> str:
    """Give the unnamed file ``fd`` a fresh hidden name beside ``name`` in ``dir_fd``; returns it.
    (A directory descriptor makes Python call ``linkat`` and follow ``/proc``'s link to the file;
    plain ``link`` would try to link the symbolic link itself.)"""
    while True:
        tmp = f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            os.link(f"/proc/self/fd/{fd}", tmp, dst_dir_fd=dir_fd, follow_symlinks=True)
            return tmp
        except FileExistsError:
            continue


def _fsync_directory(directory: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as JSON atomically (:func:`write_atomic`)."""
    def write(fh: BinaryIO) -> None:
        fh.write(json.dumps(data, indent=1, allow_nan=True).encode("utf-8") + b"\n")

    write_atomic(path, write)
