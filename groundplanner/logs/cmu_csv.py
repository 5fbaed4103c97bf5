"""Reader of the CMU DJI Matrice 100 delivery flights (Rodrigues et al. 2021), one CSV per flight.

Data set: Rodrigues, T. A., Patrikar, J., et al., "Data Collected with Package Delivery Quadcopter
Drone", Carnegie Mellon University, doi:10.1184/R1/12683453 (CC BY 4.0); article "In-flight
positional and energy use data set of a DJI Matrice 100 quadcopter for small package delivery",
Scientific Data 8, 155 (2021).

Columns (the authors' README): time (s), wind_speed (m/s), wind_angle (deg), battery_voltage (V),
battery_current (A), position_x = longitude, position_y = latitude, position_z = altitude AMSL (m),
orientation_x/_y/_z/_w (quaternion), velocity_x/_y/_z, angular_x/_y/_z, linear_acceleration_x/_y/_z.

Conventions found from the data (not stated by the authors; checked on the shared set, see
docs/energy.md "Calibration from flight logs"):

- orientation: the quaternion (x, y, z, w) rotates body axes into local ENU (x east, y north, z up).
- velocity_x/_y/_z: BODY-frame ground velocity (the nav/odom twist in the child frame). Rotated with
  the quaternion it matches differentiated positions to 0.1-0.5 m/s mean over cruise, against
  4-12 m/s when the components are taken as ENU or NED directly. ``vel_enu_mps`` is the rotated one.
- battery_current: positive when discharging in these CSVs (the raw ROS topic is negative); a log
  whose median current while airborne-like (|I| > 1 A) is negative is flipped, with a warning.
- wind_speed / wind_angle (FT205 ultrasonic anemometer on a mast): on the ground with motors off it
  reads the ambient wind; in flight it reads the apparent flow. ``wind_angle`` is a compass angle
  (degrees clockwise from magnetic north, NOT relative to the airframe) of the direction the flow
  comes FROM, i.e. the direction the vehicle moves through the air. With
  ``ANEMOMETER_OFFSET_DEG`` (magnetic declination at Pittsburgh plus mounting) the vehicle's
  air-relative velocity is ``air = ANEMOMETER_SCALE * wind_speed * (sin a, cos a)``, a = wind_angle + offset, east/
  north; its vertical part is taken from the ground velocity (the sensor is 2-D). Chosen by
  minimising the spread of ground velocity minus air velocity over the cruise legs of flights on
  all headings (the wind is steady over a two-minute flight): 10.3 m^2/s^2 against 61.7 for the
  best airframe-relative reading and 43.9 with no anemometer at all (25 flights). "Towards" with
  the offset turned by 180 deg is the same reading; the offset near the declination decides "from".

``read_cmu_parameters(path)`` reads the authors' parameters.csv; a row is passed to
``read_cmu_csv(path, parameters=row)`` for the commanded speed, payload (g -> kg, in a USPS Small
Flat Rate Box: the box is part of the stated payload mass) and the programmed altitude (a route
with several altitudes, e.g. R7's ``25-50-100-25``, gives a tuple).
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import zlib
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from .model import FlightLog

COLUMNS = ("time", "wind_speed", "wind_angle", "battery_voltage", "battery_current", "position_x",
           "position_y", "position_z", "orientation_x", "orientation_y", "orientation_z", "orientation_w",
           "velocity_x", "velocity_y", "velocity_z", "angular_x", "angular_y", "angular_z",
           "linear_acceleration_x", "linear_acceleration_y", "linear_acceleration_z")
_REQUIRED = ("time", "battery_voltage", "battery_current", "position_x", "position_y", "position_z")

# wind_angle + offset = compass direction of the vehicle's motion through the air (module doc);
# fitted on the shared set (docs/energy.md), close to Pittsburgh's magnetic declination (-9 deg)
# plus the sensor's mounting on the mast.
ANEMOMETER_OFFSET_DEG = -18.0
# The FT205 reads the apparent flow in the rotor wash partly: the air-relative speed is this
# fraction of the reading (fitted with the offset on the shared set; see docs/energy.md).
ANEMOMETER_SCALE = 0.8


def _decompress(raw: bytes, where: str, warnings: list[str]) -> str:
    if raw[:2] != b"\x1f\x8b":
        return raw.decode("utf-8", errors="replace")
    try:
        return gzip.decompress(raw).decode("utf-8", errors="replace")
    except (EOFError, OSError, zlib.error):
        # A gzip stream cut short: keep what decompresses (the reader then drops the cut record).
        d = zlib.decompressobj(16 + zlib.MAX_WBITS)
        try:
            text = d.decompress(raw)
        except zlib.error as err:
            raise InputError(f"not a readable gzip file ({err})", where=where) from None
        warnings.append(f"{where}: the gzip stream ends early; read the part before the cut.")
        return text.decode("utf-8", errors="replace")


def _float(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        return math.nan


def _number_or_list(value: Any) -> float | tuple[float, ...] | None:
    """A parameters.csv value: one number, several joined by '-' (R7's 25-50-100-25), or None."""
    if value is None:
        return None
    if isinstance(value, (tuple, list)):
        vals = tuple(_number_or_list(v) for v in value)
        return vals if vals and all(isinstance(v, float) for v in vals) else None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value) if math.isfinite(float(value)) else None
    text = str(value).strip()
    if not text or text.upper() == "NA":
        return None
    try:
        x = float(text)
        return x if math.isfinite(x) else None
    except ValueError:
        pass
    parts = [p.strip() for p in text.split("-")]
    try:
        vals = tuple(float(p) for p in parts if p)
    except ValueError:
        return None
    return vals if vals and all(math.isfinite(v) for v in vals) else None


