"""Altitude frames of a mission's items (issue 19): relative to home, AMSL, or above terrain.

``relative`` MAV_FRAME_GLOBAL_RELATIVE_ALT (3): metres above home, whose AMSL is
``mission.home_alt_m`` (the ground at the pickup pad + the pad's height: where the autopilot arms).
``amsl`` MAV_FRAME_GLOBAL (0): metres above mean sea level (orthometric, the DEM's datum).
``terrain`` MAV_FRAME_GLOBAL_TERRAIN_ALT (10): metres above the ground under the item, here the
scenario's ground (its DEM; flat ground without one). The autopilot's own terrain source (ArduPilot:
SRTM tiles from the ground station or TERRAIN_* on an SD card; PX4 has none for missions) must
agree with it: docs/terrain.md.

Only positional items and take-offs are converted (their altitude is flown); the AMSL height of
each is the same in every frame to float precision. The mission builder writes ``relative``; the
other frames are a conversion of its items, so the check flies the same path.
"""

from __future__ import annotations

from dataclasses import replace

from .commands import NAV_TAKEOFF, NAV_VTOL_TAKEOFF
from .items import MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MISSION_TYPE_MISSION, Mission, MissionItem

MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11

ALTITUDE_FRAMES = {"relative": MAV_FRAME_GLOBAL_RELATIVE_ALT, "amsl": MAV_FRAME_GLOBAL,
                   "terrain": MAV_FRAME_GLOBAL_TERRAIN_ALT}
_RELATIVE = (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
_AMSL = (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT)
_TERRAIN = (MAV_FRAME_GLOBAL_TERRAIN_ALT, MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


def frame_kind(frame: int) -> str | None:
    """'relative', 'amsl', 'terrain' or None (a frame without a global altitude)."""
    if frame in _RELATIVE:
        return "relative"
    if frame in _AMSL:
        return "amsl"
    if frame in _TERRAIN:
        return "terrain"
    return None


def _flown(it: MissionItem) -> bool:
    return it.mission_type == MISSION_TYPE_MISSION and (
        it.x != 0 or it.y != 0 or it.command in (NAV_TAKEOFF, NAV_VTOL_TAKEOFF))


def _ground_amsl(scenario, mission: Mission, it: MissionItem) -> float:
    """Ground AMSL under an item (under home for an item without a position)."""
    lat, lon = (it.lat_deg, it.lon_deg) if (it.x != 0 or it.y != 0) else (mission.home_lat_deg, mission.home_lon_deg)
    x, y = scenario.frame.to_local(lat, lon)
    return float(scenario.ground_amsl_m(float(x), float(y)))


def item_amsl_m(mission: Mission, it: MissionItem, scenario=None) -> float | None:
    """The item's altitude AMSL (m); None for frames without a global altitude. A terrain-frame
    item needs the scenario (its ground)."""
    kind = frame_kind(it.frame)
    if kind == "relative":
        return float(mission.home_alt_m + it.z)
    if kind == "amsl":
        return float(it.z)
    if kind == "terrain":
        if scenario is None:
            raise ValueError("a terrain-frame altitude needs the scenario's ground")
        return float(_ground_amsl(scenario, mission, it) + it.z)
    return None


def with_altitude_frame(mission: Mission, scenario, frame: str) -> Mission:
    """The mission with every flown item's altitude in ``frame`` ('relative', 'amsl', 'terrain'),
    the same AMSL heights."""
    if frame not in ALTITUDE_FRAMES:
        from ..errors import InputError

        raise InputError(f"altitude frame must be one of {', '.join(ALTITUDE_FRAMES)}, got {frame!r}",
                         where="--altitude-frame")
    target = ALTITUDE_FRAMES[frame]
    items = []
    for it in mission.items:
        if not _flown(it) or frame_kind(it.frame) is None or frame_kind(it.frame) == frame:
            items.append(it)
            continue
        amsl = item_amsl_m(mission, it, scenario)
        if frame == "relative":
            z = amsl - mission.home_alt_m
        elif frame == "amsl":
            z = amsl
        else:
            z = amsl - _ground_amsl(scenario, mission, it)
        items.append(replace(it, frame=target, z=float(z)))
    return replace(mission, items=tuple(items))
