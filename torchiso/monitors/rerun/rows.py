"""Which rows record a run: row makers, named by the caller or registered for a class of runs.

A row maker ``rows(recorder, run, **options)`` returns the :class:`~torchiso.core.hooks.Monitor`
that logs ``run`` (its ``on_attach`` logs what is static, ``on_generation`` a generation's rows).
``recorder.attach(run, rows=maker)`` names the maker; without ``rows=`` the maker registered for
the run's class, or for the nearest class it derives from (in method resolution order), is used.
The recorder registers :class:`~torchiso.monitors.rerun.optimizer.OptimizerRows` for every
optimizer; a package above the monitors registers the rows of its own runs (``torchiso.uav``: the
planner's plan rows), so the recorder knows none of them. A run is never asked for its rows by an
attribute name.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, TypeVar

if TYPE_CHECKING:
    from ...core.hooks import Monitor
    from .recorder import RerunRecorder

RunT = TypeVar("RunT", contravariant=True)


class RowMaker(Protocol[RunT]):
    """Makes the monitor that logs the rows of one run to ``recorder`` (``options`` are the
    maker's own, e.g. which run of a batch)."""

    def __call__(self, recorder: RerunRecorder, run: RunT, /, **options: Any) -> Monitor: ...


_MAKERS: dict[type, RowMaker[Any]] = {}


def register_rows(run_type: type[RunT], rows: RowMaker[RunT]) -> None:
    """Record runs of ``run_type`` (and of the classes derived from it) with ``rows`` when
    ``recorder.attach(run)`` names no maker. A later registration for the same class replaces
    the earlier one."""
    if not isinstance(run_type, type):
        raise TypeError(f"run_type must be a class, got {run_type!r}")
    if not callable(rows):
        raise TypeError(f"rows must be a row maker (a callable), got {rows!r}")
    _MAKERS[run_type] = rows


def registered_rows(run_type: type) -> RowMaker[Any] | None:
    """The maker registered for ``run_type`` or the nearest class it derives from (``None``)."""
    for cls in run_type.__mro__:
        if cls in _MAKERS:
            return _MAKERS[cls]
    return None
