"""What the viewing formats (GeoJSON, KML) draw: the mission's flight path, fence shapes, route.

The mission path is the sequence of positions the items fly to, with altitude AMSL, the commanded
ground speed in force on the leg into each vertex and an estimated time: legs flown at the
commanded speed (the .plan hover/cruise speed until the first DO_CHANGE_SPEED), NAV_DELAY and
NAV_LOITER_TIME add their time at the vertex. It is an estimate for display, not playback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def _alt_amsl(mission: Mission, frame: int, z: float) -> float:
    if frame == MAV_FRAME_GLOBAL:
        return float(z)
    # MAV_FRAME_GLOBAL_RELATIVE_ALT and the other relative frames: metres above home.
    return float(mission.home_alt_m + z)


def mission_path(mission: Mission) -> list[PathVertex]:
    """Positions the mission flies through, starting at home (see module docstring)."""
    lat, lon, alt = mission.home_lat_deg, mission.home_lon_deg, mission.home_alt_m
    speed = float(mission.hover_speed_mps if mission.mav_type != 1 else mission.cruise_speed_mps) or 1.0
    t = 0.0
    out = [PathVertex(lat, lon, alt, 0.0, 0.0, None, None)]

    def go(nlat, nlon, nalt, seq, cmd):
        nonlocal lat, lon, alt, t
        _, _, d_h = _GEOD.inv(lon, lat, nlon, nlat)
        d = math.hypot(d_h, nalt - alt)
        t += d / max(speed, 0.1)
        lat, lon, alt = nlat, nlon, nalt
        out.append(PathVertex(lat, lon, alt, speed, t, seq, cmd))

    for it in mission.items:
        cmd = it.command
        if cmd == C.DO_CHANGE_SPEED and it.param2 > 0:
            speed = float(it.param2)
        elif cmd in C.POSITIONAL:
            nlat, nlon = (it.x / 1e7, it.y / 1e7) if (it.x or it.y) else (lat, lon)
            go(nlat, nlon, _alt_amsl(mission, it.frame, it.z), it.seq, cmd)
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


def route_view(route, scenario) -> RouteView:
    if isinstance(route, RouteView):
        return route
    if scenario is None:
        raise InputError("a route needs its scenario (for the local frame) to be drawn")
    pts = np.asarray(route.points_m, dtype=float)
    lat, lon = scenario.frame.to_wgs84(pts[:, 0], pts[:, 1])
    return RouteView(
        lon_deg=np.asarray(lon, dtype=float), lat_deg=np.asarray(lat, dtype=float),
        alt_amsl_m=np.asarray(scenario.frame.amsl(pts[:, 2]), dtype=float), height_m=pts[:, 2].copy(),
        speed_mps=np.asarray(route.speed_mps, dtype=float), time_s=np.asarray(route.time_s, dtype=float),
        roles=tuple(route.roles), planner=route.planner,
    )


def building_rings(scenario) -> list[tuple[object, list[list[tuple[float, float]]]]]:
    """(building, [exterior ring (lon, lat), hole rings...] per polygon part) for every building."""
    out = []
    for b in scenario.buildings:
        geoms = getattr(b.footprint, "geoms", [b.footprint])
        for g in geoms:
            rings = [g.exterior] + list(g.interiors)
            ll = []
            for ring in rings:
                xy = np.asarray(ring.coords)
                lat, lon = scenario.frame.to_wgs84(xy[:, 0], xy[:, 1])
                ll.append([(float(a), float(b_)) for a, b_ in zip(np.atleast_1d(lon), np.atleast_1d(lat))])
            out.append((b, ll))
    return out


