"""Small hand-built scenarios and routes for the mission tests (no planner needed)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from shapely.geometry import Point, Polygon, box

from groundplanner.energy.battery import Battery
from groundplanner.frame import LocalFrame
from groundplanner.planners.route import Route
from groundplanner.scenario.model import Building, Delivery, NoFlyZone, Order, Pad, Scenario, Vehicle

GROUND_M = 412.5


def vehicle(kind: str = "multirotor", **kw) -> Vehicle:
    base = dict(name=f"test-{kind}", kind=kind, mav_type=2 if kind == "multirotor" else 20,
                energy_model="wu2025-fitted", energy_params={}, battery=Battery(capacity_wh=100.0),
                cruise_speed_mps=10.0, max_speed_mps=20.0, climb_speed_mps=3.0, descent_speed_mps=2.0,
                max_accel_mps2=2.0, acceptance_radius_m=2.0, max_mission_items=700,
                transition_speed_mps=0.0 if kind == "multirotor" else 8.0)
    base.update(kw)
    return Vehicle(**base)


def scenario(*, kind: str = "multirotor", action: str = "land", hover_s: float = 15.0, clearance_h_m: float = 5.0,
             pickup_height_m: float = 0.0, buildings=None, no_fly=(), lat0: float = 47.3977419,
             lon0: float = 8.5455938, **veh) -> Scenario:
    frame = LocalFrame(lat0, lon0, GROUND_M)
    if buildings is None:
        buildings = (
            Building("tall", box(40, -20, 60, 20), 50.0, 0),                      # the route goes round it
            Building("low", box(100, -10, 110, 10), 8.0, 1),                      # overflown at 30 m
            Building("tower", Point(150, 30).buffer(8, 64), 80.0, 2, circle=(150.0, 30.0, 8.0)),
            Building("far", box(400, 400, 420, 420), 90.0, 3),                    # too far to fence
        )
    order = Order(id="t", pickup=Pad(0.0, 0.0, pickup_height_m), dropoff=Pad(200.0, 0.0, 0.0),
                  vehicle=vehicle(kind, **veh), clearance_h_m=clearance_h_m, clearance_v_m=5.0,
                  delivery=Delivery(action=action, hover_s=hover_s, winch_height_m=10.0))
    return Scenario(name="test", frame=frame, buildings=tuple(buildings), order=order,
                    flight_area=box(-100, -200, 500, 500), no_fly=tuple(no_fly))


def _arc(cx, cy, r, a0, a1, n):
    a = np.linspace(a0, a1, n)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def outbound_xy(clearance_m: float = 5.0, arc_points: int = 40) -> np.ndarray:
    """Pickup (0, 0) -> round 'tall' (box 40..60 x -20..20) on its south side at exactly the
    clearance, arcs round its corners -> past the tower -> drop-off (200, 0)."""
    c = clearance_m
    pts = [np.array([[0.0, 0.0], [20.0, -20.0 - c]])]
    pts.append(np.array([[40.0, -20.0 - c]]))
    pts.append(np.linspace([40.0, -20.0 - c], [60.0, -20.0 - c], 11)[1:])
    pts.append(_arc(60.0, -20.0, c, -np.pi / 2, 0.0, arc_points)[1:])      # round the SE corner
    pts.append(np.array([[60.0 + c, -5.0], [90.0, 0.0], [120.0, 0.0], [200.0, 0.0]]))
    return np.vstack(pts)


def route_from_xy(xy: np.ndarray, *, cruise_z: float = 30.0, speeds=None, pad_z: float = 0.0,
                  end_z: float = 0.0, ret: bool = False, hover_s: float = 15.0, roles_end: str = "dropoff") -> Route:
    """pickup -> climb -> cruise xy[1:-1] -> descend -> dropoff [-> climb -> back -> descend -> home]."""
    def leg(xy, v, z0, z1, first, last, t0):
        pts = [(xy[0, 0], xy[0, 1], z0), (xy[0, 0], xy[0, 1], cruise_z)]
        roles = [first, "climb"]
        sp = [0.0, 0.0]
        t = [t0, t0 + abs(cruise_z - z0) / 3.0]
        for k in range(1, len(xy)):
            L = float(np.hypot(*(xy[k] - xy[k - 1])))
            pts.append((xy[k, 0], xy[k, 1], cruise_z))
            roles.append("descend" if k == len(xy) - 1 else "cruise")
            sp.append(v[k - 1])
            t.append(t[-1] + L / v[k - 1])
        pts.append((xy[-1, 0], xy[-1, 1], z1))
        roles.append(last)
        sp.append(0.0)
        t.append(t[-1] + abs(cruise_z - z1) / 2.0)
        return pts, roles, sp, t

    v = np.full(len(xy) - 1, 10.0) if speeds is None else np.asarray(speeds, float)
    pts, roles, sp, t = leg(xy, v, pad_z, end_z, "pickup", roles_end, 0.0)
    if ret:
        p2, r2, s2, t2 = leg(xy[::-1], v[::-1], end_z, pad_z, "dropoff", "home", t[-1] + hover_s)
        pts += p2[1:]
        roles += r2[1:]
        sp += s2[1:]
        t += t2[1:]
    return Route(planner="test", points_m=np.asarray(pts, float), time_s=np.asarray(t, float),
                 speed_mps=np.asarray(sp, float), roles=tuple(roles), energy_j=1.0, flight_height_m=cruise_z)


def with_vehicle(sc: Scenario, **kw) -> Scenario:
    return sc.with_order(vehicle=replace(sc.vehicle, **kw))


__all__ = ["scenario", "vehicle", "route_from_xy", "outbound_xy", "with_vehicle", "Polygon", "NoFlyZone", "GROUND_M"]
