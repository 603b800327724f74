"""Workflows: the loops that drive an optimizer on a problem. :func:`minimize` runs any registered
algorithm on a batched objective to the end."""

from .minimize import Result, minimize

__all__ = ["Result", "minimize"]
