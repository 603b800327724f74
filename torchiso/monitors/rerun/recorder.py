"""Rerun recordings of runs, one ``.rrd`` file per recording: :class:`RerunRecorder`.

A recording has two timelines, ``generation`` (a sequence) and ``elapsed`` (seconds since the start
of the run), and logs what the row producers attached to it give: any optimizer
(:meth:`RerunRecorder.attach`, or ``callback=recorder.hook()`` for :func:`torchiso.minimize`:
:class:`~torchiso.monitors.rerun.optimizer.OptimizerRows`); a run with rows of its own, named by
``recorder.attach(run, rows=maker)`` or registered for its class (:mod:`.rows`); and studies'
mean convergence curves (:meth:`RerunRecorder.log_curves`, under ``/curves/<name>``). Everything
under ``/world`` is shown in kilometres with the height multiplied by ``vertical_exaggeration``
(:meth:`RerunRecorder.to_display`). The file is streamed to ``<path>.partial`` and moved into
place when the recorder closes (:mod:`.stream`; after a hard kill, :mod:`.recover`).

Key choice: rows come from producers chosen by the caller or by class, never looked up by name.
The producers, the display transform, a usage example and the crash safety: docs/MODEL.md,
"Rerun recordings".
"""

from __future__ import annotations

import atexit
import math
import os
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..._version import __version__
from ...core.optimizer import Optimizer
from .optimizer import OptimizerRows, ParamsFn
from .rows import RowMaker, register_rows, registered_rows
from .stream import (
    Columns,
    check_recording_path,
    close_stream,
    color,
    lock_partial,
    partial_path,
    property_value,
    rerun_module,
    to_numpy,
)

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from ...core.hooks import Handle, Monitor


