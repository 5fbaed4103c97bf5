"""``read_log(path)``: one entry point for every flight-log format, chosen by the file's suffix.

.csv / .csv.gz   the CMU M100 delivery-drone dataset (groundplanner.logs.cmu_csv)
.ulg             PX4 ULog (groundplanner.logs.ulog, through pyulog)
.bin             ArduPilot DataFlash (groundplanner.logs.dataflash, through pymavlink's DFReader)
.tlog            MAVLink telemetry log (groundplanner.logs.tlog, through pymavlink's mavlogfile)
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError
from .model import FlightLog

SUFFIXES = (".csv", ".csv.gz", ".ulg", ".bin", ".tlog")


def log_format(path: str | os.PathLike) -> str:
    """'csv', 'ulog', 'dataflash' or 'tlog' from the file name; InputError for anything else."""
    name = Path(path).name.lower()
    if name.endswith(".csv") or name.endswith(".csv.gz"):
        return "csv"
    for suffix, fmt in ((".ulg", "ulog"), (".bin", "dataflash"), (".tlog", "tlog")):
        if name.endswith(suffix):
            return fmt
    raise InputError(f"unknown flight-log format: the file name should end in one of "
                     f"{', '.join(SUFFIXES)}", where=str(path))


def read_log(path: str | os.PathLike, **kw) -> FlightLog:
    """Read any supported flight log into a FlightLog. Keyword arguments go to the CSV reader
    (e.g. ``parameters``, the dataset's flight parameters); the binary formats take none."""
    fmt = log_format(path)
    if fmt == "csv":
        from .cmu_csv import read_cmu_csv   # the dataset reader, written beside this module

        return read_cmu_csv(path, **kw)
    if kw:
        raise InputError(f"options {', '.join(sorted(kw))} apply to CSV logs only", where=str(path))
    if fmt == "ulog":
        from .ulog import read_ulog

        return read_ulog(path)
    if fmt == "dataflash":
        from .dataflash import read_dataflash

        return read_dataflash(path)
    from .tlog import read_tlog

    return read_tlog(path)
