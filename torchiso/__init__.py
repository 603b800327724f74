"""torchiso: batched swarm-intelligence path planning for UAV fleets in PyTorch.

The reference implementation of "Coordinated Path Planning for UAVs Based on Sheep Optimization"
(Yang, Wang, Zhang): improved sheep optimization (ISO) and its baselines on one population tensor
``(*batch, N, D)``, the terrain and cost model of multi-UAV cooperative planning, and Rerun
recordings of every generation. The rooms of the package are described in ``docs/ARCHITECTURE.md``.
"""

import os as _os
import sys as _sys

# Large CPU tensors on transparent huge pages, PyTorch's opt-in (read at its first allocation, so
# only when torchiso is imported before torch). A fresh 48 MB tensor then costs 25 page faults
# instead of 12,000, which made a large generation's update 1.5x faster; THP_MEM_ALLOC_ENABLE=0
# turns it off ("Speed and devices" in the README, docs/ARCHITECTURE.md).
if "torch" not in _sys.modules:
    _os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")

from . import _compat  # noqa: E402
from ._version import __version__  # noqa: E402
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
