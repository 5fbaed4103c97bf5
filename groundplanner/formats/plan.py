"""QGroundControl ``.plan`` (JSON, fileType "Plan", version 1).

Layout written (and read)::

    {"fileType": "Plan", "version": 1, "groundStation": "groundplanner",
     "mission": {"version": 2, "firmwareType": <MAV_AUTOPILOT>, "vehicleType": <MAV_TYPE>,
                 "cruiseSpeed": m/s, "hoverSpeed": m/s, "globalPlanAltitudeMode": 1 (relative; 2 AMSL, 4 terrain frame, 0 mixed),
                 "plannedHomePosition": [lat, lon, alt AMSL],
                 "items": [{"type": "SimpleItem", "command", "frame", "autoContinue", "doJumpId",
                            "params": [p1, p2, p3, p4, lat|x, lon|y, z]}, ...]},
     "geoFence": {"version": 2,
                  "polygons": [{"version": 1, "inclusion": bool, "polygon": [[lat, lon], ...]}],
                  "circles": [{"version": 1, "inclusion": bool,
                               "circle": {"center": [lat, lon], "radius": m}}]},
     "rallyPoints": {"version": 2, "points": [[lat, lon, alt], ...]}}

Mission item params 5/6 are latitude/longitude in degrees (x/1e7), except in MAV_FRAME_MISSION
(2), where QGC and MAVSDK keep them raw. NaN params are written as null (QGC's convention).

Fence and rally items are implied by the .plan structure, so only their canonical form survives a
round trip: polygon vertices (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_*) in frame 0 with param1 = vertex
count, all polygons before all circles (MAV_CMD_NAV_FENCE_CIRCLE_*, frame 0, param1 = radius);
rally points MAV_CMD_NAV_RALLY_POINT in frame 3 with zero params. This is what build_mission
produces and what MAVSDK's importer returns. Item ``current`` is not stored (read back as 0).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from .. import atomic
from ..errors import InputError
from ..textfile import read_text
from ..mission import commands as C
from ..mission.items import (
    MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_MISSION, MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION, MISSION_TYPE_RALLY, Mission, MissionItem,
)
from ._numbers import float_e7, json_number

_POLY = (C.FENCE_POLYGON_VERTEX_INCLUSION, C.FENCE_POLYGON_VERTEX_EXCLUSION)
_CIRCLE = (C.FENCE_CIRCLE_INCLUSION, C.FENCE_CIRCLE_EXCLUSION)


def _deg(v_e7: int) -> float:
    return v_e7 / 1e7


def plan_dict(mission: Mission) -> dict[str, Any]:
    """The .plan JSON object of ``mission``; InputError if its fence cannot be expressed in .plan."""
    items = []
    for k, it in enumerate(mission.items):
        if it.frame == MAV_FRAME_MISSION:
            x, y = it.x, it.y
        else:
            x, y = _deg(it.x), _deg(it.y)
        items.append({
            "type": "SimpleItem",
            "autoContinue": bool(it.autocontinue),
            "command": int(it.command),
            "doJumpId": k + 1,
            "frame": int(it.frame),
            "params": [json_number(it.param1), json_number(it.param2), json_number(it.param3), json_number(it.param4), x, y, json_number(it.z)],
        })
    polygons, circles = _fence_groups(mission.fence)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "groundplanner",
        "mission": {
            "version": 2,
            "firmwareType": int(mission.autopilot),
            "vehicleType": int(mission.mav_type),
            "cruiseSpeed": float(mission.cruise_speed_mps),
            "hoverSpeed": float(mission.hover_speed_mps),
            "globalPlanAltitudeMode": plan_altitude_mode(mission),
            "plannedHomePosition": [float(mission.home_lat_deg), float(mission.home_lon_deg),
                                    float(mission.home_alt_m)],
            "items": items,
        },
        "geoFence": {"version": 2, "polygons": polygons, "circles": circles},
        "rallyPoints": {
            "version": 2,
            "points": [[_deg(r.x), _deg(r.y), float(r.z)] for r in mission.rally],
        },
    }


#: QGroundControl's AltitudeMode (QGroundControlQmlGlobal::AltMode): Mixed 0, Relative 1,
#: Absolute (AMSL) 2, CalcAboveTerrain 3, TerrainFrame 4
QGC_ALT_MODE = {"relative": 1, "amsl": 2, "terrain": 4}
QGC_ALT_MODE_MIXED = 0


def plan_altitude_mode(mission: Mission) -> int:
    """globalPlanAltitudeMode of the .plan: the mode of the flown items' frames, Mixed when they
    differ (QGC then takes each item's frame). Relative (1) for a mission without flown items."""
    from ..mission.frames import frame_kind

    kinds = {frame_kind(it.frame) for it in mission.items if it.x != 0 or it.y != 0} - {None}
    if not kinds:
        return QGC_ALT_MODE["relative"]
    return QGC_ALT_MODE[kinds.pop()] if len(kinds) == 1 else QGC_ALT_MODE_MIXED


def _fence_groups(fence) -> tuple[list, list]:
    polygons: list[dict] = []
    circles: list[dict] = []
    i = 0
    fence = list(fence)
    while i < len(fence):
        it = fence[i]
        if it.command in _POLY:
            n = int(it.param1)
            group = fence[i:i + n]
            if n < 3 or len(group) != n or any(g.command != it.command or int(g.param1) != n for g in group):
                raise InputError(
                    f"fence item {i}: polygon vertex count param1={it.param1} does not match the "
                    "following vertices; .plan needs whole polygons", where="fence")
            polygons.append({
                "version": 1,
                "inclusion": it.command == C.FENCE_POLYGON_VERTEX_INCLUSION,
                "polygon": [[_deg(g.x), _deg(g.y)] for g in group],
            })
            i += n
        elif it.command in _CIRCLE:
            circles.append({
                "version": 1,
                "inclusion": it.command == C.FENCE_CIRCLE_INCLUSION,
                "circle": {"center": [_deg(it.x), _deg(it.y)], "radius": float(it.param1)},
            })
            i += 1
        else:
            raise InputError(f"fence item {i}: command {it.command} is not a fence vertex or circle",
                             where="fence")
    return polygons, circles


def dumps_plan(mission: Mission) -> str:
    return json.dumps(plan_dict(mission), indent=2, allow_nan=False) + "\n"


def write_plan(mission: Mission, path: str | os.PathLike) -> Path:
    """Write ``mission`` as a QGroundControl .plan to ``path`` atomically."""
    return atomic.write_text(path, dumps_plan(mission))


def read_plan(path: str | os.PathLike) -> Mission:
    path = Path(path)
    text = read_text(path)
    return loads_plan(text, where=str(path))


def loads_plan(text: str, where: str = "<plan>") -> Mission:
    """Parse .plan JSON; InputError '<file>: $.json.path: what is wrong' when malformed."""
    try:
        root = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"invalid JSON at line {err.lineno} column {err.colno}: {err.msg}",
                         where=where) from None
    return plan_from_dict(root, where=where)


