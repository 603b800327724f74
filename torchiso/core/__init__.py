"""The engine: the ask/tell optimizer over a typed state, the box and its repair rule, random draws,
row selection, hooks and the monitor protocol, the stop flag, the memory budget of an evaluation,
optional compilation and atomic result files.

It knows no algorithm and no problem; every other package builds on it.
"""

from .box import Bound, Box
from .contract import Best, Context, Params, PopulationState
from .hooks import Handle, Hooks, Monitor, Observable
from .optimizer import Optimizer, make_generator
from .stop import StopFlag

__all__ = ["Best", "Bound", "Box", "Context", "Handle", "Hooks", "Monitor", "Observable", "Optimizer",
           "Params", "PopulationState", "StopFlag", "make_generator"]
