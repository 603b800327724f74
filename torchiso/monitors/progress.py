"""Progress bars on stderr (tqdm) as a :class:`~torchiso.core.hooks.Monitor`.

One bar may follow several runs (a study): give ``total`` and attach it to each. The status text
(the current best) is read at the first generation and then at most once every
:data:`STATUS_EVERY_S` seconds: each read is a device-to-host copy, and for a planner an
evaluation of the representatives' history, which it otherwise batches over many generations
(case 3's default plan, under half a second, reads it once).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

STATUS_EVERY_S = 0.5


class ProgressBar:
    """A tqdm bar that advances by one per generation of every run it is attached to.

    Args:
        desc: the bar's label.
        status: ``status(run) -> str``, shown beside the bar (e.g. the current best).
        total: generations in all; default the ``iters`` of the first run attached.
    """

    def __init__(self, desc: str, status: Callable[[Any], str] | None = None,
                 total: int | None = None) -> None:
        self.desc = desc
        self.status = status
        self.total = total
        self.bar: Any = None
        self._status_at = -float("inf")  # time.monotonic() of the last status read

    def on_attach(self, run: Any) -> None:
        if self.bar is None:
            from tqdm.auto import tqdm

            total, initial = self.total, 0
            if total is None:  # one run: a resumed one starts where it was
                total, initial = getattr(run, "iters", None), getattr(run, "generation", 0)
            self.bar = tqdm(total=total, initial=initial, desc=self.desc, unit="gen", leave=False)

    def on_generation(self, run: Any) -> None:
        self.bar.update(1)
        if self.status is None:
            return
        now = time.monotonic()
        if run.generation == 1 or now - self._status_at >= STATUS_EVERY_S:
            self._status_at = now
            self.bar.set_postfix_str(self.status(run))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
