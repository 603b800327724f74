"""The algorithm contract: typed state, typed parameters, and the context of one update.

An algorithm is four pure functions over these types (see :class:`~torchiso.core.optimizer.Optimizer`):

- ``init(x, f, params, ctx) -> state`` once the random initial population has been evaluated;
- ``propose(state, params, ctx) -> (candidates, state)`` the next candidates to evaluate;
- ``accept(state, params, ctx, candidates, fitness) -> state`` what to keep of them;
- ``dynamic(state, params, ctx) -> {name: value}`` the parameters that change during a run (GWO's
  ``a``, PSO's inertia, CGWO's chaotic value), as the next move will use them.

Every input is named: the state (:class:`PopulationState` or a subclass with declared fields), the
hyper-parameters (a frozen :class:`Params` dataclass) and the :class:`Context` (bounds, generator,
generation, schedule horizon, phase, best so far). Nothing is read from an object's attributes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, TypeVar

import torch
from torch import Tensor

from . import random
from .box import Box

S = TypeVar("S", bound="PopulationState")


@dataclass(frozen=True)
class PopulationState:
    """What every population algorithm keeps: the population ``x (*batch, N, D)`` and its fitness
    ``f (*batch, N)``. Algorithms with more state subclass it with declared fields."""

    x: Tensor
    f: Tensor

    def replace(self: S, **changes: Any) -> S:
        """A copy with some fields changed (the state is immutable). Built without re-running
        ``__init__``: this runs several times per generation, and ``dataclasses.replace`` costs
        microseconds per field."""
        names = _field_names(type(self))
        if not names.issuperset(changes):
            unknown = sorted(set(changes) - names)[0]
            raise TypeError(f"{type(self).__name__} has no field {unknown!r}")
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    def tensors(self) -> dict[str, Tensor | None]:
        """Field name -> tensor (``None`` for an unset optional field), for ``state_dict``."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_tensors(cls: type[S], tensors: Mapping[str, Tensor | None]) -> S:
        """Inverse of :meth:`tensors`; a missing or unknown field is a one-line error."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(tensors) - set(names))
        if unknown:
            raise ValueError(f"state has unknown field {unknown[0]!r} for {cls.__name__} "
                             f"(fields: {', '.join(names)})")
        required = [f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING and f.name not in tensors]
        if required:
            raise ValueError(f"state is missing field {required[0]!r} of {cls.__name__}")
        return cls(**tensors)


def _field_names(cls: type) -> frozenset[str]:
    names = cls.__dict__.get("_names")
    if names is None:
        names = frozenset(f.name for f in dataclasses.fields(cls))
        type.__setattr__(cls, "_names", names)
    return names


@dataclass(frozen=True)
class Best:
    """The best so far of every batch entry: ``x (*batch, D)``, ``f (*batch,)``."""

    x: Tensor
    f: Tensor


@dataclass(frozen=True)
class Params(Mapping):
    """Hyper-parameters of an algorithm: a frozen dataclass whose fields are the parameters with
    their defaults. Read as a mapping too (``params["a"]``, ``dict(params)``).

    ``validate()`` raises a one-line ``ValueError`` naming a bad value; the base checks that every
    float-valued default is given a finite number.
    """

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if isinstance(f.default, float):
                check_finite_number(f.name, getattr(self, f.name))
        self.validate()

    def validate(self) -> None:
        """Subclasses check ranges and choices here."""

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        return {f.name: f.default for f in dataclasses.fields(cls)}

    @classmethod
    def build(cls, algorithm: str, values: Mapping[str, Any]) -> Params:
        """``cls(**values)`` with a one-line error for a parameter ``cls`` does not have."""
        unknown = sorted(set(values) - set(cls.names()))
        if unknown:
            known = ", ".join(sorted(cls.names())) or "none"
            raise ValueError(f"unknown parameter {unknown[0]!r} for {algorithm} (known: {known})")
        return cls(**values)

    def __getitem__(self, key: str) -> Any:
        if key not in self.names():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(dataclasses.fields(self))

    # Mapping's __eq__ would compare as dicts; a dataclass compares field by field, which is the
    # same here, and keeps the class in the comparison
    __hash__: ClassVar[None] = None  # type: ignore[assignment]


class Context(NamedTuple):
    """What an update may read besides its state and parameters (immutable; a named tuple, made
    twice per generation, so that it costs next to nothing).

    ``generation`` counts completed generations (1 after the initial population), so the move made
    after generation ``t`` sees ``generation = t``; ``iters`` is the horizon of the schedules;
    ``phase`` the evaluation round inside a generation (SO has two); ``best_x (*batch, D)`` and
    ``best_f (*batch,)`` the best so far (``None`` before the first evaluation); ``rows`` the
    rows per block of the update (:mod:`torchiso.core.blocks`; one block by default).
    """

    box: Box
    generator: torch.Generator
    generation: int
    iters: int
    phase: int
    best_x: Tensor | None
    best_f: Tensor | None
    rows: int = 1 << 62

    def rand(self, *shape: int) -> Tensor:
        """``U[0, 1)`` of ``shape`` on the population's device and dtype."""
        return random.rand(shape, self.generator, device=self.box.lower.device,
                           dtype=self.box.lower.dtype)


def check_finite_number(name: str, value: float, *, positive: bool = False) -> float:
    """Validate a scalar hyper-parameter, naming it in the error."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return float(value)


def check_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> None:
    """One-line error unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")


def check_unit_interval(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value}")
