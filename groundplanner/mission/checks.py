"""Is a mission item usable as it stands? One rule set for every edge that takes items in or sends
them out (the vehicle side of the link refuses such an item, the ground side never sends one).

MAVLink uses NaN in a parameter for "unset, use the vehicle's default" (e.g. a waypoint's yaw,
param4), so NaN is accepted wherever the command gives it that meaning; a parameter the command
needs (a speed, a jump target, a loiter time) must be a finite number, and infinity is never a
value. Positions: x / y are latitude / longitude * 1e7 in the global frames, z must be finite for
every command that has a position.
"""

from __future__ import annotations

import math

from .items import MissionItem, item_number

# MAV_CMD numbers (common.xml); kept here as numbers so this module imports nothing heavy
_NAV_WAYPOINT, _NAV_LOITER_UNLIM, _NAV_LOITER_TURNS, _NAV_LOITER_TIME = 16, 17, 18, 19
_NAV_RTL, _NAV_LAND, _NAV_TAKEOFF, _NAV_LOITER_TO_ALT = 20, 21, 22, 31
_NAV_SPLINE_WAYPOINT, _NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND, _NAV_DELAY = 82, 84, 85, 93
_DO_JUMP, _DO_CHANGE_SPEED, _DO_GRIPPER, _DO_WINCH, _DO_VTOL_TRANSITION = 177, 178, 211, 42600, 3000
_CONDITION_DELAY = 112

#: frames whose x / y are latitude / longitude * 1e7
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
#: commands whose x / y / z are a position
POSITIONED = frozenset({_NAV_WAYPOINT, _NAV_LOITER_UNLIM, _NAV_LOITER_TURNS, _NAV_LOITER_TIME,
                        _NAV_LAND, _NAV_TAKEOFF, _NAV_LOITER_TO_ALT, _NAV_SPLINE_WAYPOINT,
                        _NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND, 5001, 5002, 5003, 5004, 5100})

#: parameters (1-4) each command needs as finite numbers
_REQUIRED: dict[int, tuple[int, ...]] = {
    _NAV_LOITER_TURNS: (1,),
    _NAV_LOITER_TIME: (1,),
    _NAV_LOITER_TO_ALT: (1,),
    _NAV_DELAY: (1,),
    _CONDITION_DELAY: (1,),
    _DO_JUMP: (1, 2),
    _DO_CHANGE_SPEED: (1, 2),
    _DO_GRIPPER: (1, 2),
    _DO_WINCH: (2,),
    _DO_VTOL_TRANSITION: (1,),
    5003: (1,), 5004: (1,),          # fence circle radius
}

#: MAV_MISSION_RESULT for a bad param1..4, x, y, z (MAV_MISSION_INVALID_PARAM1 = 6 ...)
INVALID_RESULT = {"param1": 6, "param2": 7, "param3": 8, "param4": 9, "x": 10, "y": 11, "z": 12}


def item_problem(it: MissionItem) -> tuple[str, str] | None:
    """(field, sentence) of the first problem that makes ``it`` unusable, or None.

    ``field`` is one of param1..param4, x, y, z, command, frame (see INVALID_RESULT)."""
    if not (isinstance(it.command, int) and 0 <= it.command <= 65535):
        return "command", f"command {it.command} is not a MAVLink command number"
    if not (isinstance(it.frame, int) and 0 <= it.frame <= 255):
        return "frame", f"frame {it.frame} is not a MAVLink frame number"
    for k in (1, 2, 3, 4):
        v = getattr(it, f"param{k}")
        if not isinstance(v, (int, float)) or math.isinf(v):
            return f"param{k}", f"param{k} is {v}, not a number"
    for k in _REQUIRED.get(it.command, ()):
        if math.isnan(getattr(it, f"param{k}")):
            return f"param{k}", f"param{k} is not set (NaN) but the command needs it"
    if not isinstance(it.z, (int, float)) or (it.command in POSITIONED and not math.isfinite(it.z)) \
            or math.isinf(it.z):
        return "z", f"altitude {it.z} is not a finite number"
    if it.command in POSITIONED and it.frame in GLOBAL_FRAMES:
        if not -900_000_000 <= it.x <= 900_000_000:
            return "x", f"latitude {it.x / 1e7:g} is outside [-90, 90]"
        if not -1_800_000_000 <= it.y <= 1_800_000_000:
            return "y", f"longitude {it.y / 1e7:g} is outside [-180, 180]"
    return None


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def mission_problem(m) -> str | None:
    """The first reason ``m`` (a Mission) cannot be used, as a sentence, or None. Items are named
    as ground stations number them: home = 0, first item = 1 (fence and rally items from 1)."""
    from .commands import command_name   # pymavlink's tables: only when a mission is judged

    if not (_number(m.home_lat_deg) and -90 <= m.home_lat_deg <= 90):
        return f"home latitude {m.home_lat_deg!s} is not a latitude in [-90, 90]"
    if not (_number(m.home_lon_deg) and -180 <= m.home_lon_deg <= 180):
        return f"home longitude {m.home_lon_deg!s} is not a longitude in [-180, 180]"
    if not _number(m.home_alt_m):
        return f"home altitude {m.home_alt_m!s} is not a number"
    for name in ("cruise_speed_mps", "hover_speed_mps"):
        v = getattr(m, name)
        if not (_number(v) and v > 0):
            return f"{name} {v!s} is not a positive number"
    for name in ("mav_type", "autopilot"):
        v = getattr(m, name)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 255:
            return f"{name} {v!s} is not a MAVLink enum value"
    for kind, items in (("mission", m.items), ("fence", m.fence), ("rally", m.rally)):
        for i, it in enumerate(items):
            bad = item_problem(it)
            if bad is not None:
                n = item_number(i) if kind == "mission" else i + 1   # fence / rally lists have no home
                return f"{kind} item {n} ({command_name(it.command)}): {bad[1]}"
    return None
