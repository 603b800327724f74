"""CMA-ES, full and separable, batched over independent entries, with IPOP restarts.

N. Hansen, "The CMA Evolution Strategy: A Tutorial" (arXiv:1604.00772), for a batch of entries
(``*B``: independent runs, one sub-population per UAV, ...), without a Python loop over entries or
individuals. One module per concept:

* :mod:`.params` -- the settings; :mod:`.state` -- the per-entry state and the sample;
* :mod:`.constants` -- weights and learning rates (Table 1); :mod:`.box` -- the box transform;
* :mod:`.equations` -- one generation's update, one function per equation (38)-(47), B.2;
* :mod:`.stop` -- the stop criteria (Appendix B.3); :mod:`.restart` -- IPOP restarts;
* :mod:`.ask_tell` -- ``init``, ``ask``, ``tell``; :mod:`.optimizer` -- ``"cmaes"``, ``"sep-cmaes"``.

The separable variant (``separable=True``) is Ros & Hansen, PPSN 2008. The modelling choices and
measurements are in docs/MODEL.md, section "CMA-ES".
"""

from .ask_tell import ask, init, tell
from .box import to_box
from .optimizer import CMAES as CMAES
from .optimizer import CMAState as CMAState
from .optimizer import SepCMAES as SepCMAES
from .params import CMAESParams
from .params import SepCMAESParams as SepCMAESParams
from .state import CMAESSample, CMAESState
from .stop import STOP_REASONS

__all__ = ["STOP_REASONS", "CMAESParams", "CMAESSample", "CMAESState", "ask", "init", "tell", "to_box"]
