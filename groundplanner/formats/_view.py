"""What the viewing formats (GeoJSON, KML) draw: the mission's flight path, fence shapes, route.

The mission path is the sequence of positions the items fly to, with altitude AMSL, the commanded
ground speed in force on the leg into each vertex and an estimated time: a leg takes the longer of
its horizontal length at the commanded speed (the .plan hover/cruise speed until the first
DO_CHANGE_SPEED) and its height change at the vehicle's climb or descent speed (when the vehicle
is known; else the 3D length at the commanded speed), so take-off and landing columns are timed at
the vertical speeds; NAV_DELAY and NAV_LOITER_TIME add their time at the vertex, and a scheduled
start (``Mission.start_wait_s``, waited disarmed on the pad) its wait at home first. It is an estimate
for display, not playback.

Times are seconds from take-off; the views put them on a clock at ``start_time``:
:func:`report_start_time` (the order's departure, else the planning time recorded in report.json),
so every export of one report is the same file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np
from pyproj import Geod

from ..errors import InputError
from ..mission import commands as C
from ..mission.items import MAV_FRAME_GLOBAL, Mission

_GEOD = Geod(ellps="WGS84")


@dataclass(frozen=True)
class PathVertex:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    speed_mps: float      # commanded ground speed on the leg into this vertex (0 at rest)
    time_s: float         # estimated time at arrival (or at the end of a wait)
    item_seq: int | None  # mission item that put it here (None: home)
    command: int | None


def _alt_amsl(mission: Mission, frame: int, z: float, lat: float | None = None, lon: float | None = None,
              ground_amsl=None) -> float:
    if frame in (MAV_FRAME_GLOBAL, 5):   # MAV_FRAME_GLOBAL(_INT): AMSL
        return float(z)
    if frame in (10, 11) and ground_amsl is not None and lat is not None:
        # MAV_FRAME_GLOBAL_TERRAIN_ALT(_INT): above the scenario's ground under the item
        return float(ground_amsl(lat, lon) + z)
    # MAV_FRAME_GLOBAL_RELATIVE_ALT and the other relative frames: metres above home.
    return float(mission.home_alt_m + z)


#: the clock of views made without a departure or a report (a fixed date: the same file every time)
DEFAULT_START = datetime(2000, 1, 1, tzinfo=timezone.utc)


def parse_utc(text) -> datetime | None:
    """An ISO 8601 time as written in report.json ("...Z" or with an offset), None if absent/bad."""
    if not isinstance(text, str) or not text:
        return None
    try:
        t = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        return None
    return t if t.tzinfo is not None else t.replace(tzinfo=timezone.utc)


def report_start_time(report) -> datetime:
    """When the exported tracks start: the order's departure recorded in report.json
    (``scenario.departure_utc``), else the planning time (``planned_utc``), else DEFAULT_START."""
    if isinstance(report, dict):
        sc = report.get("scenario") if isinstance(report.get("scenario"), dict) else {}
        for t in (sc.get("departure_utc"), report.get("planned_utc")):
            parsed = parse_utc(t)
            if parsed is not None:
                return parsed
    return DEFAULT_START


def report_view_settings(report) -> dict:
    """The view settings a report.json carries: ``start_time`` (report_start_time),
    ``ground_elevation_m`` (scenario.origin) and ``vertical_speeds_mps`` (the vehicle's climb and
    descent speeds); keys the report lacks are left out."""
    out: dict = {"start_time": report_start_time(report)}
    if not isinstance(report, dict):
        return out
    origin = (report.get("scenario") or {}).get("origin") if isinstance(report.get("scenario"), dict) else None
    g = origin.get("ground_elevation_m") if isinstance(origin, dict) else None
    if isinstance(g, (int, float)) and not isinstance(g, bool) and math.isfinite(g):
        out["ground_elevation_m"] = float(g)
    veh = report.get("vehicle") if isinstance(report.get("vehicle"), dict) else {}
    vs = (veh.get("climb_speed_mps"), veh.get("descent_speed_mps"))
    if all(isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in vs):
        out["vertical_speeds_mps"] = (float(vs[0]), float(vs[1]))
    return out


def view_settings(mission: Mission, scenario=None, *, start_time: datetime | None = None,
                  ground_elevation_m: float | None = None,
                  vertical_speeds_mps: tuple[float, float] | None = None):
    """(start_time, ground_elevation_m, vertical_speeds_mps) of a view: the values given, else the
    scenario's (order departure, frame ground, vehicle climb/descent speeds), else DEFAULT_START,
    the home altitude (heights are then above home) and None."""
    if scenario is not None:
        if start_time is None and scenario.order.departure is not None:
            start_time = scenario.order.departure
        if ground_elevation_m is None:
            ground_elevation_m = scenario.frame.ground_elevation_m
        if vertical_speeds_mps is None:
            vertical_speeds_mps = (scenario.vehicle.climb_speed_mps, scenario.vehicle.descent_speed_mps)
    if start_time is None:
        start_time = DEFAULT_START
    if ground_elevation_m is None:
        ground_elevation_m = mission.home_alt_m
    return start_time.astimezone(timezone.utc), float(ground_elevation_m), vertical_speeds_mps


def mission_path(mission: Mission, vertical_speeds_mps: tuple[float, float] | None = None,
                 ground_amsl=None) -> list[PathVertex]:
    """Positions the mission flies through, starting at home (see module docstring).

    ``vertical_speeds_mps`` = (climb, descent) of the vehicle, both > 0, or None when unknown;
    ``ground_amsl(lat, lon)`` the ground AMSL (m) for terrain-frame items (None: above home's
    ground, as on flat ground).
    """
    lat, lon, alt = mission.home_lat_deg, mission.home_lon_deg, mission.home_alt_m
    speed = float(mission.hover_speed_mps if mission.mav_type != 1 else mission.cruise_speed_mps) or 1.0
    t = 0.0
    out = [PathVertex(lat, lon, alt, 0.0, 0.0, None, None)]
    if mission.start_wait_s > 0:
        # a scheduled start: the vehicle waits on the pad, disarmed, before the first item
        t = float(mission.start_wait_s)
        out.append(PathVertex(lat, lon, alt, 0.0, t, None, None))

    def go(nlat, nlon, nalt, seq, cmd):
        nonlocal lat, lon, alt, t
        _, _, d_h = _GEOD.inv(lon, lat, nlon, nlat)
        dz = nalt - alt
        if vertical_speeds_mps is not None:
            vz = vertical_speeds_mps[0] if dz > 0 else vertical_speeds_mps[1]
            t += max(d_h / max(speed, 0.1), abs(dz) / max(vz, 0.1))
        else:
            t += math.hypot(d_h, dz) / max(speed, 0.1)
        lat, lon, alt = nlat, nlon, nalt
        out.append(PathVertex(lat, lon, alt, speed, t, seq, cmd))

    for it in mission.items:
        cmd = it.command
        if cmd == C.DO_CHANGE_SPEED and it.param2 > 0:
            speed = float(it.param2)
        elif cmd in C.POSITIONAL:
            nlat, nlon = (it.x / 1e7, it.y / 1e7) if (it.x or it.y) else (lat, lon)
            go(nlat, nlon, _alt_amsl(mission, it.frame, it.z, nlat, nlon, ground_amsl), it.seq, cmd)
            if cmd == C.NAV_LOITER_TIME and it.param1 > 0:
                t += float(it.param1)
                out.append(PathVertex(lat, lon, alt, 0.0, t, it.seq, cmd))
        elif cmd == C.NAV_DELAY and it.param1 > 0:
            t += float(it.param1)
            out.append(PathVertex(lat, lon, alt, 0.0, t, it.seq, cmd))
        elif cmd == C.NAV_RETURN_TO_LAUNCH:
            go(mission.home_lat_deg, mission.home_lon_deg, alt, it.seq, cmd)
            go(mission.home_lat_deg, mission.home_lon_deg, mission.home_alt_m, it.seq, cmd)
    return out


def scenario_ground_amsl(scenario):
    """ground_amsl(lat, lon) of a scenario with a terrain model, else None: the ground a
    terrain-frame item's altitude counts from (``Scenario.follow_ground_m``, as mission.frames)."""
    if scenario is None or getattr(scenario, "terrain", None) is None:
        return None

    def ground(lat, lon):
        x, y = scenario.frame.to_local(lat, lon)
        return float(scenario.follow_ground_m(float(x), float(y))) + scenario.frame.ground_elevation_m

    return ground


