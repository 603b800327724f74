"""What a row of the cost's term table says, and what derives from a table of rows.

A :class:`Term` is one term of the fleet cost: its name, equation, unit, weight (``w_i`` of eq. 4,
an index into the scenario's weights or a default), normaliser (``k_i``), the function that
computes it from one evaluation (:class:`TermInputs`) and how the report shows it. A path term
enters each UAV's single cost as ``w_i k_i J_i``; the fleet term (``J_coop``, eqs. 11-12) enters
the total once; a penalty (collision, no-fly zones) is a constraint charged on a depth.

A :class:`TermTable` checks its rows and derives from them, once: the result types
(``PathTerms``, ``CostBreakdown``: named tuples with one field per term), the order of the
weighted sum and of ``scale``'s columns, the contributions and the report's keys and labels. The
model's table is :data:`~torchiso.uav.cost.terms.COST_TERMS`; ``docs/MODEL.md``, "Cost, eqs.
(4)-(12)", "The term table", and the folder's ``README.md`` say how to add a row.
"""

from __future__ import annotations

import keyword
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Literal, NamedTuple

from torch import Tensor

from ..ground.protocol import Surface
from .samples import Zones

__all__ = ["Kind", "Reference", "Report", "Term", "TermInputs", "TermTable"]

#: ``"path"``: ``w k J`` of each path; ``"fleet"``: ``w J`` of the whole fleet (eqs. 11-12, one
#: row, computed by :mod:`~torchiso.uav.cost.fleet`); ``"penalty"``: a constraint by penalty.
Kind = Literal["path", "fleet", "penalty"]

#: Field names the result types use besides the terms' own.
RESERVED = ("single", "length", "t_early", "t_late", "t_lo", "t_hi", "total")


class Reference(NamedTuple):
    """What a normaliser reads, per UAV: ``l0_m`` the straight start-target distance ``|S E|``,
    ``lxy_m`` its horizontal part, ``n_waypoints`` (``n``), ``samples`` (``m`` of eq. 8),
    ``z_max_m`` the space height, ``cone_reach_m`` the widest threat's reach at its base (metres)."""

    l0_m: float
    lxy_m: float
    n_waypoints: int
    samples: int
    z_max_m: float
    cone_reach_m: float


class TermInputs(NamedTuple):
    """What a path or penalty term reads from one evaluation of paths ``(*batch, n+2, 3)``
    (metres). ``agl_m (*batch, n)``: the free waypoints' height above the terrain; ``safe_alt_m``
    (``safth``, broadcasting against ``(*batch,)``); the one pass over the samples of eq. (8),
    each ``(*batch,)``: ``threat`` (cones and threat sites, m), ``underground_m`` (depth below
    ``margin_m`` metres above the ground) and ``no_fly_m`` (depth in no-fly zones plus their
    margin); ``zones`` (threat sites, no-fly zones, margin) or None; the ``surface``; with vehicle
    envelopes ``envelope_m (*batch,)`` the depth beyond them
    (:func:`~torchiso.uav.vehicle.envelope_depth`), else None."""

    paths: Tensor
    agl_m: Tensor
    safe_alt_m: Tensor
    threat: Tensor
    underground_m: Tensor
    no_fly_m: Tensor
    margin_m: float
    zones: Zones | None
    surface: Surface
    envelope_m: Tensor | None = None


@dataclass(frozen=True)
class Report:
    """How a term appears in a plan's report: ``uav_key`` its per-UAV key in ``result.json``
    (None: a fleet value only), ``units`` its entry in ``cost.units``, ``text_unit`` the unit after
    its value on the text report's cost line (None: not on that line; ``""``: no unit) and
    ``text_divisor`` what the value is divided by there (1000 for km)."""

    uav_key: str | None
    units: str
    text_unit: str | None = None
    text_divisor: float = 1.0


@dataclass(frozen=True)
class Term:
    """One term of the cost.

    Args:
        name: the field of the result types, the key of the contributions and of the fleet
            cost in ``result.json`` (an identifier).
        equation: where it comes from (``"eq. (5)"``).
        kind: see :data:`Kind`.
        unit: of the raw value (``"m"``, ``"rad"``, ``""``).
        doc: what the raw value is, a phrase for the result types' docstrings.
        report: see :class:`Report`.
        value: ``TermInputs -> (*batch,)`` the raw value (path and penalty terms).
        normaliser: ``Reference -> k`` (path terms).
        weight_index: the weight's index in the scenario's ``weights`` (``w1..w5``); None: ``weight``.
        weight: the weight when ``weight_index`` is None.
        applies: penalty terms: ``TermInputs -> bool``, False when the penalty is 0 by construction
            (no no-fly zones), so that it costs no operations then; None: always.
        label: its name in the report's text and the recorded series (default ``name``).
    """

    name: str
    equation: str
    kind: Kind
    unit: str
    doc: str
    report: Report
    value: Callable[[TermInputs], Tensor] | None = None
    normaliser: Callable[[Reference], float] | None = None
    weight_index: int | None = None
    weight: float = 1.0
    applies: Callable[[TermInputs], bool] | None = None
    label: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or keyword.iskeyword(self.name) or self.name.startswith("_"):
            raise ValueError(f"name: must be an identifier not starting with '_', got {self.name!r}")
        if self.name in RESERVED:
            raise ValueError(f"name: {self.name!r} is a field of the result types ({', '.join(RESERVED)})")
        if self.kind not in ("path", "fleet", "penalty"):
            raise ValueError(f"{self.name}.kind: must be 'path', 'fleet' or 'penalty', got {self.kind!r}")
        needs = {"path": ("value", "normaliser"), "penalty": ("value",), "fleet": ()}[self.kind]
        for what in ("value", "normaliser"):
            given = getattr(self, what) is not None
            if given != (what in needs):
                raise ValueError(f"{self.name}.{what}: a {self.kind} term "
                                 f"{'needs' if what in needs else 'takes no'} {what}")
        if self.applies is not None and self.kind != "penalty":
            raise ValueError(f"{self.name}.applies: only a penalty term is skipped, got a {self.kind} term")
        if self.kind == "penalty" and self.weight_index is not None:
            raise ValueError(f"{self.name}.weight_index: a penalty has no weight of eq. (4), "
                             f"got {self.weight_index}")

    @property
    def display(self) -> str:
        """Its label, or its name where it has none."""
        return self.label or self.name


