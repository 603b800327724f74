"""torchiso: batched swarm-intelligence path planning for UAV fleets in PyTorch.

The reference implementation of "Coordinated Path Planning for UAVs Based on Sheep Optimization"
(Yang, Wang, Zhang): improved sheep optimization (ISO) and its baselines on one population tensor
``(*batch, N, D)``, the terrain and cost model of multi-UAV cooperative planning, and Rerun
recordings of every generation. The rooms of the package are described in ``docs/ARCHITECTURE.md``.
"""

# first, before torch loads: huge pages for large tensors, freed memory kept for reuse, OpenMP
# workers that sleep soon after a parallel region
from . import (
    _allocator,  # noqa: F401  (configures the process's allocator when imported)
    _compat,
    _openmp,  # noqa: F401  (sets the OpenMP workers' spin before torch loads its runtime)
)
from ._version import __version__
from .algorithms import (
    ALGORITHMS,
    CGWO,
    CMAES,
    DE,
    GWO,
    IGWO,
    ISO,
    PSO,
    SO,
    SepCMAES,
    get_algorithm,
    register,
)
from .core import Box, Optimizer
from .workflows import Result, minimize
from .workflows.polish import PolishResult, polish

_compat.install()

__all__ = [
    "ALGORITHMS",
    "CGWO",
    "CMAES",
    "DE",
    "GWO",
    "IGWO",
    "ISO",
    "PSO",
    "SO",
    "SepCMAES",
    "Box",
    "Optimizer",
    "PolishResult",
    "Result",
    "get_algorithm",
    "minimize",
    "polish",
    "register",
    "__version__",
]
