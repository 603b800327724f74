"""What the study commands (``compare``, ``bench``) share for long runs: the checkpoint of a
study (its settings and the state the study function hands to ``save``) and the exit of a stopped
one."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ..workflows.checkpoint import save_checkpoint
from .signals import Stop


class StudySaver:
    """``save(state)`` for a study function: writes the checkpoint ``path`` (``None``: nothing),
    with the command's ``settings`` and what else the resumed command needs (``extra``)."""

    def __init__(self, path: Path | None, kind: str, settings: dict[str, Any],
                 extra: dict[str, Any] | None = None) -> None:
        self.path, self.kind, self.settings, self.extra = path, kind, settings, extra or {}
        self.saves = 0

    def __call__(self, state: dict[str, Any]) -> None:
        if self.path is not None:
            save_checkpoint(self.path, self.kind, self.settings, {**self.extra, **state})
            self.saves += 1

    def report(self) -> None:
        if self.path is not None and self.saves:
            print(f"wrote {self.path} (continue with --resume {self.path})")


def stopped(stop: Stop, what: str) -> int:
    """The exit of a study a signal stopped: a line on stderr, ``128 + signal``."""
    print(f"stopped by {stop.name} {what}", file=sys.stderr)
    return stop.exit_code

