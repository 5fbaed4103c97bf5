"""Hypothesis strategies for missions (shared by the formats tests)."""

from __future__ import annotations

from dataclasses import replace

from hypothesis import strategies as st

from groundplanner.mission import commands as C
from groundplanner.mission.items import (
    MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_MISSION, MISSION_TYPE_FENCE,
    MISSION_TYPE_RALLY, Mission, MissionItem,
)

LAT_E7 = st.integers(-900_000_000, 900_000_000)
LON_E7 = st.integers(-1_800_000_000, 1_800_000_000)
EXTREME_LAT = st.sampled_from([-900_000_000, 900_000_000, -899_999_999, 899_999_999, 0, 1, -1])
EXTREME_LON = st.sampled_from([-1_800_000_000, 1_800_000_000, -1_799_999_999, 1_799_999_999, 0, 1, -1])
ALT = st.one_of(st.floats(-1000.0, 50_000.0, allow_nan=False), st.sampled_from([-432.1, 0.0, -0.0, 8848.86, 1e-6]))
PARAM = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from([0.0, -1.0, 1.0, 7.5, 1e-7, 3.4e38]))

#: every command build_mission emits, plus a few others
COMMANDS = [C.NAV_WAYPOINT, C.NAV_TAKEOFF, C.NAV_VTOL_TAKEOFF, C.DO_VTOL_TRANSITION, C.DO_CHANGE_SPEED,
            C.NAV_LAND, C.NAV_VTOL_LAND, C.NAV_RETURN_TO_LAUNCH, C.NAV_DELAY, C.NAV_LOITER_TIME,
            C.DO_GRIPPER, C.DO_WINCH, 31000, 0]


@st.composite
def mission_items(draw, n_max: int = 25):
    cmds = draw(st.lists(st.sampled_from(COMMANDS), min_size=0, max_size=n_max))
    # make sure every command appears in some examples: prepend a permutation now and then
    if draw(st.booleans()):
        cmds = list(COMMANDS) + cmds
    items = []
    for k, cmd in enumerate(cmds):
        frame = draw(st.sampled_from([MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL, MAV_FRAME_MISSION]))
        items.append(MissionItem(
            command=cmd, frame=frame,
            param1=draw(PARAM), param2=draw(PARAM), param3=draw(PARAM), param4=draw(PARAM),
            x=draw(st.one_of(LAT_E7, EXTREME_LAT)), y=draw(st.one_of(LON_E7, EXTREME_LON)), z=draw(ALT),
            seq=k, current=0, autocontinue=draw(st.sampled_from([0, 1])),
        ))
    return tuple(items)


@st.composite
def fences(draw):
    items = []
    for _ in range(draw(st.integers(0, 3))):
        n = draw(st.integers(3, 7))
        cmd = draw(st.sampled_from([C.FENCE_POLYGON_VERTEX_INCLUSION, C.FENCE_POLYGON_VERTEX_EXCLUSION]))
        for _ in range(n):
            items.append(MissionItem(command=cmd, frame=MAV_FRAME_GLOBAL, param1=float(n),
                                     x=draw(LAT_E7), y=draw(LON_E7), z=0.0, autocontinue=0,
                                     mission_type=MISSION_TYPE_FENCE))
    for _ in range(draw(st.integers(0, 3))):
        cmd = draw(st.sampled_from([C.FENCE_CIRCLE_INCLUSION, C.FENCE_CIRCLE_EXCLUSION]))
        items.append(MissionItem(command=cmd, frame=MAV_FRAME_GLOBAL, param1=draw(st.floats(0.01, 1e5)),
                                 x=draw(st.one_of(LAT_E7, EXTREME_LAT)), y=draw(LON_E7), z=0.0,
                                 autocontinue=0, mission_type=MISSION_TYPE_FENCE))
    return tuple(items)


@st.composite
def rallies(draw):
    return tuple(MissionItem(command=C.NAV_RALLY_POINT, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT,
                             x=draw(LAT_E7), y=draw(LON_E7), z=draw(ALT), autocontinue=0,
                             mission_type=MISSION_TYPE_RALLY)
                 for _ in range(draw(st.integers(0, 4))))


@st.composite
def missions(draw, with_fence_rally: bool = True, plan_fields: bool = True):
    home_lat = draw(st.one_of(LAT_E7, EXTREME_LAT)) / 1e7
    home_lon = draw(st.one_of(LON_E7, EXTREME_LON)) / 1e7
    m = Mission(
        home_lat_deg=home_lat, home_lon_deg=home_lon, home_alt_m=draw(ALT), items=draw(mission_items()),
        fence=draw(fences()) if with_fence_rally else (), rally=draw(rallies()) if with_fence_rally else (),
    )
    if plan_fields:
        m = replace(m, cruise_speed_mps=draw(st.floats(0.1, 100.0)), hover_speed_mps=draw(st.floats(0.1, 50.0)),
                    mav_type=draw(st.integers(0, 43)), autopilot=draw(st.sampled_from([0, 3, 12, 8])))
    return m.renumbered()
