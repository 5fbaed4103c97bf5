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

Beyond the paper (whose eqs. 5-8 change speed instantly): ``ramp_energy_j`` / ``ramp_time_s``
price the accelerations at vehicle.max_accel_mps2 from rest to each segment's speed and back
(trapezoidal speed profiles: every vertical segment, each horizontal leg from the top of the climb
to the top of the descent), as extra energy and time over the instant model. Corners are not
slowed (the arc polylines turn a few degrees per vertex) and the ramps are priced in calm air.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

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


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def ramp_time_s(length_m: float, speed_mps: float, accel_mps2: float) -> float:
    """Extra time of a rest-to-rest trapezoidal profile over length/speed (0 if accel <= 0)."""
    if accel_mps2 <= 0 or length_m <= 0:
        return 0.0
    if length_m >= speed_mps * speed_mps / accel_mps2:
        return speed_mps / accel_mps2
    return 2.0 * math.sqrt(length_m / accel_mps2) - length_m / speed_mps


def ramp_energy_j(power, length_m: float, speed_mps: float, accel_mps2: float, breaks_mps=()) -> float:
    """Extra energy of a rest-to-rest trapezoidal profile over the instant one.

    ``power(v)`` is the battery power (W) at speed v (vectorised); both profiles cover length_m,
    the instant one at speed_mps throughout, the ramped one accelerating and braking at
    accel_mps2 (peak speed sqrt(a L) when the leg is too short to reach speed_mps). The ramp is
    integrated piecewise (Gauss-Legendre) between the speeds ``breaks_mps`` where the power jumps
    (a VTOL's transition speed)."""
    if accel_mps2 <= 0 or length_m <= 0:
        return 0.0
    v = speed_mps
    if length_m >= v * v / accel_mps2:
        t_ramp = v / accel_mps2
        cruise_m = length_m - v * v / accel_mps2
    else:
        t_ramp = math.sqrt(length_m / accel_mps2)
        cruise_m = 0.0
    cuts = [0.0] + sorted(b / accel_mps2 for b in breaks_mps if 0.0 < b / accel_mps2 < t_ramp) + [t_ramp]
    ramps = 0.0
    for t0, t1 in zip(cuts[:-1], cuts[1:]):
        t = t0 + 0.5 * (t1 - t0) * (_GL_X + 1.0)
        ramps += 2.0 * 0.5 * (t1 - t0) * float(np.dot(_GL_W, np.asarray(power(accel_mps2 * t), float)))
    p_v = float(np.asarray(power(np.asarray([v])), float)[0])
    return ramps + cruise_m / v * p_v - length_m / v * p_v


def leg_ramps(scenario: Scenario, model, polyline: np.ndarray, height_m: float, z_from_m: float,
              z_to_m: float) -> tuple[float, float]:
    """(extra energy J, extra time s) of the accelerations of one leg (climb, cruise, descent)."""
    v = scenario.vehicle
    a = float(v.max_accel_mps2)
    h0 = scenario.frame.ground_elevation_m
    up, down = abs(height_m - z_from_m), abs(height_m - z_to_m)
    length = float(np.sum(np.hypot(*np.diff(polyline, axis=0).T))) if len(polyline) > 1 else 0.0
    alt = h0 + height_m
    e = (ramp_energy_j(lambda s: model.power_w(np.zeros_like(s), s, h0 + 0.5 * (z_from_m + height_m)),
                       up, v.climb_speed_mps, a)
         + ramp_energy_j(lambda s: model.power_w(np.zeros_like(s), -s, h0 + 0.5 * (z_to_m + height_m)),
                         down, v.descent_speed_mps, a)
         + ramp_energy_j(lambda s: model.power_w(s, np.zeros_like(s), alt), length, v.cruise_speed_mps, a,
                         breaks_mps=(float(getattr(model, "transition_speed_mps", 0.0) or 0.0),
                                     float(v.transition_speed_mps or 0.0))))
    t = (ramp_time_s(up, v.climb_speed_mps, a) + ramp_time_s(down, v.descent_speed_mps, a)
         + ramp_time_s(length, v.cruise_speed_mps, a))
    return float(e), float(t)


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

    a = float(v.max_accel_mps2)

    def vertical_dt(dz, speed):
        return abs(dz) / speed + ramp_time_s(abs(dz), speed, a)

    def cruise(poly):
        seg = np.hypot(*np.diff(poly, axis=0).T)
        # the acceleration and braking time of the leg: half on its first, half on its last segment
        extra = ramp_time_s(float(seg.sum()), v.cruise_speed_mps, a)
        for k in range(1, len(poly)):
            last = k == len(poly) - 1
            dt = float(seg[k - 1]) / v.cruise_speed_mps + (0.5 * extra if k == 1 else 0.0) + (0.5 * extra if last else 0.0)
            add(poly[k, 0], poly[k, 1], height_m, "descend" if last else "cruise",
                0.0 if last else v.cruise_speed_mps, dt)

    add(polyline[0, 0], polyline[0, 1], zp, "pickup", 0.0, 0.0)
    add(polyline[0, 0], polyline[0, 1], height_m, "climb", 0.0, vertical_dt(height_m - zp, v.climb_speed_mps))
    cruise(polyline)
    add(polyline[-1, 0], polyline[-1, 1], zd, "dropoff", 0.0, vertical_dt(height_m - zd, v.descent_speed_mps))
    if o.return_to_launch:
        back = polyline[::-1]
        # the delivery dwell happens at the dropoff vertex: the return climb starts after it
        t += o.delivery.hover_s
        add(back[0, 0], back[0, 1], height_m, "climb", 0.0, vertical_dt(height_m - zd, v.climb_speed_mps))
        cruise(back)
        add(back[-1, 0], back[-1, 1], zp, "home", 0.0, vertical_dt(height_m - zp, v.descent_speed_mps))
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
