"""MAVLink telemetry logs (.tlog): read into a FlightLog, and write (the SITL's ``--tlog``).

Format (as MAVProxy, QGroundControl and Mission Planner write it): a sequence of records, each an
8-byte big-endian unsigned count of microseconds since the UNIX epoch followed by one MAVLink
packet exactly as it went over the wire (v1 or v2, signed or not). Read with pymavlink's
``mavutil.mavlogfile``.

Fields used (ardupilotmega dialect, MAVLink units):

- motors on: HEARTBEAT.base_mode & MAV_MODE_FLAG_SAFETY_ARMED (128) of the vehicle (the first
  system whose HEARTBEAT names an autopilot, i.e. autopilot != MAV_AUTOPILOT_INVALID);
- battery: BATTERY_STATUS (battery ``id`` of the first one seen) voltages[] mV summed over the
  cells reported (UINT16_MAX = none) plus voltages_ext[] (0 = none), current_battery cA (-1 =
  unknown); SYS_STATUS voltage_battery mV / current_battery cA when the log has no usable
  BATTERY_STATUS. Current positive when discharging (MAVLink's sign).
- position and ground velocity: GLOBAL_POSITION_INT (lat, lon degE7, alt mm AMSL, vx north, vy
  east, vz down, cm/s); GPS_RAW_INT (fix_type >= 3) when there is no GLOBAL_POSITION_INT
  (velocity then differentiated).
- wind: WIND (ArduPilot: direction the wind comes from, deg; speed m/s; speed_z m/s down) or
  WIND_COV (wind_x north, wind_y east, wind_z down, m/s), giving air-relative velocity.
- mission: MISSION_COUNT, MISSION_ITEM_INT / MISSION_ITEM, MISSION_ACK of mission_type 0 (an
  upload or a download): the last complete transfer (see _Missions).
- vehicle: the autopilot's firmware STATUSTEXT ("ArduCopter V4.5.1 ...") or else the
  HEARTBEAT's MAV_TYPE name.

Time: the record stamps (seconds), the same clock for every message. They are when the ground
station received each packet, so a laggy link bunches them (the vehicle's time_boot_ms is not
used: BATTERY_STATUS and SYS_STATUS carry no time of their own).
"""

from __future__ import annotations

import os
import re
import struct
import tempfile
from pathlib import Path

import numpy as np

from .assemble import Streams, assemble, existing_log, intervals_from_states
from .model import FlightLog

MAV_AUTOPILOT_INVALID = 8
MAV_MODE_FLAG_SAFETY_ARMED = 128
UINT16_MAX = 65535
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})   # MAV_FRAME_GLOBAL* (x, y are lat, lon)
_FIRMWARE = re.compile(r"^(Ardu\w+|APM:\w+|PX4\w*|Blimp|AntennaTracker)\b.*\bV?\d+\.\d+")

_WHAT = {"battery": "BATTERY_STATUS.voltages or SYS_STATUS.voltage_battery",
         "current": "BATTERY_STATUS.current_battery or SYS_STATUS.current_battery",
         "position": "GLOBAL_POSITION_INT or GPS_RAW_INT",
         "armed": "HEARTBEAT.base_mode"}


def _dialect():
    os.environ.setdefault("MAVLINK20", "1")   # before pymavlink picks its wire protocol
    from pymavlink import mavutil

    mavutil.set_dialect("ardupilotmega")
    return mavutil


def _battery_volts(msg) -> float:
    cells = [v for v in msg.voltages if v != UINT16_MAX]
    if not any(cells):
        cells = []                  # all zero: no voltage measured
    ext = [v for v in getattr(msg, "voltages_ext", ()) or () if v not in (0, UINT16_MAX)]
    if not cells and not ext:
        return float("nan")
    return (sum(cells) + sum(ext)) / 1000.0


def _mission_dict(msg) -> dict:
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM_INT" and msg.frame in GLOBAL_FRAMES:
        x, y = x / 1e7, y / 1e7
    return {"seq": int(msg.seq), "frame": int(msg.frame), "command": int(msg.command),
            "param1": float(msg.param1), "param2": float(msg.param2),
            "param3": float(msg.param3), "param4": float(msg.param4),
            "x": float(x), "y": float(y), "z": float(msg.z),
            "autocontinue": int(msg.autocontinue)}


