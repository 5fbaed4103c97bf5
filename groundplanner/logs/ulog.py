"""PX4 ULog (.ulg) -> FlightLog, read with pyulog.

Topics and fields used (uORB names; multi-instance topics: instance 0):

- motors on: vehicle_status.arming_state (2 = ARMED), else actuator_armed.armed;
- battery: battery_status.voltage_v (older logs: voltage_filtered_v), current_a (A, positive
  discharging; -1 = not measured);
- position: vehicle_global_position.lat, lon (deg), alt (m AMSL); else vehicle_local_position
  x, y, z (NED m) placed on the globe through its ref_lat, ref_lon, ref_alt when xy_global; else
  the GPS fixes with fix_type >= 3: vehicle_gps_position (older PX4: lat, lon degE7, alt mm) or
  sensor_gps (newer: latitude_deg, longitude_deg, altitude_msl_m);
- ground velocity: vehicle_local_position.vx, vy, vz (NED m/s), else vehicle_global_position
  vel_n, vel_e, vel_d (older logs), else the GPS's vel_n_m_s, vel_e_m_s, vel_d_m_s, else
  differentiated positions;
- wind: wind (windspeed_north, windspeed_east; newer PX4) or wind_estimate (older), the air
  mass's velocity over ground;
- airspeed: airspeed_validated.true_airspeed_m_s, else airspeed.true_airspeed_m_s into
  ``extra["airspeed_mps"]``;
- vehicle: the info fields sys_name and ver_hw. Payload and mission: not carried.

Time: each topic's ``timestamp`` (microseconds since boot).

pyulog stops silently at a message cut by the end of the file; to warn about it the reader
walks the ULog message framing (16-byte header, then messages of uint16 size + uint8 type +
size bytes, per the ULog file format specification) and checks that it ends with the file.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..frame import LocalFrame
from .assemble import Streams, assemble, existing_log, intervals_from_states
from .model import FlightLog

ARMING_STATE_ARMED = 2
_HEADER = b"ULog\x01\x12\x35"
_TOPICS = ["battery_status", "vehicle_global_position", "vehicle_local_position",
           "vehicle_gps_position", "sensor_gps", "wind",
           "wind_estimate", "airspeed_validated", "airspeed", "vehicle_status", "actuator_armed"]
_WHAT = {"battery": "battery_status.voltage_v", "current": "battery_status.current_a",
         "position": "vehicle_global_position, vehicle_local_position or vehicle_gps_position",
         "armed": "vehicle_status.arming_state or actuator_armed.armed"}


def framing_end(path: Path) -> tuple[int, int]:
    """(offset after the last whole message, file size), walking the ULog framing."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        f.seek(16)
        pos = 16
        while pos + 3 <= size:
            hdr = f.read(3)
            (n,) = struct.unpack("<H", hdr[:2])
            if pos + 3 + n > size:
                break
            f.seek(n, os.SEEK_CUR)
            pos += 3 + n
    return pos, size


def _topic(ulog, name: str):
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return d.data
    return None


def _instances(ulog, name: str) -> int:
    return len({d.multi_id for d in ulog.data_list if d.name == name})


def _gps(ulog):
    """(t_s, lat, lon, amsl, vel ENU or None) of the 3D fixes of the first GPS, or None."""
    for name in ("vehicle_gps_position", "sensor_gps"):
        g = _topic(ulog, name)
        if g is None or "fix_type" not in g:
            continue
        ok = np.asarray(g["fix_type"]) >= 3
        if "latitude_deg" in g:
            lat, lon, alt = _col(g, "latitude_deg"), _col(g, "longitude_deg"), _col(g, "altitude_msl_m")
        elif "lat" in g:
            lat, lon, alt = _col(g, "lat") * 1e-7, _col(g, "lon") * 1e-7, _col(g, "alt") * 1e-3
        else:
            continue
        vel = None
        if all(c in g for c in ("vel_n_m_s", "vel_e_m_s", "vel_d_m_s")):
            vel = np.column_stack([_col(g, "vel_e_m_s"), _col(g, "vel_n_m_s"), -_col(g, "vel_d_m_s")])
            if "vel_ned_valid" in g:
                vel[~np.asarray(g["vel_ned_valid"]).astype(bool)] = np.nan
            vel = vel[ok]
        return g["timestamp"][ok] * 1e-6, lat[ok], lon[ok], alt[ok], vel
    return None


def _col(data, *names):
    for n in names:
        if n in data:
            return np.asarray(data[n], float)
    return None


