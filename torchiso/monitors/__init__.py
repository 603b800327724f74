"""Monitors: what watches a run (an optimizer, the planner) through the
:class:`~torchiso.core.hooks.Monitor` protocol. Progress bars here; Rerun recordings in
:mod:`torchiso.monitors.rerun` (imported only when used: ``import torchiso`` never imports rerun)."""

from .progress import ProgressBar

__all__ = ["ProgressBar"]