class RerunRecorder:
    """Record runs (optimizers, the planner) and studies to a Rerun ``.rrd`` file.

    Args:
        path: the ``.rrd`` file; its directory must exist and be writable (checked here).
        every: log every ``every``-th generation (the first and the last are always logged).
        population_sample: population paths per UAV drawn in planning recordings (0: none).
        application_id: Rerun application id (recordings with the same id share viewer layouts).
        recording_name: name shown by the viewer.
        properties: extra recording properties (``str -> scalar/str/list``), logged once.
        vertical_exaggeration: height factor of the display transform (see the module docs).
        sync: flush after every logged generation, so a hard kill loses nothing already logged
            (bigger files: one chunk per entity and generation).
        blueprint: send the default layout (:meth:`blueprint`) on close.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        every: int = 1,
        population_sample: int = 16,
        application_id: str = "torchiso",
        recording_name: str | None = None,
        properties: Mapping[str, Any] | None = None,
        vertical_exaggeration: float = 50.0,
        sync: bool = False,
        blueprint: bool = True,
    ) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every must be a positive integer, got {every!r}")
        if (isinstance(population_sample, bool) or not isinstance(population_sample, int)
                or population_sample < 0):
            raise ValueError(f"population_sample must be an integer >= 0, got {population_sample!r}")
        if not (isinstance(vertical_exaggeration, (int, float)) and math.isfinite(vertical_exaggeration)
                and vertical_exaggeration > 0):
            raise ValueError(
                f"vertical_exaggeration must be a positive number, got {vertical_exaggeration!r}")
        self.path = check_recording_path(path)
        self.partial = partial_path(self.path)
        self.every = every
        self.population_sample = population_sample
        self.vertical_exaggeration = float(vertical_exaggeration)
        self.sync = sync
        self._send_blueprint = blueprint

        rr = rerun_module()
        self.rr = rr
        # taken on the probe check_recording_path wrote, before Rerun opens (and truncates) it
        lock = lock_partial(self.partial)
        self.stream: rr.RecordingStream = rr.RecordingStream(application_id)
        self.stream.save(self.partial)
        self.kinds: set[str] = set()
        self._curve_names: list[str] = []
        self._styled: dict[str, tuple[str, ...]] = {}
        self._extensions: dict[str, Any] = {}
        self._attach_count = 0
        self.columns = Columns(self.stream, rr, np.array(
            [1e-3, 1e-3, 1e-3 * self.vertical_exaggeration]))
        self._finalizer = weakref.finalize(
            self, close_stream, self.stream, self.partial, self.path, self._final_blueprint_ref(),
            self.columns, lock)
        self._finalizer.atexit = False
        # Registered after ``import rerun`` registered its shutdown, so it runs before it at exit.
        atexit.register(self._finalizer)

        if recording_name is not None:
            self.stream.send_recording_name(recording_name)
        self.set_property("torchiso", {"version": __version__, "rerun_version": rr.__version__})
        self.set_property("display", {
            "units": "km", "horizontal_scale": 1e-3,
            "vertical_scale": 1e-3 * self.vertical_exaggeration,
            "vertical_exaggeration": self.vertical_exaggeration})
        if properties:
            self.set_property("user", dict(properties))

    # --- lifecycle ------------------------------------------------------------------------
    def _final_blueprint_ref(self) -> Callable[[], Any]:
        ref = weakref.ref(self)

        def build() -> Any:
            me = ref()
            return None if me is None or not me._send_blueprint else me.blueprint()

        return build

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def close(self) -> None:
        """Send the layout, flush, finish the file and move it to ``path``. Idempotent."""
        if self._finalizer.alive:
            atexit.unregister(self._finalizer)
            self._finalizer()

    def flush(self) -> None:
        """Write everything logged so far to ``<path>.partial``."""
        self.check_open()
        self.columns.send()
        self.stream.flush()

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def check_open(self) -> None:
        if self.closed:
            raise RuntimeError(f"recorder for {str(self.path)!r} is closed")

    # --- what row producers use -------------------------------------------------------------
    def set_property(self, name: str, values: Mapping[str, Any]) -> None:
        """A recording property ``name`` with fields ``values`` (numbers, strings, lists)."""
        clean = {str(k): property_value(v) for k, v in values.items()}
        self.stream.send_property(name, self.rr.AnyValues(**clean))

    def style(self, entity: str, names: Sequence[str], colors: Sequence[Sequence[int]],
               widths: Sequence[float] | None = None) -> None:
        """Static series names/colours of ``entity``, once; the names must not change later."""
        names = tuple(names)
        known = self._styled.get(entity)
        if known is not None:
            if known != names:
                raise ValueError(f"series of {entity} changed from {list(known)} to {list(names)}")
            return
        self._styled[entity] = names
        self.stream.log(entity, self.rr.SeriesLines(names=list(names), colors=colors, widths=widths),
                        static=True)

    def set_time(self, generation: int, elapsed_s: float) -> None:
        self.stream.set_time("generation", sequence=int(generation))
        self.stream.set_time("elapsed", duration=float(elapsed_s))

    def should_log(self, generation: int, last: bool) -> bool:
        """Whether ``generation`` is logged: every ``every``-th, the first and the ``last``
        (the rule every row producer follows)."""
        return last or generation == 1 or generation % self.every == 0

    def event(self, text: str, level: str = "INFO") -> None:
        self.stream.log("events", self.rr.TextLog(text, level=level))

    # --- attaching runs -----------------------------------------------------------------------
    def extension(self, name: str, factory: Callable[[RerunRecorder], Any]) -> Any:
        """The recorder's extension ``name`` (e.g. the UAV planning scene), made by
        ``factory(recorder)`` on first use. An extension with a ``layout()`` method contributes a
        tab to :meth:`blueprint`."""
        if name not in self._extensions:
            self._extensions[name] = factory(self)
        return self._extensions[name]

    def attach(self, run: Any, /, *, rows: RowMaker[Any] | None = None, **options: Any) -> Handle:
        """Record ``run`` after every ``every``-th generation (:meth:`should_log`); returns the
        handle of its monitor (``remove()`` detaches it).

        ``rows`` makes the monitor, ``rows(recorder, run, **options)`` (:mod:`.rows`), e.g.
        :class:`torchiso.uav.recording.PlanRows` for the co-evolution planner (option ``run``:
        which run of a batch). Without it, the maker registered for the run's class is used; for
        an optimizer :class:`~torchiso.monitors.rerun.optimizer.OptimizerRows`:
        ``/fitness/<prefix>`` the best fitness of each batch entry, ``/params/<prefix>`` the
        parameters the algorithm publishes (``dynamic_params()``, the values the next move uses)
        and ``params_fn(optimizer)``, ``/events`` a line when the overall best improves,
        properties ``<prefix>.run`` and ``<prefix>.params``. ``prefix`` defaults to the
        algorithm's name (numbered when several optimizers are attached).
        """
        self.check_open()
        if rows is None:
            rows = registered_rows(type(run))
            if rows is None:
                raise TypeError(f"no rows are registered for a {type(run).__name__}: name them, "
                                f"recorder.attach(run, rows=...)")
        return run.attach(rows(self, run, **options))

    def _optimizer_rows(self, name: str, prefix: str | None, params_fn: ParamsFn | None,
                        start: float | None = None) -> OptimizerRows:
        self._attach_count += 1
        if prefix is None:
            prefix = name if self._attach_count == 1 else f"{name}{self._attach_count}"
        self.kinds.add("optimizer")
        return OptimizerRows(self, prefix, params_fn, start=start)

    # Monitor protocol: ``run.attach(recorder)`` records the run as :meth:`attach` does
    def on_attach(self, run: Any) -> None:
        raise TypeError("attach a run with recorder.attach(run) (it returns the handle)")

    def on_generation(self, run: Any) -> None:  # pragma: no cover - on_attach refuses
        pass

    def hook(self, *, prefix: str | None = None,
             params_fn: ParamsFn | None = None) -> Callable[[Optimizer], None]:
        """A generation callback for :func:`torchiso.minimize` (``callback=recorder.hook()``).

        It attaches to the optimizer that first calls it, as :meth:`attach` does, and logs that
        generation; ``elapsed`` counts from the creation of the callback.
        """
        self.check_open()
        start = time.perf_counter()
        rows: list[OptimizerRows] = []

        def callback(optimizer: Optimizer) -> None:
            if not rows:
                rows.append(self._optimizer_rows(optimizer.name, prefix, params_fn, start=start))
                rows[0].on_attach(optimizer)
            elif rows[0].optimizer_id != id(optimizer):
                raise RuntimeError("a recorder hook() callback serves one optimizer; make one per run")
            rows[0].on_generation(optimizer)

        return callback

    # --- display ------------------------------------------------------------------------------
    def to_display(self, points_m: Any) -> np.ndarray:
        """Display coordinates (km, height exaggerated) of points ``(..., 3)`` in metres."""
        p = to_numpy(points_m)
        if p.shape[-1] != 3:
            raise ValueError(f"points must have a last dimension of 3 (x, y, z in m), got {p.shape}")
        scale = np.array([1e-3, 1e-3, 1e-3 * self.vertical_exaggeration])
        return (p * scale).astype(np.float32)

    def log_curves(self, name: str, curves: Mapping[str, Any], *, runs: bool = False,
                   log10: bool = False) -> None:
        """Log convergence curves ``label -> (iters,)`` or ``(runs, iters)`` on ``generation``.

        Under ``/curves/<name>/<label>`` the mean over runs (one series per label); with ``runs``
        every run under ``/curves/<name>/<label>/runs`` (faint). ``log10`` logs ``log10`` of the
        values (floored at ``1e-300``), the usual scale of convergence plots.
        """
        self.check_open()
        rr = self.rr
        base = f"curves/{rr.escape_entity_path_part(str(name))}"
        if name not in self._curve_names:
            self._curve_names.append(str(name))
        self.kinds.add("curves")
        for i, (label, values) in enumerate(curves.items()):
            v = to_numpy(values)
            if v.ndim == 1:
                v = v[None]
            if v.ndim != 2 or v.shape[1] == 0:
                raise ValueError(f"curve {label!r} must have shape (iters,) or (runs, iters), got {v.shape}")
            if log10:
                v = np.log10(np.maximum(v, 1e-300))
            suffix = " (log10)" if log10 else ""
            entity = f"{base}/{rr.escape_entity_path_part(str(label))}"
            gens = rr.TimeColumn("generation", sequence=np.arange(1, v.shape[1] + 1))
            self.style(entity, [f"{label} mean{suffix}"], [color(i)], widths=[2.5])
            self.stream.send_columns(entity, indexes=[gens], columns=rr.Scalars.columns(
                scalars=v.mean(axis=0)))
            if runs and v.shape[0] > 1:
                r = v.shape[0]
                self.style(f"{entity}/runs", [f"{label} run {k + 1}" for k in range(r)],
                            [color(i, 70)] * r, widths=[0.75] * r)
                self.stream.send_columns(f"{entity}/runs", indexes=[gens],
                                         columns=rr.Scalars.columns(scalars=v.T))

    # --- layout -------------------------------------------------------------------------------
    def blueprint(self) -> rrb.Blueprint:
        """The default layout for what has been logged: the tabs of the extensions (the planning
        scene with its cost, term and parameter series and the text log); best fitness,
        parameters and events (optimizer runs); one tab of curves per study."""
        import rerun.blueprint as rrb

        tabs: list[Any] = [ext.layout() for ext in self._extensions.values()
                           if callable(getattr(ext, "layout", None))]
        tabs = [t for t in tabs if t is not None]
        if "optimizer" in self.kinds:
            tabs.append(rrb.Vertical(
                rrb.TimeSeriesView(origin="/fitness", name="Best fitness"),
                rrb.Horizontal(rrb.TimeSeriesView(origin="/params", name="Parameters"),
                               rrb.TextLogView(origin="/events", name="Events")),
                row_shares=[2, 1], name="Optimizer"))
        for n in self._curve_names:
            tabs.append(rrb.TimeSeriesView(origin=f"/curves/{self.rr.escape_entity_path_part(n)}",
                                           name=f"Convergence: {n}"))
        if not tabs:
            tabs.append(rrb.TextLogView(origin="/events", name="Events"))
        root = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs)
        return rrb.Blueprint(root, rrb.TimePanel(timeline="generation"), collapse_panels=False)

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"RerunRecorder({str(self.path)!r}, every={self.every}, {state})"


def optimizer_rows(recorder: RerunRecorder, optimizer: Optimizer, /, *, prefix: str | None = None,
                   params_fn: ParamsFn | None = None, **unexpected: Any) -> Monitor:
    """The rows of any optimizer (see :meth:`RerunRecorder.attach`)."""
    if unexpected:
        raise TypeError(f"unexpected options for an optimizer: {', '.join(unexpected)}")
    return recorder._optimizer_rows(optimizer.name, prefix, params_fn)


register_rows(Optimizer, optimizer_rows)
