"""Stopping a command cleanly: SIGINT (Ctrl-C) and SIGTERM (``kill``, Slurm, Kubernetes, systemd)
are one and the same request.

The first signal asks the run to stop at the end of the running generation: it sets the run's
:class:`~torchiso.core.stop.StopFlag` (:attr:`Stop.flag`), which the loops read after every
generation and its hooks (so the recorder and the checkpoint have seen it); ``Planner.run`` then
returns what was found marked interrupted. The command writes its checkpoint, its result and its
recording, and exits with ``128 + signal``, the shell's convention (130 for SIGINT, 143 for
SIGTERM): a job scheduler sees the run was stopped.

A second signal stops at once: :class:`Abort` (not a ``KeyboardInterrupt``, so nothing mistakes it
for the first) unwinds the command; the files already written stay whole because every one of
them is written atomically, and a recording is closed with its footer, because its close runs in
:meth:`Stop.shielded` (a signal there waits until the footer is written).

Handlers are installed only in the main thread (Python delivers signals there), never over a
signal the parent set to be ignored (``nohup``, background jobs), and the previous handlers are
restored on exit. One module for ``plan``, ``compare`` and ``bench``.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

from ..core.stop import StopFlag

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Abort(BaseException):
    """A second signal: stop at once."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class Stop:
    """What the signal handlers share with the run (see the module docstring): the first signal
    requests ``flag`` (default a new :class:`~torchiso.core.stop.StopFlag`)."""

    def __init__(self, flag: StopFlag | None = None) -> None:
        self.flag = StopFlag() if flag is None else flag
        self.signum: int | None = None
        self._shield = 0
        self._deferred: int | None = None

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def exit_code(self) -> int:
        """``128 + signal`` once a signal came, else 0."""
        return 0 if self.signum is None else 128 + self.signum

    @property
    def name(self) -> str:
        return "" if self.signum is None else signal.Signals(self.signum).name

    def handle(self, signum: int, frame: Any) -> None:
        first = self.signum is None
        self.signum = signum
        if first:
            self.flag.request(signal.Signals(signum).name)
            return
        if self._shield:
            self._deferred = signum
            return
        raise Abort(signum)

    @contextlib.contextmanager
    def shielded(self) -> Iterator[None]:
        """A section a second signal does not cut (closing a recording); it stops right after."""
        self._shield += 1
        try:
            yield
        finally:
            self._shield -= 1
            if not self._shield and self._deferred is not None:
                signum, self._deferred = self._deferred, None
                raise Abort(signum)


@contextlib.contextmanager
def stopping(flag: StopFlag | None = None) -> Iterator[Stop]:
    """Route SIGINT and SIGTERM to a :class:`Stop` of ``flag`` (the run's) while the block runs."""
    stop = Stop(flag)
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in SIGNALS:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, stop.handle)
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
