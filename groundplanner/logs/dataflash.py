"""ArduPilot DataFlash logs (.bin) -> FlightLog, read with pymavlink's ``DFReader_binary``.

A .bin is a stream of records, each 0xA3 0x95 <type> then the fields packed as that type's FMT
record (type 0x80) says; pymavlink applies the format's scalings (e.g. 'L' = degE7).

Fields used (ArduPilot names; the first instance / EKF core where a message has several):

- motors on: ARM.ArmState (1 armed, 0 disarmed), else EV.Id 10 (ARMED) / 11 (DISARMED);
- battery: BAT.Volt (V), BAT.Curr (A, positive discharging) of instance BAT.Inst 0 (or BAT.Instance);
- position: POS.Lat, POS.Lng, POS.Alt (EKF position, m AMSL), else GPS.Lat, GPS.Lng, GPS.Alt
  with GPS.Status >= 3 (3D fix);
- ground velocity: XKF1.VN, VE, VD (EKF3, core C 0; NKF1 for EKF2), else GPS.Spd, GPS.GCrs,
  GPS.VZ (VZ positive down), else differentiated positions;
- wind: XKF2.VWN, XKF2.VWE (EKF3 core 0; NKF2 for EKF2), the air mass's velocity over ground;
- ARSP.Airspeed (m/s, first sensor) into ``extra["airspeed_mps"]``;
- mission: CMD.CNum (seq), CId (command), Prm1..Prm4, Lat, Lng, Alt, Frame (when logged);
- vehicle: the firmware MSG ("ArduCopter V4.5.1 ...").

Time: TimeUS (microseconds since boot) of each record.
"""

from __future__ import annotations

import contextlib
import io
import os
import re

import numpy as np

from ..errors import InputError
from .assemble import Streams, assemble, existing_log, intervals_from_states
from .model import FlightLog

EV_ARMED, EV_DISARMED = 10, 11
_HEAD = b"\xa3\x95"
_FIRMWARE = re.compile(r"^(Ardu\w+|APM:\w+|Blimp|AntennaTracker)\b.*\bV?\d+\.\d+")
_TYPES = ["BAT", "POS", "GPS", "XKF1", "NKF1", "XKF2", "NKF2", "ARSP", "CMD", "ARM", "EV", "MSG"]

_WHAT = {"battery": "BAT.Volt", "current": "BAT.Curr", "position": "POS or GPS Lat/Lng/Alt",
         "armed": "ARM.ArmState or EV.Id"}


def _get(m, *names, default=None):
    for n in names:
        v = getattr(m, n, None)
        if v is not None:
            return v
    return default


def _first_instance(m, *names) -> bool:
    """True for the first battery / EKF core / sensor (instance fields 0 or absent)."""
    v = _get(m, *names, default=0)
    try:
        return int(v) == 0
    except (TypeError, ValueError):
        return True


def _last_record_end(reader) -> int:
    """File offset just after the last complete record, from DFReader's index of record starts
    (its read position is no guide: recv_match with a type filter jumps to the end)."""
    last, mtype = -1, None
    for t, offs in enumerate(reader.offsets):
        if offs and offs[-1] > last:
            last, mtype = offs[-1], t
    if mtype is None:
        return 0
    n = reader.formats[mtype].len
    return last + n if last + n <= reader.data_len else last