class _Reader:
    def __init__(self, where: str):
        self.where = where

    def fail(self, jpath: str, msg: str) -> None:
        raise InputError(f"{jpath}: {msg}", where=self.where)

    def get(self, obj: Any, key: str, jpath: str, kind, required: bool = True, default=None):
        if not isinstance(obj, dict):
            self.fail(jpath, "expected an object")
        if key not in obj:
            if required:
                self.fail(f"{jpath}.{key}", "missing")
            return default
        return self.check(obj[key], f"{jpath}.{key}", kind)

    def check(self, v: Any, jpath: str, kind):
        if kind == "number":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                self.fail(jpath, f"expected a finite number, got {json.dumps(v)[:30]}")
            return float(v)
        if kind == "number|null":
            if v is None:
                return math.nan
            return self.check(v, jpath, "number")
        if kind == "int":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not float(v).is_integer():
                self.fail(jpath, f"expected an integer, got {json.dumps(v)[:30]}")
            return int(v)
        if kind == "bool":
            if not isinstance(v, bool):
                self.fail(jpath, f"expected true or false, got {json.dumps(v)[:30]}")
            return v
        if kind == "list":
            if not isinstance(v, list):
                self.fail(jpath, "expected an array")
            return v
        if kind == "dict":
            if not isinstance(v, dict):
                self.fail(jpath, "expected an object")
            return v
        if kind == "str":
            if not isinstance(v, str):
                self.fail(jpath, "expected a string")
            return v
        raise AssertionError(kind)

    def latlon(self, v: Any, jpath: str, n: int) -> list[float]:
        arr = self.check(v, jpath, "list")
        if len(arr) != n:
            self.fail(jpath, f"expected [{'lat, lon' + (', alt' if n == 3 else '')}], got {len(arr)} numbers")
        vals = [self.check(a, f"{jpath}[{i}]", "number") for i, a in enumerate(arr)]
        if not -90 <= vals[0] <= 90:
            self.fail(f"{jpath}[0]", f"latitude {vals[0]} outside [-90, 90]")
        if not -180 <= vals[1] <= 180:
            self.fail(f"{jpath}[1]", f"longitude {vals[1]} outside [-180, 180]")
        return vals


