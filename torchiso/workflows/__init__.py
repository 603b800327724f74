"""Workflows: the loops that drive an optimizer on a problem. :func:`minimize` runs any registered
algorithm on a batched objective (or a :class:`~torchiso.problems.Problem`) to the end;
:class:`CoEvolution` co-evolves the parts of a
:class:`~torchiso.problems.cooperative.CooperativeProblem`."""

from .coevolution import CoEvolution
from .minimize import Result, minimize

__all__ = ["CoEvolution", "Result", "minimize"]
