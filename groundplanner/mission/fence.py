"""Geofence and rally points of a built mission.

Fence (MAV_MISSION_TYPE_FENCE items, frame MAV_FRAME_GLOBAL, param1 = vertex count or radius), in
this order (the canonical order a .plan round-trips and MAVSDK's importer returns):

1. one inclusion polygon: the exterior ring of ``scenario.flight_area``;
2. one exclusion polygon per *avoided* building (each part of a MultiPolygon footprint; holes are
   ignored), and per no-fly zone;
3. one exclusion circle per avoided building given as a circle (Building.circle).

A building is *avoided* when (a) it is an obstacle at the route's lowest cruise height - its roof
plus the order's vertical clearance is above that height (height_m + clearance_v_m > z_cruise_min),
so the route cannot simply overfly it - and (b) its footprint comes within AVOID_DISTANCE_M =
max(50 m, 4 x clearance_h_m) of the flown path's ground track, and (c) the ground track does not
enter its footprint (shrunk by TOUCH_EPS_M = 5 cm, so a route touching it at clearance 0 counts) (a 2D exclusion fence over a building that the mission overflies would be
breached). Autopilot fences are 2D prisms, so (c) also applies to no-fly zones: one the path
crosses (above its ceiling or below its floor) is left out and listed in Mission.meta.

Fence margin: an autopilot keeps FENCE_MARGIN_M (ArduPilot FENCE_MARGIN, default 2 m) from its
fences, so the flown path must stay at least that far inside the inclusion polygon and outside
every exclusion one. The planner plans inside ``inner_area`` (the flight area inset by the
margin), pads excepted: a pad closer than the margin to the edge is left along the shortest
access leg into the inner area (``pad_zone_radius_m``: that leg plus the acceptance radius is the
only place the flown path is nearer the edge). An exclusion fence the flown path comes closer to
than the margin (clearance below 2 m, the paper's 0 m) is written inset by what is missing
(footprint shrunk, circle radius reduced; Mission.meta["fence_inset_m"]), so the fence the
autopilot holds is always the margin away from the path it flies.

Rally points (MAV_CMD_NAV_RALLY_POINT, frame 3): the pickup pad and the drop-off pad, at the
route's highest cruise height above home, so an RTL to the nearest rally point flies no lower
than the mission did.
"""

from __future__ import annotations

import logging

import numpy as np
import shapely
from shapely.geometry import LineString, Point

from . import commands as C
from .flown import QUANTISATION_M, scene_geoms
from .items import MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY, MissionItem, deg_to_e7

log = logging.getLogger(__name__)


TOUCH_EPS_M = 0.05   # a track touching a footprint (clearance 0) still avoids it
FENCE_MARGIN_M = 2.0  # ArduPilot FENCE_MARGIN default (AC_FENCE_MARGIN_DEFAULT)
PAD_ZONE_SLACK_M = 0.5  # beyond the access leg and the acceptance radius (rounding, take-off top)
INSET_SLACK_M = 0.05    # an inset fence stands this much more than the margin from the path


def inner_area(area, margin_m: float = FENCE_MARGIN_M):
    """The flight area inset by margin_m (mitred joins: the edges move in by exactly the margin);
    an empty geometry when the area is narrower than twice the margin."""
    return shapely.buffer(area, -float(margin_m), join_style="mitre")


def pad_zone_radius_m(pad_xy, inner, acceptance_radius_m: float) -> float:
    """Radius (m) round a pad within which the flown path may come closer to the area's edge
    than the margin: the access leg from the pad into ``inner`` plus the acceptance radius."""
    if inner.is_empty:
        return 0.0
    d = float(shapely.distance(inner, Point(float(pad_xy[0]), float(pad_xy[1]))))
    return 0.0 if d <= 1e-9 else d + float(acceptance_radius_m) + PAD_ZONE_SLACK_M


def allowed_region(area, pads_xy, acceptance_radius_m: float, margin_m: float = FENCE_MARGIN_M):
    """Where the flown path may be: ``inner_area`` and each pad's zone (module docstring), within
    the area."""
    inner = inner_area(area, margin_m)
    parts = [inner]
    for p in pads_xy:
        r = pad_zone_radius_m(p, inner, acceptance_radius_m)
        if r > 0:
            parts.append(shapely.intersection(area, Point(float(p[0]), float(p[1])).buffer(r, 32)))
    return shapely.union_all(parts)


def avoid_distance_m(clearance_h_m: float) -> float:
    return max(50.0, 4.0 * clearance_h_m)


def _ring_items(frame, ring_xy: np.ndarray, command: int) -> list[MissionItem]:
    xy = np.asarray(ring_xy, dtype=float)
    if len(xy) > 1 and np.allclose(xy[0], xy[-1]):
        xy = xy[:-1]
    lat, lon = frame.to_wgs84(xy[:, 0], xy[:, 1])
    lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
    n = len(xy)
    return [MissionItem(command=command, frame=MAV_FRAME_GLOBAL, param1=float(n), x=deg_to_e7(a), y=deg_to_e7(b),
                        z=0.0, autocontinue=0, mission_type=MISSION_TYPE_FENCE) for a, b in zip(lat, lon)]


