"""Old module paths, kept importable for one release with a ``DeprecationWarning``.

``import torchiso.iso`` (and the rest of :data:`MOVED`, the flat 0.1 layout) loads the module's new
home and registers it under the old name too. A 0.2 module that was split into several
(:data:`SPLIT`) becomes a stand-in module whose names are looked up in its new homes, in order.
A name that moved out of a 0.2 module that stays (:data:`MOVED_NAMES`) is found by that module's
``__getattr__`` through :func:`moved_name`. The warning names the new path. The old names are
aliases of the new objects, so they cannot drift apart; the one exception is the 0.1 recorder
(:func:`recorder_01`), whose planning methods forward to their new homes.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from collections.abc import Callable
from functools import cache
from types import ModuleType
from typing import Any

#: old module -> its new home (removed in 0.3).
MOVED: dict[str, str] = {
    "torchiso.bounds": "torchiso.core.box",
    "torchiso.random": "torchiso.core.random",
    "torchiso.optimizer": "torchiso.core.optimizer",
    "torchiso.compiled": "torchiso.core.compile",
    "torchiso.io": "torchiso.core.io",
    "torchiso.operators": "torchiso.algorithms.operators",
    "torchiso.iso": "torchiso.algorithms.sheep.iso",
    "torchiso.so": "torchiso.algorithms.sheep.so",
    "torchiso.gwo": "torchiso.algorithms.wolves.gwo",
    "torchiso.igwo": "torchiso.algorithms.wolves.igwo",
    "torchiso.cgwo": "torchiso.algorithms.wolves.cgwo",
    "torchiso.chaos": "torchiso.algorithms.wolves.chaos",
    "torchiso.pso": "torchiso.algorithms.swarm.pso",
    "torchiso.de": "torchiso.algorithms.evolution.de",
    "torchiso.benchmarks": "torchiso.problems.benchmarks",
    "torchiso.minimize": "torchiso.workflows.minimize",
    "torchiso.progress": "torchiso.monitors.progress",
    "torchiso.bench": "torchiso.studies.table3",
    "torchiso.compare": "torchiso.studies.comparison",
    "torchiso.stats": "torchiso.studies.stats",
    "torchiso.recording": "torchiso.uav.recording",
}


@cache
def recorder_01() -> dict[str, object]:
    """``torchiso.recording.RerunRecorder`` (also ``PlanRecorder``) of 0.1: the recorder with the
    planning methods it had, now ``scene(recorder).log_scene``, ``scene(recorder).log_plan_generation``
    and ``recorder.attach(planner, rows=PlanRows)`` (:mod:`torchiso.uav.recording`). Made when
    the old module is first imported, as the package is then whole."""
    from .monitors.rerun import RerunRecorder
    from .uav.planner import Planner
    from .uav.recording import PlanRows, scene

    class OldRecorder(RerunRecorder):
        def log_scene(self, *args: Any, **kwargs: Any) -> None:
            scene(self).log_scene(*args, **kwargs)

        def log_plan_generation(self, *args: Any, **kwargs: Any) -> bool:
            return scene(self).log_plan_generation(*args, **kwargs)

        def attach_planner(self, planner: Planner, *, run: int = 0) -> Any:
            return self.attach(planner, rows=PlanRows, run=run)

    OldRecorder.__name__ = OldRecorder.__qualname__ = "RerunRecorder"
    return {"RerunRecorder": OldRecorder, "PlanRecorder": OldRecorder}


#: a 0.1 module of :data:`MOVED` that is not one new module -> the names that are not aliases
#: (made on its first import) and the modules its other names are looked up in, in order.
STAND_INS: dict[str, tuple[Callable[[], dict[str, object]], tuple[str, ...]]] = {
    "torchiso.recording": (recorder_01, ("torchiso.uav.recording", "torchiso.monitors.rerun",
                                         "torchiso.monitors.rerun.stream")),
}


#: 0.2 module -> the modules its names moved to, searched in order (removed in 0.4). One block
#: per room, so that each room's rows stay together.
SPLIT: dict[str, tuple[str, ...]] = {}

# the ground (torchiso.uav.ground)
SPLIT.update({
    "torchiso.uav.terrain": ("torchiso.uav.ground",),
    "torchiso.uav.raster": ("torchiso.uav.ground",),
})

# the scenario record, its files and the paper's cases (torchiso.uav.scenario)
SPLIT.update({
})

# the cost terms (torchiso.uav.cost)
SPLIT.update({
})

# mission formats (torchiso.uav.mission)
SPLIT.update({
    "torchiso.uav.export": ("torchiso.uav.mission",),
})

# the co-evolution workflow and the planner
SPLIT.update({
})

# the recording rows
SPLIT.update({
})


#: 0.2 module that stays -> its names that moved: name -> the new home, and the function that makes
#: the old object where it is not an alias (removed in 0.4).
MOVED_NAMES: dict[str, dict[str, tuple[str, Callable[[], object]]]] = {
    "torchiso.uav.planner": {
        "available_memory": ("torchiso.core.memory", lambda: _attribute("torchiso.core.memory",
                                                                          "available_memory")),
    },
    # the 0.2 planning recorder, a subclass of the one in torchiso.monitors.rerun
    "torchiso.uav.recording": {
        name: ("torchiso.monitors.rerun (its planning: torchiso.uav.recording.scene, PlanRows)",
               lambda name=name: recorder_01()[name])
        for name in ("RerunRecorder", "PlanRecorder")
    },
}


def _attribute(module: str, name: str) -> object:
    return getattr(importlib.import_module(module), name)


def moved_name(module: str, name: str) -> object:
    """``module.name`` for a name of :data:`MOVED_NAMES`, with a ``DeprecationWarning`` naming its
    new home (a module's ``__getattr__``); else the ``AttributeError`` of a missing name."""
    moved = MOVED_NAMES.get(module, {}).get(name)
    if moved is None:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    home, make = moved
    warnings.warn(f"{module}.{name} moved to {home}; the old path goes in torchiso 0.4",
                  DeprecationWarning, stacklevel=3)
    return make()


def _split_module(name: str, homes: tuple[str, ...], own: dict[str, object] | None = None) -> ModuleType:
    """A module whose names are ``own``, then those of ``homes`` in order."""
    module = ModuleType(name, f"Moved to {', '.join(homes)}.")

    def forward(attr: str) -> object:
        if own and attr in own:
            return own[attr]
        for home in homes:
            found = importlib.import_module(home)
            if hasattr(found, attr):
                return getattr(found, attr)
        raise AttributeError(f"module {name!r} has no attribute {attr!r} (moved to {', '.join(homes)})")

    module.__getattr__ = forward  # type: ignore[method-assign]
    return module


class _WithMovedNames:
    """The loader of a module of :data:`MOVED_NAMES`: the module's own, which then gives the
    module a ``__getattr__`` for its names that moved (the rest of the loader's interface, such as
    its source and resources, is the wrapped loader's)."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loader, name)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        name = module.__name__
        module.__getattr__ = lambda attr: moved_name(name, attr)  # type: ignore[method-assign]


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname: str, path: object, target: object = None):  # noqa: ANN201
        if fullname in MOVED_NAMES:
            spec = importlib.machinery.PathFinder.find_spec(fullname, path)  # type: ignore[arg-type]
            if spec is not None and spec.loader is not None:
                spec.loader = _WithMovedNames(spec.loader)  # type: ignore[assignment]
            return spec
        if fullname not in MOVED and fullname not in SPLIT:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        if spec.name in SPLIT:
            warnings.warn(f"{spec.name} moved to {', '.join(SPLIT[spec.name])}; the old path goes "
                          f"in torchiso 0.4", DeprecationWarning, stacklevel=2)
            return _split_module(spec.name, SPLIT[spec.name])
        new = MOVED[spec.name]
        warnings.warn(f"{spec.name} moved to {new}; the old path goes in torchiso 0.3",
                      DeprecationWarning, stacklevel=2)
        if spec.name in STAND_INS:
            own, homes = STAND_INS[spec.name]
            return _split_module(spec.name, homes, own())
        return importlib.import_module(new)

    def exec_module(self, module: ModuleType) -> None:
        # the module is the new one, already executed
        sys.modules[module.__spec__.name if module.__spec__ else module.__name__] = module


def install() -> None:
    """The finder of the old paths, first on ``sys.meta_path`` (a module of :data:`MOVED_NAMES`
    exists on disk, so it must be found before the path finder finds it plain)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())