def circle_ring(lat_deg: float, lon_deg: float, radius_m: float, n: int = 64) -> list[tuple[float, float]]:
    """(lon, lat) ring approximating a circle on the ellipsoid, closed."""
    az = np.linspace(0.0, 360.0, n, endpoint=False)
    lons, lats, _ = _GEOD.fwd(np.full(n, lon_deg), np.full(n, lat_deg), az, np.full(n, radius_m))
    ring = [(float(a), float(b)) for a, b in zip(lons, lats)]
    return ring + [ring[0]]


@dataclass(frozen=True)
class FenceShape:
    inclusion: bool
    ring_lonlat: list[tuple[float, float]]        # closed ring
    circle: tuple[float, float, float] | None     # (lat, lon, radius_m) for circles


def fence_shapes(mission: Mission) -> list[FenceShape]:
    shapes: list[FenceShape] = []
    i, fence = 0, list(mission.fence)
    while i < len(fence):
        it = fence[i]
        if it.command in (C.FENCE_POLYGON_VERTEX_INCLUSION, C.FENCE_POLYGON_VERTEX_EXCLUSION):
            n = max(int(it.param1), 1)
            group = [g for g in fence[i:i + n] if g.command == it.command]
            ring = [(g.y / 1e7, g.x / 1e7) for g in group]
            shapes.append(FenceShape(it.command == C.FENCE_POLYGON_VERTEX_INCLUSION, ring + ring[:1], None))
            i += max(len(group), 1)
        elif it.command in (C.FENCE_CIRCLE_INCLUSION, C.FENCE_CIRCLE_EXCLUSION):
            lat, lon = it.x / 1e7, it.y / 1e7
            shapes.append(FenceShape(it.command == C.FENCE_CIRCLE_INCLUSION,
                                     circle_ring(lat, lon, float(it.param1)), (lat, lon, float(it.param1))))
            i += 1
        else:
            i += 1
    return shapes


