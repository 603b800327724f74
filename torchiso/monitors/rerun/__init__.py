"""Rerun recordings, split by job: :mod:`.stream` (the file and its crash safety, batching),
:mod:`.optimizer` (rows of any optimizer), :mod:`.rows` (which rows record a run: named by the
caller or registered for its class), :mod:`.recorder` (:class:`RerunRecorder`, which runs attach
to), :mod:`.read` (reading files back), :mod:`.recover` (the whole recording of a run a
hard kill cut short). Importing this package does not import rerun; a recorder does when it is
created."""

from .read import read_properties, read_rows, read_static, timeline_values
from .recorder import RerunRecorder
from .recover import recover
from .stream import check_recording_path, partial_path, to_numpy

__all__ = ["RerunRecorder", "check_recording_path", "partial_path", "read_properties", "read_rows",
           "read_static", "recover", "timeline_values", "to_numpy"]
