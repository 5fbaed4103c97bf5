"""Shared helpers for the playback tests: a small synthetic scenario and missions built by hand
from MAVLink items (pymavlink's MAV_CMD_* numbers), independent of the planners."""

from __future__ import annotations

from pymavlink import mavutil
from shapely.geometry import Point, box

from groundplanner.energy.wind import Wind
from groundplanner.frame import LocalFrame
from groundplanner.mission.items import Mission, MissionItem, deg_to_e7
from groundplanner.scenario.model import Building, Delivery, Order, Pad, Scenario
from groundplanner.vehicles import load_vehicle

M = mavutil.mavlink
FRAME = LocalFrame(47.3977, 8.5456, 408.0)


def scenario(vehicle: str = "wu2025-multirotor", *, wind: Wind | None = None, payload_kg: float = 0.0,
             clearance_m: float = 5.0, ceiling_m: float = 120.0, delivery: str = "land") -> Scenario:
    """Pickup at (0, 0), drop-off at (1000, 0); a 40 m tower B1 (box 400..440 x -20..20) on the
    direct line, a 30 m block B2 to the north and a round 25 m building B3 (centre (700, -100), r 15)."""
    veh = load_vehicle(vehicle)
    buildings = (
        Building("B1", box(400, -20, 440, 20), 40.0, index=0),
        Building("B2", box(600, 60, 700, 120), 30.0, index=1),
        Building("B3", Point(700, -100).buffer(15, 32), 25.0, index=2, circle=(700.0, -100.0, 15.0)),
    )
    order = Order(
        id="test", pickup=Pad(0.0, 0.0), dropoff=Pad(1000.0, 0.0), vehicle=veh, payload_kg=payload_kg,
        clearance_h_m=clearance_m, clearance_v_m=clearance_m, wind=wind or Wind.calm(),
        delivery=Delivery(action=delivery, hover_s=10.0), ceiling_m=ceiling_m,
    )
    return Scenario(name="synthetic", frame=FRAME, buildings=buildings, order=order,
                    flight_area=box(-200, -400, 1200, 400))


def item(cmd: int, x: float | None = None, y: float | None = None, z: float = 0.0, **params) -> MissionItem:
    """A mission item at local (x, y) (None: no position), z metres above home."""
    if x is None:
        return MissionItem(cmd, z=z, **params)
    lat, lon = FRAME.to_wgs84(x, y)
    return MissionItem(cmd, x=deg_to_e7(lat), y=deg_to_e7(lon), z=z, **params)


def mission(items, *, cruise_mps: float = 10.0) -> Mission:
    lat, lon = FRAME.to_wgs84(0.0, 0.0)
    return Mission(lat, lon, FRAME.ground_elevation_m, items=tuple(items), cruise_speed_mps=cruise_mps).renumbered()


def speed(v: float) -> MissionItem:
    return item(M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=v, param3=-1)


def delivery_mission(height_m: float = 50.0, *, via=((420.0, -60.0),), speed_mps: float = 10.0,
                     release: str = "land") -> Mission:
    """Take off, fly via the points at height_m to the drop-off, deliver, fly back, land."""
    out = [item(M.MAV_CMD_NAV_TAKEOFF, z=height_m), speed(speed_mps)]
    for x, y in via:
        out.append(item(M.MAV_CMD_NAV_WAYPOINT, x, y, height_m))
    if release == "land":
        out += [item(M.MAV_CMD_NAV_LAND, 1000.0, 0.0, 0.0),
                item(M.MAV_CMD_DO_GRIPPER, param1=1, param2=M.GRIPPER_ACTION_RELEASE),
                item(M.MAV_CMD_NAV_DELAY, param1=5.0, param2=-1, param3=-1, param4=-1),
                item(M.MAV_CMD_NAV_TAKEOFF, z=height_m), speed(speed_mps)]
    else:
        out += [item(M.MAV_CMD_NAV_WAYPOINT, 1000.0, 0.0, height_m),
                # the line is down half-way through the 10 s hover, as the mission builder times it
                item(M.MAV_CMD_DO_WINCH, param1=1, param2=1, param3=height_m, param4=height_m / 5.0),
                item(M.MAV_CMD_NAV_LOITER_TIME, 1000.0, 0.0, height_m, param1=10.0)]
    for x, y in reversed(via):
        out.append(item(M.MAV_CMD_NAV_WAYPOINT, x, y, height_m))
    out.append(item(M.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0))
    return mission(out, cruise_mps=speed_mps)