def read_dataflash(path: str | os.PathLike) -> FlightLog:
    """Read an ArduPilot DataFlash .bin into a FlightLog (fields: see the module docstring).
    A file cut mid-record is read to its last complete record, with a warning. Raises
    InputError (where = the file) when battery, position or a motors-on interval is missing."""
    from pymavlink import DFReader

    path, where = existing_log(path)
    if path.stat().st_size == 0:
        raise InputError("the log file is empty", where=where)
    warnings: list[str] = []
    # DFReader prints what it skipped; keep that as warnings instead of stray output
    chatter = io.StringIO()
    rows: dict[str, list] = {k: [] for k in ("bat", "pos", "gps", "xkf1", "nkf1", "xkf2", "nkf2",
                                             "arsp", "arm", "ev")}
    cmds: dict[int, dict] = {}
    other_batteries: set[int] = set()
    firmware = None
    with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
        try:
            reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
        except Exception as err:   # pymavlink raises bare Exceptions on a malformed header
            raise InputError(f"not a DataFlash log ({err})", where=where) from err
        try:
            for _ in range(reader.data_len + 1):     # each message consumes >= 3 bytes
                m = reader.recv_match(type=_TYPES)
                if m is None:
                    break
                name = m.get_type()
                t_us = _get(m, "TimeUS")
                if t_us is None:
                    continue
                t = float(t_us) * 1e-6
                if name == "BAT":
                    if _first_instance(m, "Inst", "Instance"):
                        rows["bat"].append((t, _get(m, "Volt", default=np.nan),
                                            _get(m, "Curr", default=np.nan)))
                    else:
                        other_batteries.add(int(_get(m, "Inst", "Instance")))
                elif name == "POS":
                    rows["pos"].append((t, m.Lat, m.Lng, m.Alt))
                elif name == "GPS":
                    if _first_instance(m, "I", "Instance") and _get(m, "Status", default=0) >= 3:
                        spd, crs = _get(m, "Spd", default=np.nan), np.radians(_get(m, "GCrs", default=np.nan))
                        rows["gps"].append((t, m.Lat, m.Lng, m.Alt, spd * np.sin(crs),
                                            spd * np.cos(crs), -_get(m, "VZ", default=np.nan)))
                elif name in ("XKF1", "NKF1"):
                    if _first_instance(m, "C"):
                        rows[name.lower()].append((t, m.VE, m.VN, -m.VD))
                elif name in ("XKF2", "NKF2"):
                    if _first_instance(m, "C"):
                        rows[name.lower()].append((t, m.VWE, m.VWN, 0.0))
                elif name == "ARSP":
                    if _first_instance(m, "I", "Instance"):
                        rows["arsp"].append((t, _get(m, "Airspeed", default=np.nan)))
                elif name == "ARM":
                    rows["arm"].append((t, bool(_get(m, "ArmState", default=0))))
                elif name == "EV":
                    if m.Id in (EV_ARMED, EV_DISARMED):
                        rows["ev"].append((t, m.Id == EV_ARMED))
                elif name == "CMD":
                    seq = int(m.CNum)
                    cmds[seq] = {"seq": seq, "frame": int(_get(m, "Frame", default=0)),
                                 "command": int(m.CId), "param1": float(m.Prm1),
                                 "param2": float(m.Prm2), "param3": float(m.Prm3),
                                 "param4": float(m.Prm4), "x": float(m.Lat), "y": float(m.Lng),
                                 "z": float(m.Alt)}
                elif name == "MSG" and firmware is None:
                    text = str(_get(m, "Message", default="")).strip()
                    if _FIRMWARE.match(text):
                        firmware = text
            size = reader.data_len
            end_ok = _last_record_end(reader)
            tail = bytes(reader.data_map[end_ok:end_ok + 2]) if end_ok < size else b""
        finally:
            with contextlib.suppress(Exception):
                reader.data_map.close()
                reader.filehandle.close()
    for line in chatter.getvalue().splitlines()[:3]:
        if line.strip():
            warnings.append(f"pymavlink: {line.strip()}")
    if end_ok < size:
        if tail.startswith(_HEAD[:len(tail)]):
            warnings.append(f"the file is cut mid-record: the {size - end_ok} bytes after the last "
                            "complete record were not read")
        else:
            warnings.append(f"{size - end_ok} bytes at the end of the file are not a record and "
                            "were not read")

    if other_batteries:
        warnings.append(f"the log has {1 + len(other_batteries)} batteries; only the first "
                        "(BAT.Inst 0) is read")
    s = Streams(warnings=warnings, vehicle=firmware)
    bat = np.asarray(rows["bat"], float).reshape(-1, 3)
    s.bat_t_s, s.voltage_v, s.current_a = bat[:, 0], bat[:, 1], bat[:, 2]
    if rows["pos"]:
        p = np.asarray(rows["pos"], float)
    else:
        p = np.asarray(rows["gps"], float).reshape(-1, 7)[:, :4]
    if p.size:
        s.pos_t_s, s.lat_deg, s.lon_deg, s.amsl_m = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    vel = rows["xkf1"] or rows["nkf1"]
    if vel:
        v = np.asarray(vel, float)
        s.vel_t_s, s.vel_enu_mps = v[:, 0], v[:, 1:4]
    elif rows["gps"]:
        g = np.asarray(rows["gps"], float)
        s.vel_t_s, s.vel_enu_mps = g[:, 0], g[:, 4:7]
    wind = rows["xkf2"] or rows["nkf2"]
    if wind:
        w = np.asarray(wind, float)
        s.wind_t_s, s.wind_enu_mps = w[:, 0], w[:, 1:4]
    if rows["arsp"]:
        a = np.asarray(rows["arsp"], float)
        s.series["airspeed_mps"] = (a[:, 0], a[:, 1])
    states = rows["arm"] or rows["ev"]
    s.armed = intervals_from_states([r[0] for r in states], [r[1] for r in states]) if states else None
    if cmds:
        s.mission = [cmds[k] for k in sorted(cmds)]
    return assemble(where, s, what=_WHAT)
