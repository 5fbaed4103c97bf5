"""Flight logs in, one normalised FlightLog out (see model.py for the conventions).

``read_log(path)`` picks the reader by suffix: .csv / .csv.gz (CMU dataset), .ulg (PX4),
.bin (ArduPilot DataFlash), .tlog (MAVLink telemetry). The readers import pymavlink / pyulog
when called, so importing this package stays cheap.
"""

from .model import FlightLog
from .reader import log_format, read_log

__all__ = ["FlightLog", "log_format", "read_log"]