def avoided_buildings(scenario, track_xy: np.ndarray, z_cruise_min_m: float) -> list:
    """Buildings the route avoids (rule in the module docstring), in scenario order."""
    o = scenario.order
    if len(track_xy) < 2:
        return []
    track = LineString(track_xy)
    near = avoid_distance_m(o.clearance_h_m)
    out = []
    if not scenario.buildings:
        return out
    # the footprints' STRtree's candidates (1 m wider: the distance test below is the exact one),
    # in scenario order, instead of a distance to every building of a city
    _, _, tree = scene_geoms(scenario.buildings)
    for i in np.sort(tree.query(track, predicate="dwithin", distance=near + 1.0)):
        b = scenario.buildings[int(i)]
        if not scenario.roof_m(b) + o.clearance_v_m > z_cruise_min_m + 1e-6:  # roof on its ground
            continue
        if b.footprint.distance(track) > near:
            continue
        inner = b.footprint.buffer(-TOUCH_EPS_M)
        if not inner.is_empty and inner.intersects(track):
            continue
        out.append(b)
    return out


def _inset(track, geom, margin_m: float) -> float:
    """How far (m) to inset an exclusion fence over geom so the track stays margin_m from it."""
    d = float(shapely.distance(geom, track))
    return 0.0 if d >= margin_m else margin_m - d + INSET_SLACK_M


def build_fence(scenario, track_xy: np.ndarray, z_cruise_min_m: float, *,
                margin_m: float = FENCE_MARGIN_M) -> tuple[list[MissionItem], dict]:
    """Fence items (module docstring order) and a meta dict (ids fenced / inset / left out)."""
    frame = scenario.frame
    items: list[MissionItem] = []
    area = scenario.flight_area
    items += _ring_items(frame, np.asarray(area.exterior.coords), C.FENCE_POLYGON_VERTEX_INCLUSION)
    track = LineString(track_xy) if len(track_xy) >= 2 else Point(track_xy[0])
    if not area.buffer(QUANTISATION_M).covers(track):  # (pads on the edge: rounded to degE7)
        log.warning("the flown path leaves the flight area: the inclusion fence will be breached")
    avoided = avoided_buildings(scenario, track_xy, z_cruise_min_m)
    circles: list[MissionItem] = []
    inset_m: dict[str, float] = {}
    dropped: list[str] = []

    def polygons(label, geom) -> None:
        ins = _inset(track, geom, margin_m)
        if ins > 0:
            geom = shapely.buffer(geom, -ins)
            inset_m[label] = round(ins, 3)
        parts = [g for g in getattr(geom, "geoms", [geom]) if not g.is_empty and g.area > 0]
        if not parts:
            dropped.append(label)
            return
        for part in parts:
            items.extend(_ring_items(frame, np.asarray(part.exterior.coords), C.FENCE_POLYGON_VERTEX_EXCLUSION))

    for b in avoided:
        if b.circle is not None:
            cx, cy, r = b.circle
            ins = _inset(track, b.footprint, margin_m)
            if ins > 0:
                inset_m[b.id] = round(ins, 3)
            if r - ins <= 0:
                dropped.append(b.id)
                continue
            lat, lon = frame.to_wgs84(cx, cy)
            circles.append(MissionItem(command=C.FENCE_CIRCLE_EXCLUSION, frame=MAV_FRAME_GLOBAL, param1=float(r - ins),
                                       x=deg_to_e7(float(lat)), y=deg_to_e7(float(lon)), z=0.0, autocontinue=0,
                                       mission_type=MISSION_TYPE_FENCE))
            continue
        polygons(b.id, b.footprint)
    nfz_in, nfz_out = [], []
    for z in scenario.no_fly:
        if z.polygon.intersects(track):
            nfz_out.append(z.id)
            log.warning("no-fly zone %s is crossed by the flown path (above or below it); not fenced", z.id)
            continue
        polygons(f"no-fly {z.id}", shapely.Polygon(z.polygon.exterior.coords))
        nfz_in.append(z.id)
    if dropped:
        log.warning("exclusion fences of %s left out: the margin the flown path needs leaves nothing of them",
                    ", ".join(dropped))
    meta = {"avoided_buildings": [b.id for b in avoided], "fenced_no_fly": nfz_in, "unfenced_no_fly": nfz_out,
            "avoid_distance_m": avoid_distance_m(scenario.order.clearance_h_m), "z_cruise_min_m": z_cruise_min_m,
            "fence_margin_m": float(margin_m), "fence_inset_m": inset_m, "fence_dropped": dropped}
    return items + circles, meta


def build_rally(scenario, z_rel_home_m: float) -> list[MissionItem]:
    o = scenario.order
    out = []
    for pad in (o.pickup, o.dropoff):
        lat, lon = scenario.frame.to_wgs84(pad.x_m, pad.y_m)
        out.append(MissionItem(command=C.NAV_RALLY_POINT, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT,
                               x=deg_to_e7(float(lat)), y=deg_to_e7(float(lon)), z=float(z_rel_home_m),
                               autocontinue=0, mission_type=MISSION_TYPE_RALLY))
    return out


__all__ = ["avoided_buildings", "build_fence", "build_rally", "avoid_distance_m", "FENCE_MARGIN_M", "inner_area",
           "pad_zone_radius_m", "allowed_region"]
