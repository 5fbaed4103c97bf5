"""The MAVLink commands the playback knows, and how messages name mission items.

Numbers are pymavlink's (common dialect, MAV_CMD); ``item_ref`` names ``mission.items[seq]`` as
ground stations number it (home = 0, first item = 1, ``mission.items.item_number``).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import Mission, item_number

# commands the simulator flies (everything else is an instantaneous no-op, noted if unknown)
CMD_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
CMD_SPLINE = mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT
CMD_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
CMD_LOITER_TURNS = mavlink.MAV_CMD_NAV_LOITER_TURNS
CMD_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
CMD_LOITER_TO_ALT = mavlink.MAV_CMD_NAV_LOITER_TO_ALT
CMD_RTL = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
CMD_LAND = mavlink.MAV_CMD_NAV_LAND
CMD_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
CMD_VTOL_TAKEOFF = mavlink.MAV_CMD_NAV_VTOL_TAKEOFF
CMD_VTOL_LAND = mavlink.MAV_CMD_NAV_VTOL_LAND
CMD_DELAY = mavlink.MAV_CMD_NAV_DELAY
CMD_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
CMD_VTOL_TRANSITION = mavlink.MAV_CMD_DO_VTOL_TRANSITION
CMD_GRIPPER = mavlink.MAV_CMD_DO_GRIPPER
CMD_WINCH = mavlink.MAV_CMD_DO_WINCH
CMD_JUMP = mavlink.MAV_CMD_DO_JUMP

#: navigation commands: they move or hold the vehicle and take time
NAV_COMMANDS = frozenset({
    CMD_WAYPOINT, CMD_SPLINE, CMD_LOITER_UNLIM, CMD_LOITER_TURNS, CMD_LOITER_TIME,
    CMD_LOITER_TO_ALT, CMD_RTL, CMD_LAND, CMD_TAKEOFF, CMD_VTOL_TAKEOFF, CMD_VTOL_LAND, CMD_DELAY,
})
#: commands that have no effect on a point mass's flight or energy (cameras, servos, ROI, fences, ...)
_NOOP_COMMANDS = frozenset(
    getattr(mavlink, name) for name in (
        "MAV_CMD_CONDITION_DELAY", "MAV_CMD_CONDITION_DISTANCE", "MAV_CMD_CONDITION_YAW",
        "MAV_CMD_CONDITION_CHANGE_ALT", "MAV_CMD_DO_SET_SERVO", "MAV_CMD_DO_SET_RELAY",
        "MAV_CMD_DO_REPEAT_SERVO", "MAV_CMD_DO_REPEAT_RELAY", "MAV_CMD_DO_DIGICAM_CONTROL",
        "MAV_CMD_DO_DIGICAM_CONFIGURE", "MAV_CMD_DO_SET_CAM_TRIGG_DIST", "MAV_CMD_DO_SET_ROI",
        "MAV_CMD_DO_SET_ROI_LOCATION", "MAV_CMD_DO_SET_ROI_NONE", "MAV_CMD_DO_MOUNT_CONTROL",
        "MAV_CMD_DO_MOUNT_CONFIGURE", "MAV_CMD_DO_SET_HOME", "MAV_CMD_DO_FENCE_ENABLE",
        "MAV_CMD_DO_LAND_START", "MAV_CMD_DO_AUX_FUNCTION", "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW",
        "MAV_CMD_IMAGE_START_CAPTURE", "MAV_CMD_IMAGE_STOP_CAPTURE", "MAV_CMD_VIDEO_START_CAPTURE",
        "MAV_CMD_VIDEO_STOP_CAPTURE", "MAV_CMD_DO_SET_MODE", "MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL",
        "MAV_CMD_DO_ENGINE_CONTROL", "MAV_CMD_DO_SET_RESUME_REPEAT_DIST", "MAV_CMD_DO_SPRAYER",
        "MAV_CMD_DO_PARACHUTE", "MAV_CMD_DO_AUTOTUNE_ENABLE", "MAV_CMD_DO_GUIDED_LIMITS",
    ) if hasattr(mavlink, name)
)
#: pass-through corners may be cut only towards these (they start with a horizontal leg)
_CUTTABLE_NEXT = frozenset({
    CMD_WAYPOINT, CMD_SPLINE, CMD_LOITER_UNLIM, CMD_LOITER_TURNS, CMD_LOITER_TIME,
    CMD_LOITER_TO_ALT, CMD_LAND, CMD_VTOL_LAND,
})


def command_name(command: int) -> str:
    """'NAV_WAYPOINT' for 16, etc. (pymavlink's enum name without the MAV_CMD_ prefix)."""
    entry = mavlink.enums["MAV_CMD"].get(int(command))
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"CMD_{int(command)}"


def item_ref(mission: Mission, seq: int) -> str:
    """'item 54 (DO_WINCH)': mission item ``mission.items[seq]`` by the number a ground station
    shows for it (home = 0, first item = 1; see ``mission.items.item_number``) and its command."""
    items = mission.items
    if 0 <= seq < len(items):
        return f"item {item_number(seq)} ({command_name(items[seq].command)})"
    return f"item {item_number(seq)}"