@dataclass(frozen=True)
class RouteView:
    """A planner Route in WGS84 for display: per-vertex lon/lat, altitude AMSL, speed, time."""

    lon_deg: np.ndarray
    lat_deg: np.ndarray
    alt_amsl_m: np.ndarray
    height_m: np.ndarray
    speed_mps: np.ndarray
    time_s: np.ndarray
    roles: tuple[str, ...]
    planner: str


def route_view_from_table(rows: list[dict], planner: str = "") -> RouteView:
    """RouteView from a report.json "route" table (rows with lat_deg, lon_deg, alt_amsl_m, z_m,
    speed_mps, time_s, role)."""
    try:
        col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
        return RouteView(lon_deg=col("lon_deg"), lat_deg=col("lat_deg"), alt_amsl_m=col("alt_amsl_m"),
                         height_m=col("z_m"), speed_mps=col("speed_mps"), time_s=col("time_s"),
                         roles=tuple(str(r.get("role", "")) for r in rows), planner=planner)
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"report route table is malformed ({err})", where="$.route") from None


#: the last route_view made (route, frame, view): route.geojson, route.kml and mission.html of one
#: plan draw the same route (70,003 vertices at corridor N = 10000, a pyproj call each time)
_LAST_VIEW: list = []


def route_view(route, scenario) -> RouteView:
    if isinstance(route, RouteView):
        return route
    if scenario is None:
        raise InputError("a route needs its scenario (for the local frame) to be drawn")
    if _LAST_VIEW and _LAST_VIEW[0] is route and _LAST_VIEW[1] is scenario.frame:
        return _LAST_VIEW[2]
    view = _route_view(route, scenario)
    _LAST_VIEW[:] = [route, scenario.frame, view]
    return view


def _route_view(route, scenario) -> RouteView:
    pts = np.asarray(route.points_m, dtype=float)
    lat, lon = scenario.frame.to_wgs84(pts[:, 0], pts[:, 1])
    return RouteView(
        lon_deg=np.asarray(lon, dtype=float), lat_deg=np.asarray(lat, dtype=float),
        alt_amsl_m=np.asarray(scenario.frame.amsl(pts[:, 2]), dtype=float), height_m=pts[:, 2].copy(),
        speed_mps=np.asarray(route.speed_mps, dtype=float), time_s=np.asarray(route.time_s, dtype=float),
        roles=tuple(route.roles), planner=route.planner,
    )


