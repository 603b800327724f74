"""The settings of the batched CMA-ES: :class:`CMAESParams` and its separable default.

Defaults are those of Hansen's tutorial (arXiv:1604.00772, Table 1 and Appendix B.3) and of pycma
where the tutorial leaves a choice open; docs/MODEL.md, section "CMA-ES", says which and why.
``popsize`` ``None`` means ``4 + floor(3 ln D)``; ``mu`` ``None`` means ``lambda // 2`` (a given
``mu`` keeps its ratio to ``lambda`` across IPOP restarts). ``sigma0`` is relative to the box width
(the initial standard deviation of coordinate ``i`` is ``sigma0 * (upper_i - lower_i)``);
``bound_margin`` is the fraction of the width where the box transform bends
(:mod:`.box`); ``max_evals`` is the per-entry budget of evaluations (``None``: unbounded); the
``tol_*`` thresholds are the stop criteria of :mod:`.stop`, ``ipop*`` and ``max_restarts`` the
restarts of :mod:`.restart`. ``eig_every`` overrides the lazy decomposition's period (Appendix B.2).
Every value is checked on construction, with a one-line error naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ....core.contract import Params

__all__ = ["CMAESParams", "SepCMAESParams"]


def fail(name: str, value: object, why: str) -> None:
    """Raise the one-line error of a bad value: ``name must be why, got value``."""
    raise ValueError(f"{name} must be {why}, got {value!r}")


@dataclass(frozen=True)
class CMAESParams(Params):
    """Configuration of the strategy; the defaults are the tutorial's (see the module docstring).

    ``popsize`` ``None`` means ``4 + floor(3 ln D)``; ``mu`` ``None`` means ``lambda // 2`` (a given
    ``mu`` keeps its ratio to ``lambda`` across IPOP restarts). ``sigma0`` is relative to the box
    width. ``max_evals`` is the per-entry budget of evaluations (``None``: unbounded).
    """

    popsize: int | None = None
    mu: int | None = None
    sigma0: float = 0.3
    separable: bool = False
    active: bool = True
    ipop: bool = False
    ipop_factor: float = 2.0
    max_restarts: int = 9
    max_evals: int | None = None
    ftarget: float | None = None
    eig_every: int | None = None
    bound_margin: float = 0.01
    tol_fun: float = 1e-11
    tol_x: float = 1e-11
    tol_up_sigma: float = 1e20
    tol_condition: float = 1e14
    tol_flat_fitness: int = 1

    def validate(self) -> None:
        def is_int(v: object) -> bool:
            return isinstance(v, int) and not isinstance(v, bool)

        if self.popsize is not None and not (is_int(self.popsize) and self.popsize >= 2):
            fail("popsize", self.popsize, "None or an int >= 2")
        if self.mu is not None and not (is_int(self.mu) and self.mu >= 1):
            fail("mu", self.mu, "None or an int >= 1")
        if self.mu is not None and self.popsize is not None and self.mu > self.popsize:
            fail("mu", self.mu, f"<= popsize ({self.popsize})")
        if not (isinstance(self.sigma0, int | float) and math.isfinite(self.sigma0) and self.sigma0 > 0):
            fail("sigma0", self.sigma0, "a finite float > 0")
        for name in ("separable", "active", "ipop"):
            if not isinstance(getattr(self, name), bool):
                fail(name, getattr(self, name), "a bool")
        if not (isinstance(self.ipop_factor, int | float) and self.ipop_factor > 1):
            fail("ipop_factor", self.ipop_factor, "a number > 1")
        if not (is_int(self.max_restarts) and self.max_restarts >= 0):
            fail("max_restarts", self.max_restarts, "an int >= 0")
        if self.max_evals is not None and not (is_int(self.max_evals) and self.max_evals >= 1):
            fail("max_evals", self.max_evals, "None or an int >= 1")
        if self.ftarget is not None and not (
            isinstance(self.ftarget, int | float) and not math.isnan(self.ftarget)
        ):
            fail("ftarget", self.ftarget, "None or a float")
        if self.eig_every is not None and not (is_int(self.eig_every) and self.eig_every >= 1):
            fail("eig_every", self.eig_every, "None or an int >= 1")
        if not (isinstance(self.bound_margin, int | float) and 0 < self.bound_margin < 0.5):
            fail("bound_margin", self.bound_margin, "in (0, 0.5)")
        for name in ("tol_fun", "tol_x", "tol_up_sigma", "tol_condition"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0):
                fail(name, v, "a number >= 0")
        if not (is_int(self.tol_flat_fitness) and self.tol_flat_fitness >= 0):
            fail("tol_flat_fitness", self.tol_flat_fitness, "an int >= 0")

    def base_popsize(self, dim: int) -> int:
        """Population size of the first run of every entry: ``popsize`` or ``4 + floor(3 ln D)``."""
        return self.popsize if self.popsize is not None else 4 + int(3 * math.log(dim))


@dataclass(frozen=True)
class SepCMAESParams(CMAESParams):
    """:class:`CMAESParams` with ``separable=True``: a diagonal covariance, O(D) per entry."""

    separable: bool = True
