"""Problems made of parts that are optimised together: :class:`CooperativeProblem`.

A cooperative problem has ``P`` parts (the UAVs of a fleet, blocks of coordinates), each with a box
``lower, upper (P, D)``, and one score per part for a whole solution. Co-evolution (Potter and De
Jong's cooperative scheme, paper §2.3) evolves one sub-population per part and scores individual
``i`` of part ``p`` by the solution it makes with the *representatives* of the other parts.
:meth:`CooperativeProblem.fitness` is the one call of an evaluation round: candidates
``x (*batch, P, N, D)`` and representatives ``(*batch, P, D)`` give the candidates' scores and a
fresh score of the representatives themselves; what it computes once for several calls of a round
(the representatives' own terms) is its own affair.

The first round. Before any part has a best there are no representatives: ``fitness(x, None)``
then scores every individual *alone* (its part's own objective, without partners) and returns
``None`` for the representatives. The loop takes each part's best-alone individual as the first
representatives and scores the round against them (:mod:`torchiso.workflows.coevolution`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from torch import Tensor


@runtime_checkable
class CooperativeProblem(Protocol):
    """``n_parts`` parts, per-part boxes, and the co-evolution fitness of a round."""

    @property
    def n_parts(self) -> int:
        """``P``, the parts optimised together."""
        ...

    def bounds(self) -> tuple[Tensor, Tensor]:
        """Per-part box ``lower, upper (P, D)``."""
        ...

    def fitness(self, x: Tensor, representatives: Tensor | None) -> tuple[Tensor, Tensor | None]:
        """``x (*batch, P, N, D)``, ``representatives (*batch, P, D)`` -> ``f (*batch, P, N)``, each
        candidate's score with the other parts' representatives, and ``f_representatives
        (*batch, P)``, the representatives' own score. ``representatives=None`` (the first round):
        each candidate's score alone, and ``None``. A candidate's score depends on it and the
        representatives only, so the loop may evaluate ``x`` in chunks along ``N``."""
        ...


__all__ = ["CooperativeProblem"]