#: the views (route.geojson, route.kml, mission.html, plan.png) of a scene of more than
#: VIEW_ALL_BUILDINGS_MAX buildings carry the buildings whose footprint comes within NEAR_ROUTE_M
#: of the horizontal track (docs/formats.md): a city of 10,000 buildings would otherwise put
#: megabytes of roofs nobody looks at in every order's files; the full set is the user's own
#: input. Smaller scenes (every bundled mission) carry every building.
NEAR_ROUTE_M = 300.0
VIEW_ALL_BUILDINGS_MAX = 1000


def track_xy(scenario, mission=None, route=None) -> np.ndarray | None:
    """(N, 2) local metres of the horizontal track: the route's points, else the mission's path."""
    if route is not None and getattr(route, "points_m", None) is not None and len(route.points_m):
        return np.asarray(route.points_m, float)[:, :2]
    if mission is not None:
        path = mission_path(mission)
        if path:
            x, y = scenario.frame.to_local(np.array([v.lat_deg for v in path]), np.array([v.lon_deg for v in path]))
            return np.column_stack([np.atleast_1d(x), np.atleast_1d(y)]).astype(float)
    return None


def buildings_near(scenario, xy: np.ndarray | None, distance_m: float = NEAR_ROUTE_M,
                   all_max: int | None = None) -> list[int]:
    """Indices (ascending) of the buildings the views draw: those within distance_m of the track
    xy (N, 2) local metres; every building when the scene has at most all_max or there is no track."""
    import shapely

    n = len(scenario.buildings)
    if xy is None or len(xy) == 0 or n <= (VIEW_ALL_BUILDINGS_MAX if all_max is None else all_max):
        return list(range(n))
    track = shapely.LineString(xy) if len(xy) > 1 else shapely.Point(xy[0])
    from ..mission.flown import scene_geoms   # the STRtree of the footprints, kept per scene

    tree = scene_geoms(scenario.buildings)[2]
    return sorted(int(i) for i in tree.query(track, predicate="dwithin", distance=float(distance_m)))


#: building_rings' converted rings, per building set and frame origin: a batch's orders on one
#: scene and the two views of one order (route.geojson, route.kml) convert each building once.
#: Keyed by the buildings tuple's id, which the entry keeps alive (so the id is not reused).
_RINGS: dict[tuple, tuple[object, dict[int, list]]] = {}
_RINGS_MAX = 4


def building_rings(scenario, only=None) -> list[tuple[object, list[list[tuple[float, float]]]]]:
    """(building, [exterior ring (lon, lat), hole rings...] per polygon part) for every building,
    or for the buildings of the indices ``only``. Converted to WGS84 once per scene (_RINGS) and
    in one pyproj call for all the rings still missing (the same numbers as ring by ring: the
    transform is per point)."""
    bs = scenario.buildings
    key = (id(bs), float(scenario.frame.lat0_deg), float(scenario.frame.lon0_deg))
    entry = _RINGS.get(key)
    if entry is None or entry[0] is not bs:
        while len(_RINGS) >= _RINGS_MAX:
            _RINGS.pop(next(iter(_RINGS)))
        entry = _RINGS[key] = (bs, {})
    done = entry[1]
    want = range(len(bs)) if only is None else list(only)
    missing = [i for i in dict.fromkeys(want) if i not in done]
    if missing:
        parts: list[tuple[int, object, int]] = []      # (building index, building, rings in the part)
        xys: list[np.ndarray] = []
        for i in missing:
            b = bs[i]
            for g in getattr(b.footprint, "geoms", [b.footprint]):
                rings = [g.exterior] + list(g.interiors)
                parts.append((i, b, len(rings)))
                xys.extend(np.asarray(r.coords, dtype=float)[:, :2] for r in rings)
        if xys:
            xy = np.concatenate(xys)
            lat, lon = scenario.frame.to_wgs84(xy[:, 0], xy[:, 1])
            lon, lat = np.atleast_1d(lon).tolist(), np.atleast_1d(lat).tolist()
        for i in missing:
            done[i] = []
        at, r = 0, 0
        for i, b, n_rings in parts:
            ll = []
            for _ in range(n_rings):
                n = len(xys[r])
                ll.append(list(zip(lon[at:at + n], lat[at:at + n])))
                at += n
                r += 1
            done[i].append((b, ll))
    return [part for i in want for part in done[i]]
