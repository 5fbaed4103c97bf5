"""Third-party readers read our files into the same items.

MAVSDK (pip mavsdk >= 4, the native binding): MissionRaw.import_mission_planner_mission (.waypoints)
and import_qgroundcontrol_mission (.plan, including geofence and rally), through a real MAVSDK
ground station connected to a MAVSDK autopilot on 127.0.0.1 UDP. pymavlink's mavwp.MAVWPLoader
reads the .waypoints. Compared: command, frame, params (as the float32 MAVLink carries),
lat/lon degE7 exactly (1e-7 deg), altitude to 1 cm - modulo the home item, which .waypoints
carries as row 0, .plan as plannedHomePosition, and MAVSDK adds or drops per autopilot type.

mavsdk is part of the test extra: if it is missing these tests fail at import, they do not skip.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from pymavlink import mavwp

from groundplanner.formats import write_mission
from groundplanner.mission.items import MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, Mission

from .mavsdk_peer import mission_raw_peer
from .mission_strategies import missions

ALT_TOL_M = 0.01


@pytest.fixture(scope="module")
def mission_raw():
    with mission_raw_peer() as mr:
        yield mr


def _f32(v: float) -> float:
    return float(np.float32(v))


def _same_f32(theirs: float, ours: float) -> bool:
    """Equal as float32; NaN (yaw "as the autopilot's yaw mode") must arrive as NaN."""
    a, b = _f32(theirs), _f32(ours)
    return bool(np.isnan(a)) if np.isnan(b) else a == b


def _same(ours, theirs, what: str) -> None:
    assert theirs.command == ours.command, what
    assert theirs.frame == ours.frame, what
    for k in ("param1", "param2", "param3", "param4"):
        assert _same_f32(getattr(theirs, k), getattr(ours, k)), f"{what}: {k}"
    assert (theirs.x, theirs.y) == (ours.x, ours.y), f"{what}: lat/lon degE7"
    assert abs(theirs.z - ours.z) <= ALT_TOL_M, f"{what}: altitude"


def _strip_home(theirs: list, m: Mission) -> list:
    """Drop the home item if the reader returned one (row 0 / plannedHomePosition)."""
    if len(theirs) == len(m.items) + 1:
        h = theirs[0]
        assert h.command == 16 and h.frame == MAV_FRAME_GLOBAL
        assert (h.x, h.y) == (round(m.home_lat_deg * 1e7), round(m.home_lon_deg * 1e7))
        assert abs(h.z - m.home_alt_m) <= ALT_TOL_M
        return theirs[1:]
    assert len(theirs) == len(m.items)
    return theirs


def check_mavsdk_reads(mission_raw, m: Mission, tmp_path) -> None:
    wp, plan = tmp_path / "m.waypoints", tmp_path / "m.plan"
    write_mission(m, wp)
    write_mission(m, plan)

    data = mission_raw.import_mission_planner_mission(str(wp))
    items = _strip_home(list(data.mission_items), m)
    for ours, theirs in zip(m.items, items):
        _same(ours, theirs, f".waypoints item {ours.seq}")

    data = mission_raw.import_qgroundcontrol_mission(str(plan))
    items = _strip_home(list(data.mission_items), m)
    for ours, theirs in zip(m.items, items):
        _same(ours, theirs, f".plan item {ours.seq}")
    assert len(data.geofence_items) == len(m.fence)
    for ours, theirs in zip(m.fence, data.geofence_items):
        _same(ours, theirs, f".plan fence item {ours.seq}")
        assert theirs.mission_type == 1
    assert len(data.rally_items) == len(m.rally)
    for ours, theirs in zip(m.rally, data.rally_items):
        _same(ours, theirs, f".plan rally item {ours.seq}")
        assert theirs.mission_type == 2


def check_mavwp_reads(m: Mission, tmp_path) -> None:
    wp = tmp_path / "m.waypoints"
    write_mission(m, wp)
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(wp))
    assert n == len(m.items) + 1
    home = loader.wp(0)
    assert (round(home.x * 1e7), round(home.y * 1e7)) == (round(m.home_lat_deg * 1e7), round(m.home_lon_deg * 1e7))
    assert abs(home.z - m.home_alt_m) <= ALT_TOL_M
    for ours in m.items:
        w = loader.wp(ours.seq + 1)
        assert (w.command, w.frame, w.autocontinue) == (ours.command, ours.frame, ours.autocontinue)
        for k in ("param1", "param2", "param3", "param4"):
            assert _same_f32(getattr(w, k), getattr(ours, k)), k
        assert (round(w.x * 1e7), round(w.y * 1e7)) == (ours.x, ours.y)
        assert abs(w.z - ours.z) <= ALT_TOL_M


def _no_mission_frame(m: Mission) -> Mission:
    # MAVSDK's Mission Planner importer zeroes x/y/z of MAV_FRAME_MISSION (2) items by design,
    # so the generated missions for the peer test use the global frames only.
    items = tuple(replace(it, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT) if it.frame not in (0, 3) else it
                  for it in m.items)
    return replace(m, items=items)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=missions())
def test_mavsdk_reads_generated_missions(mission_raw, tmp_path, m):
    check_mavsdk_reads(mission_raw, _no_mission_frame(m), tmp_path)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=missions(with_fence_rally=False))
def test_mavwp_reads_generated_missions(tmp_path, m):
    check_mavwp_reads(m, tmp_path)


@pytest.mark.parametrize("kind, action", [("multirotor", "land"), ("vtol", "winch"), ("multirotor", "drop")])
def test_third_party_readers_on_built_missions(mission_raw, tmp_path, kind, action):
    """Missions as build_mission makes them (every command it emits, fence polygons and a circle,
    rally points) read identically by MAVSDK and mavwp."""
    from groundplanner.mission import build_mission
    from groundplanner.mission import commands as C

    from ..mission.scenarios import outbound_xy, route_from_xy, scenario

    sc = scenario(kind=kind, action=action)
    r = route_from_xy(outbound_xy(), ret=True, end_z=0.0 if action == "land" else 10.0)
    m = build_mission(r, sc)
    assert any(it.command == C.FENCE_CIRCLE_EXCLUSION for it in m.fence)
    assert any(it.command == C.FENCE_POLYGON_VERTEX_EXCLUSION for it in m.fence) and len(m.rally) == 2
    check_mavsdk_reads(mission_raw, m, tmp_path)
    check_mavwp_reads(m, tmp_path)


def test_comparison_detects_a_wrong_file(mission_raw, tmp_path):
    """The comparison is not vacuous: a file one item off is caught."""
    from groundplanner.mission import build_mission

    from ..mission.scenarios import outbound_xy, route_from_xy, scenario

    m = build_mission(route_from_xy(outbound_xy()), scenario())
    shifted = replace(m, items=tuple(replace(it, x=it.x + 1) if k == 3 else it for k, it in enumerate(m.items)))
    write_mission(shifted, tmp_path / "m.waypoints")
    data = mission_raw.import_mission_planner_mission(str(tmp_path / "m.waypoints"))
    items = _strip_home(list(data.mission_items), m)
    with pytest.raises(AssertionError):
        for ours, theirs in zip(m.items, items):
            _same(ours, theirs, "item")
