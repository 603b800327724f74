"""One hook mechanism for everything that runs generations, and the monitor protocol.

:class:`Hooks` is an ordered set of callables with removable handles (``torch.utils.hooks``).
:class:`Observable` gives a run (an optimizer, the co-evolution planner, any future workflow)
``register_generation_hook(fn)`` and ``attach(monitor)``; both return a handle whose ``remove()``
detaches what was added.

A :class:`Monitor` watches a run: ``on_attach(run)`` once, ``on_generation(run)`` after every
completed generation. Progress bars, the Rerun recorder and any future logger implement it.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from torch.utils.hooks import RemovableHandle

Hook = Callable[[Any], None]


class Handle(RemovableHandle):
    """A removable handle; calling it removes it too (the planner's hooks returned a function)."""

    def __call__(self) -> None:
        warnings.warn("calling a hook handle is deprecated; use handle.remove()", DeprecationWarning,
                      stacklevel=2)
        self.remove()


class Hooks:
    """Callables run in registration order; :meth:`register` returns a :class:`Handle`."""

    def __init__(self) -> None:
        self._hooks: OrderedDict[int, Hook] = OrderedDict()

    def register(self, hook: Hook) -> Handle:
        if not callable(hook):
            raise TypeError(f"hook must be callable, got {hook!r}")
        handle = Handle(self._hooks)
        self._hooks[handle.id] = hook
        return handle

    def __call__(self, *args: Any) -> None:
        # a copy: a hook may remove itself (or others) while they run
        for hook in list(self._hooks.values()):
            hook(*args)

    def __len__(self) -> int:
        return len(self._hooks)


@runtime_checkable
class Monitor(Protocol):
    """What watches a run: told once when attached, then after every completed generation."""

    def on_attach(self, run: Any) -> None: ...

    def on_generation(self, run: Any) -> None: ...


class Observable:
    """A run with generation hooks and monitors (mixed into the optimizer and the planner)."""

    def _init_hooks(self) -> None:
        self._generation_hooks = Hooks()

    def register_generation_hook(self, hook: Hook) -> Handle:
        """Call ``hook(run)`` after every completed generation; returns a handle whose
        ``remove()`` detaches it."""
        return self._generation_hooks.register(hook)

    def attach(self, monitor: Monitor) -> Handle:
        """Attach a :class:`Monitor`: ``on_attach(run)`` now, ``on_generation(run)`` after every
        generation; returns the handle of its generation hook."""
        if not isinstance(monitor, Monitor):
            raise TypeError(f"a monitor needs on_attach and on_generation, got {monitor!r}")
        monitor.on_attach(self)
        return self._generation_hooks.register(monitor.on_generation)

    def _run_generation_hooks(self) -> None:
        self._generation_hooks(self)
