"""The HDF5 run log (``run.h5``): one schema, one writer, one reader.

``LogWriter`` appends rows in blocks during a run and leaves a readable log with a meaningful
``/status`` even when the process is killed; ``RunLog`` reads finished, crashed and running logs.
``provenance`` collects what a reviewer needs beyond the scenario; ``export`` writes a log as
robot-log-visualizer's ``.mat`` layout or as tidy CSV.
"""

from balancectl.log.reader import RunLog, dataset_digest
from balancectl.log.schema import FORMAT, FORMAT_VERSION, STATUSES, RunStatus, SignalSpec
from balancectl.log.writer import LogWriter

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "STATUSES",
    "LogWriter",
    "RunLog",
    "RunStatus",
    "SignalSpec",
    "dataset_digest",
]