def read_cmu_parameters(path: str | Path) -> dict[str, dict[str, Any]]:
    """parameters.csv of the data set -> {flight id: row} with typed values (see _number_or_list).

    Row keys: speed_mps, payload_kg, altitude_m (float, tuple for several altitudes, or None), date,
    local_time, route (all as in the file otherwise).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(f"cannot read parameters file ({err.strerror})", where=str(p)) from None
    rows = list(csv.DictReader(io.StringIO(text)))
    if not rows or "flight" not in rows[0]:
        raise InputError("parameters file has no 'flight' column", where=str(p))
    out: dict[str, dict[str, Any]] = {}
    for n, r in enumerate(rows, start=2):
        fid = (r.get("flight") or "").strip()
        if not fid:
            raise InputError("row without a flight id", where=f"{p}:{n}")
        payload = _number_or_list(r.get("payload"))
        speed = _number_or_list(r.get("speed"))
        out[fid] = {
            "flight": fid,
            "speed_mps": speed if isinstance(speed, float) else None,
            "payload_kg": payload / 1000.0 if isinstance(payload, float) else None,
            "altitude_m": _number_or_list(r.get("altitude")),
            "date": (r.get("date") or "").strip() or None,
            "local_time": (r.get("local_time") or "").strip() or None,
            "route": (r.get("route") or "").strip() or None,
        }
    return out


def _row_value(row: Mapping[str, Any], *keys: str):
    for k in keys:
        if k in row and row[k] is not None:
            return row[k]
    return None


def _params_from_row(row: Mapping[str, Any] | None) -> dict[str, Any]:
    """Accept a row of read_cmu_parameters or a raw csv.DictReader row (payload in grams)."""
    if row is None:
        return {}
    speed = _number_or_list(_row_value(row, "speed_mps", "speed"))
    if "payload_kg" in row:
        payload = _number_or_list(row["payload_kg"])
    else:
        g = _number_or_list(row.get("payload"))
        payload = g / 1000.0 if isinstance(g, float) else None
    return {
        "speed_mps": speed if isinstance(speed, float) else None,
        "payload_kg": payload if isinstance(payload, float) and payload >= 0 else None,
        "altitude_m": _number_or_list(_row_value(row, "altitude_m", "altitude")),
        "route": row.get("route"), "date": row.get("date"), "local_time": row.get("local_time"),
    }


def _parse_rows(text: str, where: str, warnings: list[str]) -> tuple[list[str], np.ndarray]:
    lines = text.split("\n")
    cut_last = not text.endswith("\n")   # a file cut mid-record: its last line is incomplete
    if lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise InputError("empty flight log", where=where)
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in _REQUIRED if c not in header]
    if missing:
        raise InputError(f"not a CMU M100 flight CSV: missing column(s) {', '.join(missing)}", where=where)
    ncol = len(header)
    body = lines[1:]
    if cut_last and body:
        warnings.append(f"{where}: the file ends inside record {len(body)} (line {len(body) + 1}); "
                        f"read up to the last complete record.")
        body.pop()
    data = np.full((len(body), ncol), np.nan)
    bad = 0
    keep = np.ones(len(body), dtype=bool)
    for i, line in enumerate(body):
        parts = line.split(",")
        if len(parts) != ncol:
            keep[i] = False
            bad += 1
            continue
        data[i] = [_float(s) for s in parts]
    if bad:
        warnings.append(f"{where}: skipped {bad} record(s) with a wrong number of fields.")
    return header, data[keep]


def read_cmu_csv(path: str | Path, parameters: Mapping[str, Any] | None = None) -> FlightLog:
    """One CMU M100 flight (plain or gzipped CSV) as a FlightLog (conventions: module doc, model.py).

    ``parameters``: that flight's row of parameters.csv (from read_cmu_parameters or a raw row);
    sets payload_kg, commanded_speed_mps and extra["altitude_m"], extra["route"], extra["date"].
    A file cut mid-record is read to its last complete record with a warning in ``warnings``.
    """
    p = Path(path)
    where = str(p)
    warnings: list[str] = []
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read flight log ({err.strerror})", where=where) from None
    header, data = _parse_rows(_decompress(raw, where, warnings), where, warnings)
    col = {h: data[:, i] for i, h in enumerate(header)}

    t = col["time"]
    fix = np.isfinite(col["position_x"]) & np.isfinite(col["position_y"]) & np.isfinite(col["position_z"]) \
        & ~((col["position_x"] == 0) & (col["position_y"] == 0))
    # The ground tests (A1-A3) ran indoors without a fix: every position is 0, 0, 0.
    no_fix = not fix.any()
    ok = np.isfinite(t) & (fix | no_fix)
    if no_fix:
        warnings.append(f"{where}: no position fix in the log; the vehicle is taken as standing still "
                        f"(position 0, altitude unknown).")
    elif not ok.all():
        warnings.append(f"{where}: dropped {int((~ok).sum())} record(s) without time or position.")
    order = np.argsort(t[ok], kind="stable")
    idx = np.flatnonzero(ok)[order]
    ts = t[idx]
    uniq = np.concatenate([[True], np.diff(ts) > 0]) if len(ts) else np.zeros(0, bool)
    if (~uniq).any():
        warnings.append(f"{where}: dropped {int((~uniq).sum())} record(s) with a repeated time stamp.")
    idx = idx[uniq]
    if len(idx) < 2:
        raise InputError("flight log has fewer than 2 records with a time stamp", where=where)
    c = {k: v[idx] for k, v in col.items()}
    t_s = c["time"] - c["time"][0]

    from ..frame import LocalFrame

    lat, lon, amsl = c["position_y"], c["position_x"], c["position_z"]
    if no_fix:
        origin = (math.nan, math.nan, math.nan)
        pos = np.zeros((len(t_s), 3))
        amsl = np.full(len(t_s), math.nan)
    else:
        origin = (float(lat[0]), float(lon[0]), float(amsl[0]))
        frame = LocalFrame(origin[0], origin[1])
        x, y = frame.to_local(lat, lon)
        pos = np.stack([np.asarray(x, float), np.asarray(y, float), amsl - origin[2]], axis=1)

    vel, vel_source, rot = _enu_velocity(c, t_s, pos)
    if vel_source == "differentiated":
        warnings.append(f"{where}: no usable orientation/velocity columns; velocity from differentiated positions.")

    current = c["battery_current"].copy()
    big = np.abs(current) > 1.0
    if big.sum() > 10 and np.median(current[big]) < 0:
        current = -current
        warnings.append(f"{where}: battery current was negative when discharging; sign flipped.")

    # air_scale: the rotor-wash factor in air_enu_mps; with the motors off (no wash) it does not apply
    extra: dict[str, Any] = {"no_position_fix": no_fix, "air_scale": ANEMOMETER_SCALE}
    air = None
    if "wind_speed" in c and "wind_angle" in c:
        ws, wa = c["wind_speed"], c["wind_angle"]
        extra["wind_speed"], extra["wind_angle"] = ws, wa
        if np.isfinite(ws).mean() > 0.5:
            a = np.radians(wa + ANEMOMETER_OFFSET_DEG)
            air = np.stack([ANEMOMETER_SCALE * ws * np.sin(a), ANEMOMETER_SCALE * ws * np.cos(a), vel[:, 2]], axis=1)
    if rot is not None:
        extra["quaternion_xyzw"] = np.stack([c[f"orientation_{k}"] for k in "xyzw"], axis=1)

    meta = _params_from_row(parameters)
    for k in ("altitude_m", "route", "date", "local_time"):
        if meta.get(k) is not None:
            extra[k] = meta[k]
    if parameters is not None and meta.get("altitude_m") is None:
        warnings.append(f"{where}: the parameters row has no usable altitude.")
    flight_id = p.name.split(".")[0]
    return FlightLog(
        source=where, t_s=t_s, pos_enu_m=pos, amsl_m=amsl.copy(), vel_enu_mps=vel,
        voltage_v=c["battery_voltage"].copy(), current_a=current, origin=origin, air_enu_mps=air,
        vel_source=vel_source, payload_kg=meta.get("payload_kg"), vehicle="dji-m100",
        commanded_speed_mps=meta.get("speed_mps"), mission=None, flight_id=flight_id, extra=extra,
        warnings=tuple(warnings),
    )


def _enu_velocity(c: dict[str, np.ndarray], t_s: np.ndarray, pos: np.ndarray):
    """Body-frame velocity rotated into ENU with the quaternion (module doc), else differentiated."""
    names = [f"orientation_{k}" for k in "xyzw"] + [f"velocity_{k}" for k in "xyz"]
    if all(n in c for n in names):
        q = np.stack([c[f"orientation_{k}"] for k in "xyzw"], axis=1)
        vb = np.stack([c[f"velocity_{k}"] for k in "xyz"], axis=1)
        norm = np.linalg.norm(q, axis=1)
        good = np.isfinite(norm) & (norm > 0.5) & np.all(np.isfinite(vb), axis=1)
        if good.mean() > 0.9:
            from scipy.spatial.transform import Rotation

            qq = np.where(good[:, None], q, np.array([0.0, 0.0, 0.0, 1.0]))
            rot = Rotation.from_quat(qq)
            v = rot.apply(np.where(good[:, None], vb, 0.0))
            if not good.all():
                d = differentiated_velocity(t_s, pos)
                v[~good] = d[~good]
            return v, "log", rot
    return differentiated_velocity(t_s, pos), "differentiated", None


def differentiated_velocity(t_s: np.ndarray, pos: np.ndarray, half_window_s: float = 1.0) -> np.ndarray:
    """(N, 3) central differences of positions over +-half_window_s (positions step at GNSS rate)."""
    i0 = np.searchsorted(t_s, t_s - half_window_s)
    i1 = np.clip(np.searchsorted(t_s, t_s + half_window_s, side="right") - 1, 0, len(t_s) - 1)
    dt = t_s[i1] - t_s[i0]
    dt = np.where(dt > 0, dt, np.inf)
    return (pos[i1] - pos[i0]) / dt[:, None]
