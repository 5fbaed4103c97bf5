"""QGC WPL 110 ``.waypoints``: the text mission format of Mission Planner, MAVProxy and QGroundControl.

One header line ``QGC WPL 110``, then one tab-separated row per item::

    seq  current  frame  command  param1  param2  param3  param4  x(lat)  y(lon)  z(alt)  autocontinue

Row 0 is the home position (frame 0 = MAV_FRAME_GLOBAL, altitude AMSL, current = 1), rows 1..n
are ``Mission.items`` (item seq k is written as row k + 1). The file carries neither geofence nor
rally points nor the .plan fields (cruise/hover speed, vehicle and firmware type): reading a
.waypoints gives those their Mission defaults. lat/lon are written with exactly 7 decimals from
the degE7 integers and read back through Decimal, so read(write(m)) keeps x/y bit-exact.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from .. import atomic
from ..errors import InputError
from ..textfile import read_text
from ..mission.items import MAV_FRAME_GLOBAL, MISSION_TYPE_MISSION, Mission, MissionItem
from ._numbers import e7_text, float_text, text_e7

HEADER = "QGC WPL 110"
N_FIELDS = 12


def dumps_waypoints(mission: Mission) -> str:
    """The .waypoints text of ``mission`` (home as row 0, then the mission items)."""
    rows = [HEADER]
    home = (0, 1, MAV_FRAME_GLOBAL, 16, 0.0, 0.0, 0.0, 0.0,
            e7_text(_home_e7(mission.home_lat_deg)), e7_text(_home_e7(mission.home_lon_deg)),
            float_text(mission.home_alt_m), 1)
    rows.append("\t".join(str(v) if not isinstance(v, float) else float_text(v) for v in home))
    for k, it in enumerate(mission.items):
        fields = [
            str(k + 1), str(int(it.current)), str(int(it.frame)), str(int(it.command)),
            float_text(it.param1), float_text(it.param2), float_text(it.param3), float_text(it.param4),
            e7_text(it.x), e7_text(it.y), float_text(it.z), str(int(it.autocontinue)),
        ]
        rows.append("\t".join(fields))
    return "\n".join(rows) + "\n"


def _home_e7(deg: float) -> int:
    return int(round(float(deg) * 1e7))


def write_waypoints(mission: Mission, path: str | os.PathLike) -> Path:
    """Write ``mission`` as QGC WPL 110 to ``path`` atomically."""
    return atomic.write_text(path, dumps_waypoints(mission))


def read_waypoints(path: str | os.PathLike) -> Mission:
    """Read a QGC WPL 110 file; InputError '<path>:<line>: ...' for anything malformed."""
    path = Path(path)
    text = read_text(path)
    return loads_waypoints(text, where=str(path))


def loads_waypoints(text: str, where: str = "<waypoints>") -> Mission:
    """Parse .waypoints text. Row 0 becomes home (its altitude is taken as AMSL)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        got = lines[0].strip()[:40] if lines else "an empty file"
        raise InputError(f'expected header "{HEADER}", got "{got}"', where=f"{where}:1")
    rows: list[tuple[int, list[str]]] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        fields = [f.strip() for f in fields]
        if fields and fields[-1] == "":
            fields = fields[:-1]
        if len(fields) != N_FIELDS:
            raise InputError(
                f"expected {N_FIELDS} tab-separated fields, got {len(fields)}", where=f"{where}:{lineno}"
            )
        rows.append((lineno, fields))
    if not rows:
        raise InputError("no home row (row 0) after the header", where=f"{where}:2")

    items: list[MissionItem] = []
    home = None
    for expected_seq, (lineno, f) in enumerate(rows):
        loc = f"{where}:{lineno}"
        seq = _int(f[0], "seq", loc)
        if seq != expected_seq:
            raise InputError(f"seq {seq} out of order, expected {expected_seq}", where=loc)
        current = _int(f[1], "current", loc)
        frame = _int(f[2], "frame", loc)
        command = _int(f[3], "command", loc)
        if not 0 <= command <= 65535:
            raise InputError(f"command {command} outside 0..65535", where=loc)
        if not 0 <= frame <= 255:
            raise InputError(f"frame {frame} outside 0..255", where=loc)
        params = [_float(f[4 + i], f"param{i + 1}", loc) for i in range(4)]
        x = _coord(f[8], "latitude (x)", 90, loc)
        y = _coord(f[9], "longitude (y)", 180, loc)
        z = _float(f[10], "altitude (z)", loc)
        autocontinue = _int(f[11], "autocontinue", loc)
        if autocontinue not in (0, 1) or current not in (0, 1):
            raise InputError("current and autocontinue must be 0 or 1", where=loc)
        if seq == 0:
            if not math.isfinite(z):
                raise InputError("home altitude must be finite", where=loc)
            home = (x / 1e7, y / 1e7, z)
            continue
        items.append(MissionItem(
            command=command, frame=frame, param1=params[0], param2=params[1], param3=params[2],
            param4=params[3], x=x, y=y, z=z, seq=seq - 1, current=current,
            autocontinue=autocontinue, mission_type=MISSION_TYPE_MISSION,
        ))
    assert home is not None
    return Mission(home_lat_deg=home[0], home_lon_deg=home[1], home_alt_m=home[2], items=tuple(items),
                   meta={"source": where, "format": "waypoints"})


def _int(text: str, name: str, where: str) -> int:
    try:
        return int(text)
    except ValueError:
        try:
            v = float(text)
        except ValueError:
            raise InputError(f'{name} "{text}" is not an integer', where=where) from None
        if not v.is_integer():
            raise InputError(f'{name} "{text}" is not an integer', where=where) from None
        return int(v)


def _float(text: str, name: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f'{name} "{text}" is not a number', where=where) from None


def _coord(text: str, name: str, limit: int, where: str) -> int:
    try:
        v = text_e7(text)
    except ValueError:
        raise InputError(f'{name} "{text}" is not a finite number', where=where) from None
    if abs(v) > limit * 10_000_000:
        raise InputError(f"{name} {text} outside [-{limit}, {limit}]", where=where)
    return v
