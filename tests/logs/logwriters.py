"""Small flight logs written by the tests, in each format's own encoding.

- ULog through pyulog's writer (ULog.write_ulog). pyulog has no public API to build a log from
  scratch, so the ULog object is filled through its own classes (MessageFormat, the
  add-logged-message record, Data), as its parser would fill it, and written by write_ulog.
- .tlog: records of an 8-byte big-endian microsecond stamp + a packet encoded by pymavlink.
- DataFlash .bin: FMT records (0xA3 0x95 0x80, Type, Length, Name[4], Format[16], Columns[64])
  declaring each message, then records packed as declared.
"""

from __future__ import annotations

import struct

import numpy as np

# DataFlash format characters -> struct codes (the scaled ones are stored as integers)
_DF = {"Q": "Q", "q": "q", "f": "f", "d": "d", "i": "i", "I": "I", "L": "i", "e": "i", "E": "I",
       "h": "h", "H": "H", "c": "h", "C": "H", "b": "b", "B": "B", "M": "B", "n": "4s", "N": "16s",
       "Z": "64s"}
_DF_SCALE = {"L": 1e7, "e": 100.0, "E": 100.0, "c": 100.0, "C": 100.0}


# record starts of every whole file the writers saved (path -> offsets), for tests that cut
RECORD_STARTS: dict[str, list[int]] = {}


def cut_inside(data: bytes, starts: list[int], cut_at: float | None) -> bytes:
    """``data`` cut 5 bytes into the first record starting at or after ``cut_at`` of its length
    (as a log ends when the vehicle loses power mid-write); the whole of it for None."""
    if cut_at is None:
        return data
    start = next(s for s in starts if s >= cut_at * len(data))
    return data[:start + 5]


class DataFlashWriter:
    """``fmt(name, format, columns)`` declares a message; ``rec(name, **values)`` writes one
    (values in the units the reader gets: scaled fields are multiplied back here)."""

    def __init__(self):
        self.buf = bytearray()
        self._types: dict[str, tuple[int, str, list[str]]] = {}
        self._next = 0x81
        self.starts: list[int] = []

    def fmt(self, name: str, fmt: str, columns: str) -> None:
        length = 3 + struct.calcsize("<" + "".join(_DF[c] for c in fmt))
        tid = self._next
        self._next += 1
        self._types[name] = (tid, fmt, columns.split(","))
        self.starts.append(len(self.buf))
        self.buf += b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", tid, length, name.encode(),
                                                  fmt.encode(), columns.encode())

    def rec(self, name: str, **values) -> None:
        tid, fmt, cols = self._types[name]
        packed = []
        for c, col in zip(fmt, cols):
            v = values.get(col, 0)
            if c in _DF_SCALE:
                v = int(round(v * _DF_SCALE[c]))
            elif c in "nNZ":
                v = str(v).encode()
            elif c not in "fd":
                v = int(v)
            packed.append(v)
        self.starts.append(len(self.buf))
        self.buf += b"\xa3\x95" + bytes([tid]) + struct.pack("<" + "".join(_DF[c] for c in fmt), *packed)

    def save(self, path, cut_at: float | None = None) -> None:
        path.write_bytes(cut_inside(bytes(self.buf), self.starts, cut_at))
        RECORD_STARTS[str(path)] = list(self.starts)


def write_ulog(path, topics: dict[str, tuple[str, dict[str, np.ndarray]]],
               info: dict[str, str] | None = None, cut_at: float | None = None) -> None:
    """topics: name -> (format "uint64_t timestamp;float voltage_v;...", column arrays)."""
    from pyulog import ULog

    u = ULog(None)
    u._file_version = 1
    first = min(int(cols["timestamp"][0]) for _fmt, cols in topics.values())
    u._start_timestamp = first
    for name, (fmt, _cols) in topics.items():
        f = ULog.MessageFormat(f"{name}:{fmt}".encode(), None)
        u._message_formats[f.name] = f
    for msg_id, (name, (_fmt, cols)) in enumerate(topics.items()):
        add = ULog._MessageAddLogged(struct.pack("<BH", 0, msg_id) + name.encode(), None,
                                     u._message_formats)
        n = len(cols["timestamp"])
        arr = np.zeros(n, dtype=add.dtype)
        for k, v in cols.items():
            arr[k] = v
        add.buffer = bytearray(arr.tobytes())
        u._data_list.append(ULog.Data(add))
    for k, v in (info or {}).items():
        u._msg_info_dict[k] = v
        u._msg_info_dict_types[k] = f"char[{len(v)}]"
    u.write_ulog(str(path))
    if cut_at is not None:
        data = path.read_bytes()
        starts, pos = [], 16
        while pos + 3 <= len(data):     # the ULog framing: uint16 size, uint8 type, payload
            starts.append(pos)
            pos += 3 + struct.unpack("<H", data[pos:pos + 2])[0]
        path.write_bytes(cut_inside(data, starts, cut_at))


class TlogFile:
    """Records (8-byte big-endian microseconds + a packet pymavlink encoded) for a .tlog."""

    def __init__(self, system_id: int = 1, component_id: int = 1):
        from pymavlink.dialects.v20 import ardupilotmega

        self.buf = bytearray()
        self.starts: list[int] = []
        self.mav = ardupilotmega.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mod = ardupilotmega

    def add(self, t_unix_s: float, msg, mav=None) -> None:
        mav = mav or self.mav
        packet = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        self.starts.append(len(self.buf))
        self.buf += struct.pack(">Q", int(round(t_unix_s * 1e6))) + packet

    def save(self, path, cut_at: float | None = None) -> None:
        path.write_bytes(cut_inside(bytes(self.buf), self.starts, cut_at))
        RECORD_STARTS[str(path)] = list(self.starts)
