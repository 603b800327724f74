"""One-line error messages: how a value is shown in them, and a location prefix given once.

A message reads ``field: problem, got value``. The value is shown as the user wrote it: a numpy or
torch scalar as the plain Python number it holds (``91.0``, not ``np.float64(91.0)``), an array as
a list, and anything very long cut to :data:`MAX_VALUE_CHARS` characters, so that a 10 000-vertex
polygon does not become a 200 kB line. :func:`number` and :func:`vector` check a field and
word its refusal that way, raising the caller's error class.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

__all__ = ["MAX_VALUE_CHARS", "fail", "number", "plain", "prefixed", "vector"]

#: The longest value shown in a message; longer ones end in ``...``.
MAX_VALUE_CHARS = 200


def _python(value: Any) -> Any:
    """``value`` with numpy/torch scalars and arrays replaced by Python numbers and lists."""
    if isinstance(value, (np.generic, np.ndarray, torch.Tensor)):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        items = [_python(v) for v in value]
        return items if isinstance(value, list) else tuple(items)
    if isinstance(value, dict):
        return {k: _python(v) for k, v in value.items()}
    return value


def plain(value: Any) -> str:
    """``repr`` of ``value`` as plain Python data, on one line, at most :data:`MAX_VALUE_CHARS`."""
    text = " ".join(repr(_python(value)).split())
    return text if len(text) <= MAX_VALUE_CHARS else text[: MAX_VALUE_CHARS - 3] + "..."


def prefixed(where: str, message: object) -> str:
    """``"where: message"``, unless ``message`` already starts with ``where`` (a nested check that
    named the same field): each location appears once."""
    text = str(message)
    if not where or text == where or text.startswith(tuple(f"{where}{c}" for c in ":.[")):
        return text
    return f"{where}: {text}"


def fail(error: type[ValueError], name: str, problem: str, value: Any) -> ValueError:
    """``error("name: problem, got value")``, the value shown by :func:`plain`."""
    return error(f"{name}: {problem}, got {plain(value)}")


def number(name: str, value: Any, error: type[ValueError] = ValueError) -> float:
    """``value`` as a finite float; a bool, a non-number or a non-finite one raises ``error``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(error, name, "must be a number", value)
    v = float(value)
    if not math.isfinite(v):
        raise fail(error, name, "must be finite", value)
    return v


def vector(name: str, value: Any, length: int, error: type[ValueError] = ValueError) -> tuple[float, ...]:
    """``value`` as ``length`` finite floats, each checked under ``name[i]``."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise fail(error, name, f"must be a list of {length} numbers", value)
    if len(value) != length:
        raise fail(error, name, f"must have {length} entries", value)
    return tuple(number(f"{name}[{i}]", v, error) for i, v in enumerate(value))
