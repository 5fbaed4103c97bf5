"""MAVLink command, frame and enum numbers used by mission generation (common dialect).

Taken from pymavlink so that the numbers are the dialect's, never typed in by hand.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as _m

NAV_WAYPOINT = _m.MAV_CMD_NAV_WAYPOINT                      # 16
NAV_LOITER_TIME = _m.MAV_CMD_NAV_LOITER_TIME                # 19
NAV_RETURN_TO_LAUNCH = _m.MAV_CMD_NAV_RETURN_TO_LAUNCH      # 20
NAV_LAND = _m.MAV_CMD_NAV_LAND                              # 21
NAV_TAKEOFF = _m.MAV_CMD_NAV_TAKEOFF                        # 22
NAV_VTOL_TAKEOFF = _m.MAV_CMD_NAV_VTOL_TAKEOFF              # 84
NAV_VTOL_LAND = _m.MAV_CMD_NAV_VTOL_LAND                    # 85
NAV_DELAY = _m.MAV_CMD_NAV_DELAY                            # 93
DO_CHANGE_SPEED = _m.MAV_CMD_DO_CHANGE_SPEED                # 178
DO_GRIPPER = _m.MAV_CMD_DO_GRIPPER                          # 211
DO_VTOL_TRANSITION = _m.MAV_CMD_DO_VTOL_TRANSITION          # 3000
DO_WINCH = _m.MAV_CMD_DO_WINCH                              # 42600
FENCE_POLYGON_VERTEX_INCLUSION = _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION  # 5001
FENCE_POLYGON_VERTEX_EXCLUSION = _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION  # 5002
FENCE_CIRCLE_INCLUSION = _m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION                  # 5003
FENCE_CIRCLE_EXCLUSION = _m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION                  # 5004
NAV_RALLY_POINT = _m.MAV_CMD_NAV_RALLY_POINT                # 5100

MAV_VTOL_STATE_MC = _m.MAV_VTOL_STATE_MC                    # 3
MAV_VTOL_STATE_FW = _m.MAV_VTOL_STATE_FW                    # 4
SPEED_TYPE_GROUNDSPEED = _m.SPEED_TYPE_GROUNDSPEED          # 1
GRIPPER_ACTION_RELEASE = _m.GRIPPER_ACTION_RELEASE          # 0
WINCH_RELATIVE_LENGTH_CONTROL = _m.WINCH_RELATIVE_LENGTH_CONTROL  # 1

MAV_AUTOPILOT_ARDUPILOTMEGA = _m.MAV_AUTOPILOT_ARDUPILOTMEGA  # 3
MAV_AUTOPILOT_PX4 = _m.MAV_AUTOPILOT_PX4                      # 12

#: commands whose x/y/z are a position (everything else carries x = y = 0, z = 0)
POSITIONAL = frozenset({
    NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF, NAV_VTOL_TAKEOFF, NAV_VTOL_LAND,
    FENCE_POLYGON_VERTEX_INCLUSION, FENCE_POLYGON_VERTEX_EXCLUSION,
    FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION, NAV_RALLY_POINT,
})

#: commands after which the vehicle is on the ground
LANDING = frozenset({NAV_LAND, NAV_VTOL_LAND})
TAKEOFF = frozenset({NAV_TAKEOFF, NAV_VTOL_TAKEOFF})


def command_name(command: int) -> str:
    """'NAV_WAYPOINT' for 16, or the number as text for a command the dialect does not know."""
    entry = _m.enums["MAV_CMD"].get(command)
    if entry is None:
        return str(command)
    return entry.name.removeprefix("MAV_CMD_")
