"""The JSON text of the mission files that are JSON (QGroundControl's plan, GeoJSON): two-space
indent, ``allow_nan=False`` (a NaN is a bug, never a value in the file), a final newline."""

from __future__ import annotations

import json
from typing import Any

__all__ = ["dump_json"]


def dump_json(obj: Any) -> str:
    """``obj`` as the mission files' JSON text."""
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"
