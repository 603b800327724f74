"""The UAV plan in a Rerun recording: the scene, and the rows of a co-evolution planner.

What lives here: :mod:`.mesh` (the terrain mesh and zone outlines as arrays), :mod:`.scene`
(:class:`PlanningScene`, what a recorder draws of a plan, also from arrays: ``scene(recorder)``)
and :mod:`.rows` (:class:`PlanRows`, the monitor that records a :class:`~torchiso.uav.planner.Planner`,
registered for it, so ``recorder.attach(planner)`` and ``recorder.attach(planner, rows=PlanRows)``
record the same).

To add a row to a plan recording: compute it where the planner's generation is held
(:class:`HeldRows`, on the device, copied once per send), queue it in :func:`queue_plan` under an
entity of its own, style its series once in :class:`PlanRows` (``recorder.style``), and add its view
to :meth:`PlanningScene.layout`. A row of any optimizer belongs in
:mod:`torchiso.monitors.rerun.optimizer` instead. Importing this package does not import rerun.
"""

# the readers and path checks of recordings, importable from here as before
from ...monitors.rerun.read import read_properties, read_rows, read_static
from ...monitors.rerun.stream import check_recording_path, partial_path
from .mesh import TERRAIN_STOPS, grid_triangles, terrain_colors, zone_outline
from .rows import HeldRows, PlanRows, plan_rows
from .scene import PlanningScene, queue_plan, scene

__all__ = ["TERRAIN_STOPS", "HeldRows", "PlanRows", "PlanningScene", "check_recording_path",
           "grid_triangles", "partial_path", "plan_rows", "queue_plan", "read_properties",
           "read_rows", "read_static", "scene", "terrain_colors", "zone_outline"]
