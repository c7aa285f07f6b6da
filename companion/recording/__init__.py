"""Flight recording to Rerun, and reading recordings back (see ``docs/recording.md``).

``FlightRecorder`` / ``NullRecorder``: the enqueue-only recorder the service calls on its hot path.
``read_recording``: an ``.rrd`` back into numpy arrays per entity (with Rerun's own ``RrdReader``).
``write_report``: PNGs and a Markdown summary from a recording alone (``companion report``).
Rerun and matplotlib are imported only when used (on the recorder's thread, in the reader and the report).
"""

from companion.recording._reader import EntityData, Recording, read_recording
from companion.recording._recorder import METRICS, FlightRecorder, NullRecorder
from companion.recording._report import Report, write_report

__all__ = [
    "METRICS",
    "EntityData",
    "FlightRecorder",
    "NullRecorder",
    "Recording",
    "Report",
    "read_recording",
    "write_report",
]
