"""Population algorithms, one family per folder: ``sheep`` (ISO, SO), ``wolves`` (GWO, IGWO, CGWO and
the chaotic maps), ``swarm`` (PSO), ``evolution`` (DE), ``strategies`` (CMA-ES); the update steps
they share in :mod:`.operators`; the registry by name in :mod:`.registry`."""

from .evolution.de import DE
from .registry import ALGORITHMS, ANCHOR_ALGORITHMS, PAPER_ALGORITHMS, get_algorithm, register
from .sheep.iso import ISO
from .sheep.so import SO
from .strategies.cmaes import CMAES, SepCMAES
from .swarm.pso import PSO
from .wolves.cgwo import CGWO
from .wolves.gwo import GWO
from .wolves.igwo import IGWO

__all__ = ["ALGORITHMS", "ANCHOR_ALGORITHMS", "CGWO", "CMAES", "DE", "GWO", "IGWO", "ISO",
           "PAPER_ALGORITHMS", "PSO", "SO", "SepCMAES", "get_algorithm", "register"]