def _named_tuple(name: str, fields: tuple[str, ...], doc: str) -> type:
    made = NamedTuple(name, [(f, Tensor) for f in fields])  # type: ignore[misc]
    made.__doc__ = doc
    return made


def _listed(rows: tuple[Term, ...]) -> str:
    return "; ".join(f"``{r.name}`` {r.doc} ({r.unit + ', ' if r.unit else ''}{r.equation})"
                     for r in rows)


class TermTable:
    """The terms of a cost, in order: the path terms, the fleet term, the penalties.

    Args:
        rows: the :class:`Term` s (their order within each kind is kept).
        length: the path term whose value is the path length (metres), which the time windows
            of eqs. (11)-(12) and the report's ranges read.

    Derived (attributes): ``path``, ``fleet``, ``penalty`` (rows by kind), ``path_names``,
    ``penalty_names``, ``contribution_labels`` (the path and fleet terms, in the order of the
    contributions), the result types ``path_type`` (fields: the path terms, ``single``,
    ``length``, ``t_early``, ``t_late``, the penalties) and ``breakdown_type`` (the path terms,
    ``single``, the fleet term,
    ``t_lo``, ``t_hi``, ``total``, the penalties), and ``length_index`` (of ``length`` in
    ``path``).
    """

    def __init__(self, rows: Iterable[Term], *, length: str = "fuel") -> None:
        rows = tuple(rows)
        names = [r.name for r in rows]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"rows: names must be unique, got {', '.join(twice)} twice")
        self.path = tuple(r for r in rows if r.kind == "path")
        self.fleet = tuple(r for r in rows if r.kind == "fleet")
        self.penalty = tuple(r for r in rows if r.kind == "penalty")
        if len(self.fleet) != 1:
            raise ValueError("rows: need exactly one fleet term (J_coop of eqs. 11-12, computed by "
                             f"torchiso.uav.cost.fleet), got {len(self.fleet)}")
        self.rows = self.path + self.fleet + self.penalty
        self.path_names = tuple(r.name for r in self.path)
        self.penalty_names = tuple(r.name for r in self.penalty)
        if length not in self.path_names:
            raise ValueError(f"length: must name a path term ({', '.join(self.path_names)}), got {length!r}")
        self.length = length
        self.length_index = self.path_names.index(length)
        self.contribution_labels = tuple(r.display for r in self.path + self.fleet)
        coop = self.fleet[0].name
        self.path_type = _named_tuple(
            "PathTerms", (*self.path_names, "single", "length", "t_early", "t_late",
                          *self.penalty_names),
            f"Single-path terms, all of shape ``(*batch,)``: the raw {_listed(self.path)}; "
            f"``single`` = ``sum_i w_i k_i J_i`` over them plus each penalty's "
            f":func:`~torchiso.uav.cost.penalty.collision_penalty`; ``length`` = ``{length}`` "
            f"(path length, m); ``t_early``/``t_late`` the path's arrival window (s, eq. 11, or "
            f"from the vehicle envelope's speeds per segment); the penalties' depths: "
            f"{_listed(self.penalty)}.")
        self.breakdown_type = _named_tuple(
            "CostBreakdown",
            (*self.path_names, "single", coop, "t_lo", "t_hi", "total", *self.penalty_names),
            f"Fleet cost of eq. (4). Per UAV ``(*batch, U)``: the raw {_listed(self.path)}, and "
            f"the normalised weighted ``single``; fleet ``(*batch,)``: {_listed(self.fleet)}, "
            f"``t_lo``/``t_hi`` (intersection of the time windows, s; ``t_lo > t_hi`` when empty) "
            f"and ``total`` (``mean_u single + w {coop}``); per UAV the penalties' depths: "
            f"{_listed(self.penalty)}.")
        # what the hot path reads per call, resolved once
        self.path_plan = tuple(r.value for r in self.path)  # weighted by CostParams.weighted_scale
        self.penalty_plan = tuple((r.value, r.applies) for r in self.penalty)

    def extended(self, *rows: Term) -> TermTable:
        """This table with ``rows`` added (each after the rows of its kind)."""
        return TermTable((*self.rows, *rows), length=self.length)

    @staticmethod
    def weight(row: Term, weights: tuple[float, ...]) -> float:
        """``row``'s weight: ``weights[row.weight_index]``, or its default ``row.weight``."""
        return row.weight if row.weight_index is None else weights[row.weight_index]

    def __len__(self) -> int:
        return len(self.rows)

    def __repr__(self) -> str:
        return f"TermTable({', '.join(f'{r.name}:{r.kind}' for r in self.rows)})"