class _Missions:
    """Follows mission transfers as the mission protocol frames them: MISSION_COUNT from the
    sender, items seq 0..count-1 from that same system, MISSION_ACK at the end. Items outside
    a transfer (e.g. ArduPilot's guided-target MISSION_ITEM) or contradicting one already
    received are not part of it. ``result``: the last complete transfer, else the items of an
    incomplete one with a warning."""

    def __init__(self):
        self.count: int | None = None
        self.src: int | None = None
        self.kind: str | None = None
        self.items: dict[int, dict] = {}
        self.complete: list[dict] | None = None
        self.incomplete: dict[int, dict] = {}
        self.stray = 0

    def on_count(self, msg) -> None:
        if getattr(msg, "mission_type", 0) != 0:
            return
        self._close()
        self.count, self.src, self.kind, self.items = int(msg.count), msg.get_srcSystem(), None, {}

    def on_ack(self, msg) -> None:
        if getattr(msg, "mission_type", 0) == 0:
            self._close()

    def on_item(self, msg) -> None:
        if getattr(msg, "mission_type", 0) != 0:
            return
        item, seq = _mission_dict(msg), int(msg.seq)
        if (self.count is None or msg.get_srcSystem() != self.src or seq >= self.count
                or (self.kind is not None and msg.get_type() != self.kind)
                or (seq in self.items and self.items[seq] != item)):
            self.stray += 1
            return
        self.kind = msg.get_type()
        self.items[seq] = item
        if len(self.items) == self.count:
            self._close()

    def _close(self) -> None:
        if self.count is None:
            return
        if self.count > 0 and len(self.items) == self.count:
            self.complete = [self.items[k] for k in range(self.count)]
            self.incomplete = {}
        elif self.items:
            self.incomplete = dict(self.items)
        self.count, self.src, self.kind, self.items = None, None, None, {}

    def result(self, warnings: list[str]) -> list[dict] | None:
        self._close()
        if self.complete is not None:
            if self.incomplete:
                warnings.append("a later mission transfer in the log is incomplete; the last "
                                "complete one is returned")
            return self.complete
        if self.incomplete:
            warnings.append(f"the log carries {len(self.incomplete)} mission items of an "
                            "incomplete transfer; they are returned as they are")
            return [self.incomplete[k] for k in sorted(self.incomplete)]
        return None


