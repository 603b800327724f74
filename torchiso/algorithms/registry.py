"""The registry of algorithms by name, as the command line, :func:`torchiso.minimize`, the planner and
the studies look them up."""

from __future__ import annotations

from ..core.optimizer import Optimizer
from .evolution.de import DE
from .sheep.iso import ISO
from .sheep.iso_ti import ISOTI
from .sheep.so import SO
from .strategies.cmaes import CMAES, SepCMAES
from .swarm.pso import PSO
from .wolves.cgwo import CGWO
from .wolves.gwo import GWO
from .wolves.igwo import IGWO

#: The seven algorithms of the paper's studies, in the order of its tables.
PAPER_ALGORITHMS: tuple[type[Optimizer], ...] = (ISO, SO, GWO, PSO, DE, IGWO, CGWO)

#: The field's reference evolution strategy, for the studies' anchors.
ANCHOR_ALGORITHMS: tuple[type[Optimizer], ...] = (CMAES, SepCMAES)

#: Variants of the paper's algorithms, each named for what it changes (docs/MODEL.md).
VARIANT_ALGORITHMS: tuple[type[Optimizer], ...] = (ISOTI,)

ALGORITHMS: dict[str, type[Optimizer]] = {
    cls.name: cls for cls in (*PAPER_ALGORITHMS, *VARIANT_ALGORITHMS, *ANCHOR_ALGORITHMS)}


def register(cls: type[Optimizer]) -> type[Optimizer]:
    """Add an optimizer class under its ``name`` (usable as a decorator)."""
    ALGORITHMS[cls.name] = cls
    return cls


def get_algorithm(name: str) -> type[Optimizer]:
    """The class registered as ``name``; ``ValueError`` naming the known ones otherwise."""
    try:
        return ALGORITHMS[name.lower()]
    except (KeyError, AttributeError):
        known = ", ".join(sorted(ALGORITHMS))
        raise ValueError(f"unknown algorithm {name!r} (known: {known})") from None
