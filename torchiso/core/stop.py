"""A stop request that the loops read: :class:`StopFlag`.

Anything may ask a run to stop (a signal handler, a hook, another thread, a notebook cell) with
``flag.request(reason)``; the loops that run generations (:func:`~torchiso.workflows.minimize.minimize`,
the co-evolution loop of :mod:`torchiso.workflows.coevolution`, the studies) read
``flag.requested`` after every completed generation, after its hooks, and end there with the
result so far. Nothing is raised, so a hook or a monitor never sees the stop as an error, and the
generation in progress is never cut.

The first request is kept (its ``reason``); later ones change nothing. A request is one attribute
store, which the interpreter makes atomic: safe from any thread and from a signal handler, which
must not take a lock the interrupted code may hold.
"""

from __future__ import annotations


class StopFlag:
    """A one-way switch: :meth:`request` sets it, :attr:`requested` reads it."""

    __slots__ = ("_reason",)

    def __init__(self) -> None:
        self._reason: str | None = None

    def request(self, reason: str = "stop requested") -> None:
        """Ask the run to stop after the running generation; the first ``reason`` is kept."""
        if self._reason is None:
            self._reason = str(reason)

    @property
    def requested(self) -> bool:
        return self._reason is not None

    @property
    def reason(self) -> str | None:
        """Why the first request came (``None`` before any)."""
        return self._reason

    def __repr__(self) -> str:
        return f"StopFlag({'requested: ' + self._reason if self._reason else 'not requested'})"


__all__ = ["StopFlag"]