def plan_from_dict(root: Any, where: str = "<plan>") -> Mission:
    r = _Reader(where)
    r.check(root, "$", "dict")
    if r.get(root, "fileType", "$", "str") != "Plan":
        r.fail("$.fileType", "expected \"Plan\"")
    if r.get(root, "version", "$", "int") != 1:
        r.fail("$.version", "only .plan version 1 is supported")
    mis = r.get(root, "mission", "$", "dict")
    if r.get(mis, "version", "$.mission", "int") != 2:
        r.fail("$.mission.version", "only mission version 2 is supported")
    home = r.latlon(r.get(mis, "plannedHomePosition", "$.mission", "list"), "$.mission.plannedHomePosition", 3)
    items: list[MissionItem] = []
    for k, js in enumerate(r.get(mis, "items", "$.mission", "list")):
        jp = f"$.mission.items[{k}]"
        r.check(js, jp, "dict")
        typ = r.get(js, "type", jp, "str")
        if typ != "SimpleItem":
            r.fail(f"{jp}.type", f'"{typ}" not supported (only SimpleItem)')
        command = r.get(js, "command", jp, "int")
        frame = r.get(js, "frame", jp, "int")
        if not 0 <= command <= 65535:
            r.fail(f"{jp}.command", f"{command} outside 0..65535")
        if not 0 <= frame <= 255:
            r.fail(f"{jp}.frame", f"{frame} outside 0..255")
        auto = r.get(js, "autoContinue", jp, "bool")
        params = r.get(js, "params", jp, "list")
        if len(params) != 7:
            r.fail(f"{jp}.params", f"expected 7 params, got {len(params)}")
        p = [r.check(params[i], f"{jp}.params[{i}]", "number|null") for i in range(7)]
        if frame == MAV_FRAME_MISSION:
            x = int(round(0.0 if math.isnan(p[4]) else p[4]))
            y = int(round(0.0 if math.isnan(p[5]) else p[5]))
        else:
            for i, lim in ((4, 90), (5, 180)):
                if math.isnan(p[i]) or abs(p[i]) > lim:
                    r.fail(f"{jp}.params[{i}]", f"{'latitude' if i == 4 else 'longitude'} {params[i]} outside "
                           f"[-{lim}, {lim}]")
            x, y = float_e7(p[4]), float_e7(p[5])
        items.append(MissionItem(command=command, frame=frame, param1=p[0], param2=p[1], param3=p[2],
                                 param4=p[3], x=x, y=y, z=p[6], seq=k, current=0,
                                 autocontinue=int(auto), mission_type=MISSION_TYPE_MISSION))

    fence: list[MissionItem] = []
    gf = r.get(root, "geoFence", "$", "dict", required=False, default={"version": 2})
    if gf.get("version", 2) != 2:
        r.fail("$.geoFence.version", "only geoFence version 2 is supported")
    for k, poly in enumerate(r.get(gf, "polygons", "$.geoFence", "list", required=False, default=[])):
        jp = f"$.geoFence.polygons[{k}]"
        r.check(poly, jp, "dict")
        inclusion = r.get(poly, "inclusion", jp, "bool", required=False, default=True)
        pts = r.get(poly, "polygon", jp, "list")
        if len(pts) < 3:
            r.fail(f"{jp}.polygon", f"a polygon needs at least 3 vertices, got {len(pts)}")
        cmd = C.FENCE_POLYGON_VERTEX_INCLUSION if inclusion else C.FENCE_POLYGON_VERTEX_EXCLUSION
        for i, pt in enumerate(pts):
            lat, lon = r.latlon(pt, f"{jp}.polygon[{i}]", 2)
            fence.append(MissionItem(command=cmd, frame=MAV_FRAME_GLOBAL, param1=float(len(pts)),
                                     x=float_e7(lat), y=float_e7(lon), z=0.0, autocontinue=0,
                                     mission_type=MISSION_TYPE_FENCE))
    for k, circ in enumerate(r.get(gf, "circles", "$.geoFence", "list", required=False, default=[])):
        jp = f"$.geoFence.circles[{k}]"
        r.check(circ, jp, "dict")
        inclusion = r.get(circ, "inclusion", jp, "bool")
        c = r.get(circ, "circle", jp, "dict")
        lat, lon = r.latlon(r.get(c, "center", f"{jp}.circle", "list"), f"{jp}.circle.center", 2)
        radius = r.get(c, "radius", f"{jp}.circle", "number")
        if radius <= 0:
            r.fail(f"{jp}.circle.radius", f"must be > 0, got {radius}")
        cmd = C.FENCE_CIRCLE_INCLUSION if inclusion else C.FENCE_CIRCLE_EXCLUSION
        fence.append(MissionItem(command=cmd, frame=MAV_FRAME_GLOBAL, param1=radius,
                                 x=float_e7(lat), y=float_e7(lon), z=0.0, autocontinue=0,
                                     mission_type=MISSION_TYPE_FENCE))

    rally: list[MissionItem] = []
    rp = r.get(root, "rallyPoints", "$", "dict", required=False, default={"version": 2})
    if rp.get("version", 2) != 2:
        r.fail("$.rallyPoints.version", "only rallyPoints version 2 is supported")
    for k, pt in enumerate(r.get(rp, "points", "$.rallyPoints", "list", required=False, default=[])):
        lat, lon, alt = r.latlon(pt, f"$.rallyPoints.points[{k}]", 3)
        rally.append(MissionItem(command=C.NAV_RALLY_POINT, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 x=float_e7(lat), y=float_e7(lon), z=alt, autocontinue=0,
                                 mission_type=MISSION_TYPE_RALLY))

    m = Mission(
        home_lat_deg=home[0], home_lon_deg=home[1], home_alt_m=home[2], items=tuple(items),
        fence=tuple(fence), rally=tuple(rally),
        cruise_speed_mps=r.get(mis, "cruiseSpeed", "$.mission", "number", required=False, default=15.0),
        hover_speed_mps=r.get(mis, "hoverSpeed", "$.mission", "number", required=False, default=5.0),
        mav_type=r.get(mis, "vehicleType", "$.mission", "int", required=False, default=2),
        autopilot=r.get(mis, "firmwareType", "$.mission", "int", required=False, default=3),
        meta={"source": where, "format": "plan"},
    )
    return m.renumbered()