def read_ulog(path: str | os.PathLike) -> FlightLog:
    """Read a PX4 ULog into a FlightLog (topics: see the module docstring). A file cut
    mid-message is read to its last complete message, with a warning. Raises InputError (where =
    the file) when battery, position or a motors-on interval is missing."""
    from pyulog import ULog

    path, where = existing_log(path)
    with open(path, "rb") as f:
        if f.read(7) != _HEADER:
            raise InputError("not a ULog file (bad header)", where=where)
    try:
        ulog = ULog(str(path), message_name_filter_list=_TOPICS)
    except Exception as err:   # pyulog raises its own and struct errors on a malformed file
        raise InputError(f"the ULog cannot be read ({err})", where=where) from err
    warnings: list[str] = []
    end_ok, size = framing_end(path)
    if end_ok < size:
        warnings.append(f"the file is cut mid-record: the {size - end_ok} bytes after the last "
                        "complete message were not read")
    if ulog.file_corruption:
        warnings.append("pyulog found corrupt data in the file and skipped it")

    info = ulog.msg_info_dict
    vehicle = " ".join(str(info[k]) for k in ("sys_name", "ver_hw") if k in info) or None
    s = Streams(warnings=warnings, vehicle=vehicle)

    bat = _topic(ulog, "battery_status")
    if _instances(ulog, "battery_status") > 1:
        warnings.append(f"the log has {_instances(ulog, 'battery_status')} batteries; only the "
                        "first (battery_status instance 0) is read")
    if bat is not None:
        s.bat_t_s = bat["timestamp"] * 1e-6
        v = _col(bat, "voltage_v", "voltage_filtered_v")
        c = _col(bat, "current_a", "current_filtered_a")
        if v is not None:
            s.voltage_v = np.where(v > 0, v, np.nan)
        if c is not None:
            s.current_a = np.where(c == -1, np.nan, c)

    glob = _topic(ulog, "vehicle_global_position")
    loc = _topic(ulog, "vehicle_local_position")
    if glob is not None:
        s.pos_t_s = glob["timestamp"] * 1e-6
        s.lat_deg, s.lon_deg, s.amsl_m = (_col(glob, k) for k in ("lat", "lon", "alt"))
    elif loc is not None and "ref_lat" in loc and "xy_global" in loc:
        ok = loc["xy_global"].astype(bool) & loc.get("z_global", loc["xy_global"]).astype(bool)
        if ok.any():
            k = int(np.argmax(ok))
            ref = LocalFrame(float(loc["ref_lat"][k]), float(loc["ref_lon"][k]))
            lat, lon = ref.to_wgs84(np.asarray(loc["y"], float), np.asarray(loc["x"], float))
            s.pos_t_s = loc["timestamp"][ok] * 1e-6
            s.lat_deg, s.lon_deg = np.asarray(lat)[ok], np.asarray(lon)[ok]
            s.amsl_m = (float(loc["ref_alt"][k]) - np.asarray(loc["z"], float))[ok]
    gps = _gps(ulog)
    if s.pos_t_s is None and gps is not None:
        s.pos_t_s, s.lat_deg, s.lon_deg, s.amsl_m, _v = gps
    if loc is not None and all(c in loc for c in ("vx", "vy", "vz")):
        s.vel_t_s = loc["timestamp"] * 1e-6
        s.vel_enu_mps = np.column_stack([_col(loc, "vy"), _col(loc, "vx"), -_col(loc, "vz")])
    elif glob is not None and all(c in glob for c in ("vel_n", "vel_e", "vel_d")):
        s.vel_t_s = glob["timestamp"] * 1e-6
        s.vel_enu_mps = np.column_stack([_col(glob, "vel_e"), _col(glob, "vel_n"), -_col(glob, "vel_d")])
    elif gps is not None and gps[4] is not None:
        s.vel_t_s, s.vel_enu_mps = gps[0], gps[4]

    for name in ("wind", "wind_estimate"):
        w = _topic(ulog, name)
        if w is not None and "windspeed_north" in w:
            s.wind_t_s = w["timestamp"] * 1e-6
            e, n = _col(w, "windspeed_east"), _col(w, "windspeed_north")
            s.wind_enu_mps = np.column_stack([e, n, np.zeros_like(e)])
            break
    for name in ("airspeed_validated", "airspeed"):
        a = _topic(ulog, name)
        if a is not None and "true_airspeed_m_s" in a:
            s.series["airspeed_mps"] = (a["timestamp"] * 1e-6, _col(a, "true_airspeed_m_s"))
            break

    st = _topic(ulog, "vehicle_status")
    if st is not None and "arming_state" in st:
        s.armed = intervals_from_states(st["timestamp"] * 1e-6, st["arming_state"] == ARMING_STATE_ARMED)
    else:
        aa = _topic(ulog, "actuator_armed")
        if aa is not None and "armed" in aa:
            s.armed = intervals_from_states(aa["timestamp"] * 1e-6, aa["armed"].astype(bool))
    return assemble(where, s, what=_WHAT)
