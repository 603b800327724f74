"""The planning scenario (§1, §3.2): the record, its files and the paper's cases.

* :mod:`.record`: :class:`Scenario` and :class:`UAV`, frozen and validated on construction, with
  no file read;
* :mod:`.files`: TOML/JSON scenario files, read into a record and written back;
* :mod:`.cases`: the paper's cases (Tables 5, 7, 9), space, weights and safe altitudes;
* :mod:`.checks`, :mod:`.migration`: the one-line field checks, and the 0.1 methods' new homes.

Here the file functions become the record's methods (``Scenario.from_dict``,
``Scenario.from_file``, ``Scenario.to_dict``), so that the record never imports its file format.
Guide: ``README.md`` in this folder; ``docs/MODEL.md``, "Scenario record, files and cases".
"""

from __future__ import annotations

from . import files
from .cases import PAPER_SPACE, PAPER_WEIGHTS, default_safe_altitudes
from .checks import ScenarioError
from .files import DEM_HEADROOM_M
from .record import UAV, ZONE_MARGIN_FRACTION, ZONE_MARGIN_MIN_M, Scenario, zone_margin_m

Scenario.from_dict = classmethod(files.from_dict)  # type: ignore[assignment]
Scenario.from_file = classmethod(files.from_file)  # type: ignore[assignment]
Scenario.to_dict = files.to_dict

__all__ = [
    "UAV",
    "Scenario",
    "ScenarioError",
    "default_safe_altitudes",
    "PAPER_WEIGHTS",
    "PAPER_SPACE",
    "DEM_HEADROOM_M",
    "ZONE_MARGIN_FRACTION",
    "ZONE_MARGIN_MIN_M",
    "zone_margin_m",
]
