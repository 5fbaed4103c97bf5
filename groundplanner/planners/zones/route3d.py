"""Energy of a zone (Li & Liu 2022 eqs. 5-8, through the vehicle's energy model) and the 3D route.

Phases (all heights above ground, AMSL = height + frame.ground_elevation_m):
  take-off   vertical climb at vehicle.climb_speed_mps from the pickup pad to the zone height,
             eq. (6) integrated by energy.vertical_energy_j;
  cruise     each segment of the flyable polyline at vehicle.cruise_speed_mps GROUND speed, power at
             the airspeed given the order's wind along that segment, eq. (5) by
             energy.cruise_energy_j;
  landing    vertical descent at vehicle.descent_speed_mps to the drop-off pad, or to pad height +
             delivery.winch_height_m for "winch"/"drop", eq. (7);
  delivery   hover power (v_h = v_z = 0) at the drop-off vertex for delivery.hover_s;
  return     when order.return_to_launch: the same zone back, with payload 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...scenario.model import Scenario
from ..route import Route

HOVER_ACTIONS = ("winch", "drop")


@dataclass(frozen=True)
class LegEnergy:
    takeoff_j: float
    cruise_j: float
    landing_j: float
    cruise_length_m: float

    @property
    def total_j(self) -> float:
        return self.takeoff_j + self.cruise_j + self.landing_j


def _energy_api():
    from ...energy import cruise_energy_j, vertical_energy_j

    return vertical_energy_j, cruise_energy_j


def dropoff_height_m(scenario: Scenario) -> float:
    o = scenario.order
    extra = o.delivery.winch_height_m if o.delivery.action in HOVER_ACTIONS else 0.0
    return o.dropoff.height_m + extra


def leg_energy(scenario: Scenario, model, polyline: np.ndarray, height_m: float, z_from_m: float,
               z_to_m: float, *, length_scale: float = 1.0) -> LegEnergy:
    """Energy (J) of one leg: climb z_from -> height, cruise along polyline (M, 2), descend -> z_to.

    length_scale multiplies every cruise segment (Li & Liu 2022 section 5.3.2 / Table 10: the
    "large area" is the same route with a 10x horizontal length)."""
    vertical_energy_j, cruise_energy_j = _energy_api()
    v = scenario.vehicle
    o = scenario.order
    h0 = scenario.frame.ground_elevation_m
    takeoff = vertical_energy_j(model, h0 + z_from_m, h0 + height_m, v.climb_speed_mps)
    landing = vertical_energy_j(model, h0 + height_m, h0 + z_to_m, v.descent_speed_mps)
    seg = np.diff(polyline, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cruise = 0.0
    calm = o.wind.is_calm
    for d, L in zip(seg, lengths):
        if L <= 0:
            continue
        cruise += cruise_energy_j(model, float(L) * length_scale, v.cruise_speed_mps, h0 + height_m,
                                  track_dir=None if calm else (float(d[0] / L), float(d[1] / L)),
                                  wind=None if calm else o.wind, height_m=height_m)
    return LegEnergy(float(takeoff), float(cruise), float(landing), float(lengths.sum() * length_scale))


def hover_energy_j(scenario: Scenario, model, height_m: float) -> float:
    o = scenario.order
    if o.delivery.hover_s <= 0:
        return 0.0
    p = float(model.power_w(0.0, 0.0, scenario.frame.ground_elevation_m + height_m))
    return p * o.delivery.hover_s


def build_route(scenario: Scenario, polyline: np.ndarray, height_m: float, *, energy_j: float,
                table: tuple[dict, ...], extras: dict) -> Route:
    """pickup -> climb -> cruise vertices -> descend -> dropoff [-> climb -> ... -> home]."""
    v = scenario.vehicle
    o = scenario.order
    zp, zd = o.pickup.height_m, dropoff_height_m(scenario)
    pts, roles, speeds, times = [], [], [], []
    t = 0.0

    def add(x, y, z, role, speed, dt):
        nonlocal t
        t += dt
        pts.append((float(x), float(y), float(z)))
        roles.append(role)
        speeds.append(float(speed))
        times.append(t)

    def leg(poly, z_from, z_to, first_role, last_role, dwell_s):
        add(poly[0, 0], poly[0, 1], z_from, first_role, 0.0, dwell_s)
        add(poly[0, 0], poly[0, 1], height_m, "climb", 0.0, abs(height_m - z_from) / v.climb_speed_mps)
        for k in range(1, len(poly)):
            L = float(np.hypot(*(poly[k] - poly[k - 1])))
            last = k == len(poly) - 1
            add(poly[k, 0], poly[k, 1], height_m, "descend" if last else "cruise",
                0.0 if last else v.cruise_speed_mps, L / v.cruise_speed_mps)
        add(poly[-1, 0], poly[-1, 1], z_to, last_role, 0.0, abs(height_m - z_to) / v.descent_speed_mps)

    leg(polyline, zp, zd, "pickup", "dropoff", 0.0)
    if o.return_to_launch:
        back = polyline[::-1]
        # the delivery dwell happens at the dropoff vertex: the return climb starts after it
        t += o.delivery.hover_s
        add(back[0, 0], back[0, 1], height_m, "climb", 0.0, abs(height_m - zd) / v.climb_speed_mps)
        for k in range(1, len(back)):
            L = float(np.hypot(*(back[k] - back[k - 1])))
            last = k == len(back) - 1
            add(back[k, 0], back[k, 1], height_m, "descend" if last else "cruise",
                0.0 if last else v.cruise_speed_mps, L / v.cruise_speed_mps)
        add(back[-1, 0], back[-1, 1], zp, "home", 0.0, abs(height_m - zp) / v.descent_speed_mps)
    return Route(
        planner="zones",
        points_m=np.asarray(pts, float),
        time_s=np.asarray(times, float),
        speed_mps=np.asarray(speeds, float),
        roles=tuple(roles),
        energy_j=float(energy_j),
        flight_height_m=float(height_m),
        table=table,
        extras=extras,
    )
