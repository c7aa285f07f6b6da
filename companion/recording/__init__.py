"""Flight recording to Rerun, and reading recordings back (see ``docs/recording.md``).

``FlightRecorder`` / ``NullRecorder``: the enqueue-only recorder the service calls on its hot path.
``read_recording``: an ``.rrd`` back into numpy arrays per entity (with Rerun's own ``RrdReader``).
Rerun itself is imported only on the recorder's thread and inside the reader, never at import time here.
"""

from companion.recording._recorder import METRICS, FlightRecorder, NullRecorder

__all__ = ["METRICS", "FlightRecorder", "NullRecorder"]
