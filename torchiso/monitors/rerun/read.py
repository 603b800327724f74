"""Reading Rerun recordings back: temporal rows, static values, recording properties and the values
of a timeline (the generations a recording holds).

Through Rerun's own reader (``rerun.chunk.RrdReader``), so what is checked is what a viewer reads;
files with or without the RRD footer (a ``.partial`` left by a hard kill) are read alike.
"""

from __future__ import annotations

import os
import re
from typing import Any

import numpy as np

from .stream import rerun_module


def _unescape(entity_path: str) -> str:
    """An entity path without Rerun's escapes (``/curves/f1\\ sphere`` -> ``/curves/f1 sphere``)."""
    return re.sub(r"\\(.)", r"\1", entity_path)


def read_rows(path: str | os.PathLike[str], entity: str, component: str, *,
              timeline: str = "generation") -> tuple[np.ndarray, list[Any]]:
    """The temporal rows of ``component`` (e.g. ``"Scalars:scalars"``) of ``entity`` (unescaped,
    e.g. ``"curves/f1 sphere/ISO"``) in an ``.rrd`` file, sorted on ``timeline``:
    ``(times (rows,), values)`` with one value list per row (durations in nanoseconds).

    Reads files with or without the RRD footer (a ``.partial`` file left by a hard kill too).
    """
    rr = rerun_module()
    entity = "/" + entity.strip("/")
    times: list[Any] = []
    values: list[Any] = []
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if _unescape(chunk.entity_path) != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if component not in names or timeline not in names:
            continue
        t = batch.column(timeline)
        if str(t.type).startswith("duration"):
            t = t.cast("int64")
        times += t.to_pylist()
        values += batch.column(component).to_pylist()
    order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
    return np.asarray(times, dtype=np.int64)[order], [values[i] for i in order]


def read_static(path: str | os.PathLike[str], entity: str, component: str) -> Any:
    """The latest static value of ``component`` of ``entity`` (``None`` if never logged)."""
    rr = rerun_module()
    entity = "/" + entity.strip("/")
    found = None
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if _unescape(chunk.entity_path) == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                found = batch.column(component).to_pylist()[-1]
    return found


def read_properties(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Recording properties ``name -> {field: value}`` of an ``.rrd`` file (single values unwrapped)."""
    rr = rerun_module()
    props: dict[str, dict[str, Any]] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        ep = _unescape(chunk.entity_path)
        if not ep.startswith("/__properties/"):
            continue
        batch = chunk.to_record_batch()
        fields = props.setdefault(ep[len("/__properties/"):], {})
        for name in batch.schema.names:
            if name.startswith("rerun."):
                continue
            v = batch.column(name).to_pylist()[-1]
            fields[name] = v[0] if isinstance(v, list) and len(v) == 1 else v
    return props


def timeline_values(path: str | os.PathLike[str], timeline: str = "generation") -> np.ndarray:
    """The distinct values (sorted) of ``timeline`` over every temporal row of an ``.rrd`` file,
    e.g. the generations a recording holds (durations in nanoseconds)."""
    rr = rerun_module()
    seen: list[np.ndarray] = []
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if chunk.is_static or timeline not in chunk.timeline_names:
            continue
        t = chunk.to_record_batch().column(timeline)
        if str(t.type).startswith("duration"):
            t = t.cast("int64")
        seen.append(np.asarray(t.to_numpy(zero_copy_only=False), dtype=np.int64))
    return np.unique(np.concatenate(seen)) if seen else np.zeros(0, dtype=np.int64)