def read_tlog(path: str | os.PathLike) -> FlightLog:
    """Read a MAVLink .tlog into a FlightLog (see the module docstring for the fields used).
    A file cut mid-record is read to its last complete record, with a warning. Raises
    InputError (where = the file) when battery, position or a motors-on interval is missing."""
    path, where = existing_log(path)
    mavutil = _dialect()
    conn = mavutil.mavlogfile(str(path), robust_parsing=True)
    warnings: list[str] = []
    vehicle_sys: int | None = None
    vehicle_comp: int | None = None
    vehicle_name: str | None = None
    firmware: str | None = None
    hb_t, hb_armed = [], []
    bat_id = None
    other_batteries: set[int] = set()
    bat_rows, sys_rows, gpi_rows, gps_rows, wind_rows = [], [], [], [], []
    missions = _Missions()
    bad = 0
    end_ok = 0                      # file offset just after the last complete record
    try:
        size = os.path.getsize(path)
        # bounded by the file: every pass consumes at least one byte
        for _ in range(size + 1):
            msg = conn.recv_msg()
            if msg is None:
                break
            mav = conn.mav
            end_ok = conn.f.tell() - (len(mav.buf) - mav.buf_index)
            t = msg.get_type()
            if t == "BAD_DATA":
                bad += 1
                continue
            ts = float(msg._timestamp)
            src = msg.get_srcSystem()
            if t == "HEARTBEAT":
                if vehicle_sys is None and msg.autopilot != MAV_AUTOPILOT_INVALID:
                    vehicle_sys, vehicle_comp = src, msg.get_srcComponent()
                    enum = mavutil.mavlink.enums["MAV_TYPE"].get(msg.type)
                    vehicle_name = enum.name if enum is not None else f"MAV_TYPE {msg.type}"
                if src == vehicle_sys and msg.get_srcComponent() == vehicle_comp:
                    hb_t.append(ts)
                    hb_armed.append(bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED))
                continue
            if t == "MISSION_COUNT":
                missions.on_count(msg)
                continue
            if t == "MISSION_ACK":
                missions.on_ack(msg)
                continue
            if t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                missions.on_item(msg)
                continue
            if vehicle_sys is not None and src != vehicle_sys:
                continue
            if t == "BATTERY_STATUS":
                if bat_id is None:
                    bat_id = msg.id
                if msg.id == bat_id:
                    cur = msg.current_battery
                    bat_rows.append((ts, _battery_volts(msg), cur / 100.0 if cur != -1 else np.nan))
                else:
                    other_batteries.add(msg.id)
            elif t == "SYS_STATUS":
                v, cur = msg.voltage_battery, msg.current_battery
                sys_rows.append((ts, v / 1000.0 if 0 < v < UINT16_MAX else np.nan,
                                 cur / 100.0 if cur != -1 else np.nan))
            elif t == "GLOBAL_POSITION_INT":
                if msg.lat == 0 and msg.lon == 0:
                    continue            # no position yet
                gpi_rows.append((ts, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0,
                                 msg.vy / 100.0, msg.vx / 100.0, -msg.vz / 100.0))
            elif t == "GPS_RAW_INT":
                if msg.fix_type >= 3:
                    gps_rows.append((ts, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0))
            elif t == "WIND":
                d = np.radians(msg.direction)
                wind_rows.append((ts, -msg.speed * np.sin(d), -msg.speed * np.cos(d), -msg.speed_z))
            elif t == "WIND_COV":
                wind_rows.append((ts, msg.wind_y, msg.wind_x, -msg.wind_z))
            elif t == "STATUSTEXT" and firmware is None:
                text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
                if _FIRMWARE.match(text.strip()):
                    firmware = text.strip()
    finally:
        conn.close()
    if end_ok < size:
        warnings.append(f"the file is cut mid-record: the {size - end_ok} bytes after the last "
                        "complete record were not read")
    if bad:
        warnings.append(f"{bad} corrupt MAVLink packets were skipped")

    if other_batteries:
        warnings.append(f"the log has {1 + len(other_batteries)} batteries; only the first seen "
                        f"(BATTERY_STATUS.id {bat_id}) is read")
    s = Streams(warnings=warnings, vehicle=firmware or vehicle_name)
    s.mission = missions.result(warnings)
    b = np.asarray(bat_rows, float).reshape(-1, 3)
    if not (np.isfinite(b[:, 1]).any() and np.isfinite(b[:, 2]).any()):
        b = np.asarray(sys_rows, float).reshape(-1, 3)
    s.bat_t_s, s.voltage_v, s.current_a = b[:, 0], b[:, 1], b[:, 2]
    if gpi_rows:
        g = np.asarray(gpi_rows, float)
        s.pos_t_s, s.lat_deg, s.lon_deg, s.amsl_m = g[:, 0], g[:, 1], g[:, 2], g[:, 3]
        s.vel_t_s, s.vel_enu_mps = g[:, 0], g[:, 4:7]
    elif gps_rows:
        g = np.asarray(gps_rows, float)
        s.pos_t_s, s.lat_deg, s.lon_deg, s.amsl_m = g[:, 0], g[:, 1], g[:, 2], g[:, 3]
    if wind_rows:
        w = np.asarray(wind_rows, float)
        s.wind_t_s, s.wind_enu_mps = w[:, 0], w[:, 1:4]
    s.armed = intervals_from_states(hb_t, hb_armed) if hb_t else None
    return assemble(where, s, what=_WHAT)


class _Capture:
    """The 'file' a pymavlink MAVLink encoder sends into: keeps the last packet's bytes."""

    def __init__(self):
        self.buf = b""

    def write(self, buf) -> None:
        self.buf = bytes(buf)


class TlogWriter:
    """Write a .tlog: ``write(t_unix_s, msg)`` appends a message as it went over the wire (a
    pymavlink message already packed, e.g. one sent or received); ``send(t_unix_s, msg)``
    encodes a new message with this writer's own MAVLink sequence (system / component ids
    given here), for messages that only the log carries. Written to a temp file beside
    ``path`` and renamed onto it by ``close()``, so a failed run leaves no half-written log
    under the final name."""

    def __init__(self, path: str | os.PathLike, *, system_id: int = 1, component_id: int = 1):
        from pymavlink.dialects.v20 import ardupilotmega

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        self._tmp = Path(tmp)
        self._f = os.fdopen(fd, "wb")
        self._cap = _Capture()
        self.mav = ardupilotmega.MAVLink(self._cap, srcSystem=system_id, srcComponent=component_id)
        self.records = 0

    def write_packet(self, t_unix_s: float, packet: bytes) -> None:
        self._f.write(struct.pack(">Q", max(0, int(round(t_unix_s * 1e6)))) + bytes(packet))
        self.records += 1

    def write(self, t_unix_s: float, msg) -> None:
        buf = msg.get_msgbuf()
        if buf:
            self.write_packet(t_unix_s, buf)

    def send(self, t_unix_s: float, msg) -> None:
        self.mav.send(msg)
        self.write_packet(t_unix_s, self._cap.buf)

    def close(self) -> None:
        if self._f.closed:
            return
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()
        os.replace(self._tmp, self.path)

    def discard(self) -> None:
        if not self._f.closed:
            self._f.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()
