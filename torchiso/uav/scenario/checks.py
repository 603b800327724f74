"""The field checks every part of a scenario shares: one-line :class:`ScenarioError` messages
``field: problem, got value`` (``docs/MODEL.md``, "Scenario", Validation).

The record validates its fields with them on construction, and the file reader checks each key
with them as it reads it, so that a value is refused under the name it has in the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ...core.messages import plain


class ScenarioError(ValueError):
    """Invalid scenario field; the message is one line naming the field and the value."""


def fail(name: str, problem: str, value: Any) -> ScenarioError:
    return ScenarioError(f"{name}: {problem}, got {plain(value)}")


def number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(name, "must be a number", value)
    v = float(value)
    if not math.isfinite(v):
        raise fail(name, "must be finite", value)
    return v


def integer(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise fail(name, "must be an integer", value)
    if value < minimum:
        raise fail(name, f"must be >= {minimum}", value)
    return int(value)


def vector(name: str, value: Any, length: int) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise fail(name, f"must be a list of {length} numbers", value)
    if len(value) != length:
        raise fail(name, f"must have {length} entries", value)
    return tuple(number(f"{name}[{i}]", v) for i, v in enumerate(value))


def table(name: str, value: Any, allowed: set[str]) -> Mapping[str, Any]:
    """``value`` as a table whose keys are all in ``allowed`` (``name`` empty: the top level)."""
    if not isinstance(value, Mapping):
        raise fail(name, "must be a table/object", value)
    unknown = sorted(set(value) - allowed)
    if unknown:
        prefix = f"{name}." if name else ""
        raise fail(
            f"{prefix}{unknown[0]}",
            f"unknown key (allowed: {', '.join(sorted(allowed))})",
            value[unknown[0]],
        )
    return value
