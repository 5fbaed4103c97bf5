"""The mission a flight log flew, rebuilt from its geometry only (issue 15, item 5 (b)).

What ``check`` would have seen before the flight: the take-off point, the turn points and leg
altitudes in 3D and the landing point, as MAVLink items (groundplanner.mission types), plus the
log's mean wind and the commanded speed and payload its metadata gives. Nothing here reads the
log's timestamps, speeds, durations, voltage or current: only positions, in the order flown.

Conventions: positions are the FlightLog's local ENU metres around ``log.origin``; the rebuilt
mission's frame (``LocalFrame``) has the same horizontal origin and its ground (z = 0) at the
lift-off altitude, so item altitudes (MAV_FRAME_GLOBAL_RELATIVE_ALT) are metres above the lift-off
point, as an autopilot counts them from where it armed.

Turn points: Douglas-Peucker (shapely's ``simplify``, preserve_topology=False) twice - on the
horizontal track (x, y) with ``horizontal_tol_m``, and on the altitude profile (3D distance flown,
z) with ``vertical_tol_m`` (top of climb, altitude steps, start of descent). The vertices either
keeps are the turn points; a level leg's ends take the leg's median altitude, so GPS noise in z
does not become climbs and descents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..energy.wind import Wind
from ..errors import InputError
from ..frame import LocalFrame
from ..mission import commands as C
from ..mission.items import MAV_FRAME_GLOBAL_RELATIVE_ALT, Mission, MissionItem, deg_to_e7
from .model import FlightLog

#: default Douglas-Peucker tolerances (m): the CMU set's GNSS/INS is +-2 m RMS horizontal,
#: +-5 m RMS vertical, but its altitude within one flight is steadier than that (a level leg
#: wanders by 2-4 m)
HORIZONTAL_TOL_M = 5.0
VERTICAL_TOL_M = 3.0
#: a vertex within this horizontal distance of the one before is straight above it (climb, descent)
VERTICAL_STACK_M = 5.0
#: least height (m) the vehicle must reach for the log to be a flight
MIN_FLIGHT_HEIGHT_M = 2.0


@dataclass(frozen=True)
class RebuiltMission:
    """A mission rebuilt from a log: ``mission`` (items relative to the lift-off point), its
    ``frame``, the turn points ``points_m`` (K, 3) in that frame (lift-off, ..., touchdown), the
    log's mean ``wind``, ``landing_height_m`` (touchdown above lift-off, 0 when it lands where
    it took off), and ``notes`` (sentences on what was assumed)."""

    mission: Mission
    frame: LocalFrame
    points_m: np.ndarray
    wind: Wind
    payload_kg: float
    speed_mps: float
    landing_height_m: float = 0.0
    source: str = "geometry"
    notes: tuple[str, ...] = ()


def mean_wind(log: FlightLog, airborne: slice) -> tuple[Wind, str | None]:
    """Steady wind = mean over the airborne samples of (ground velocity - air velocity), i.e. the
    air mass's velocity (FlightLog conventions), as a Wind (meteorological from-direction).
    Calm with a note when the log has no air-relative velocity."""
    if log.air_enu_mps is None:
        return Wind.calm(), "the log has no air data: calm air assumed"
    w = (log.vel_enu_mps[airborne, :2] - log.air_enu_mps[airborne, :2])
    w = w[np.all(np.isfinite(w), axis=1)]
    if len(w) == 0:
        return Wind.calm(), "the log has no valid air data while airborne: calm air assumed"
    we, wn = (float(v) for v in w.mean(axis=0))
    speed = math.hypot(we, wn)
    # Wind.vector_mps = (-s sin d, -s cos d): the air moves TO (we, wn), so it comes FROM d
    from_deg = math.degrees(math.atan2(-we, -wn)) % 360.0 if speed > 0 else 0.0
    return Wind.steady(speed, from_deg), None


def _dp_indices(coords: np.ndarray, tol: float) -> list[int]:
    """Indices of the vertices Douglas-Peucker keeps from coords (N, 2) (shapely / GEOS)."""
    import shapely

    n = len(coords)
    if n <= 2:
        return list(range(n))
    line = shapely.LineString(coords)
    kept = np.asarray(shapely.simplify(line, tol, preserve_topology=False).coords)
    # DP keeps original vertices in order: match them forward along the input
    out, j = [], 0
    for q in kept:
        while j < n and not (coords[j, 0] == q[0] and coords[j, 1] == q[1]):
            j += 1
        if j == n:  # pragma: no cover - GEOS returns input vertices
            break
        out.append(j)
        j += 1
    if not out or out[0] != 0:
        out.insert(0, 0)
    if out[-1] != n - 1:
        out.append(n - 1)
    return out


def turn_points(pos_m: np.ndarray, *, horizontal_tol_m: float = HORIZONTAL_TOL_M,
                vertical_tol_m: float = VERTICAL_TOL_M) -> np.ndarray:
    """Turn points (K, 3) of an airborne track pos_m (N, 3), first and last sample included
    (see the module docstring)."""
    p = np.asarray(pos_m, dtype=float)
    ok = np.all(np.isfinite(p), axis=1)
    p = p[ok]
    if len(p) < 2:
        raise InputError("too few valid positions while airborne to rebuild the mission")
    # drop repeated positions (a stationary hover logs the same fix): shapely wants distinct vertices
    keep = np.concatenate([[True], np.any(np.diff(p, axis=0) != 0, axis=1)])
    keep[-1] = True
    p = p[keep]
    idx = set(_dp_indices(p[:, :2], horizontal_tol_m))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    idx |= set(_dp_indices(np.column_stack([s, p[:, 2]]), vertical_tol_m))
    order = sorted(idx)
    pts = [p[i].copy() for i in order]
    # level legs: both ends at the leg's median altitude (GPS altitude noise is not a climb)
    for k in range(len(order) - 1):
        seg = p[order[k]:order[k + 1] + 1, 2]
        if seg.max() - seg.min() <= 2 * vertical_tol_m and abs(pts[k + 1][2] - pts[k][2]) <= vertical_tol_m:
            h = float(np.median(seg))
            if k > 0:          # the first and last points are on the ground
                pts[k][2] = h
            if k + 1 < len(order) - 1:
                pts[k + 1][2] = h
    # merge vertices closer than the tolerances (DP of the two views picks neighbours)
    merged = [pts[0]]
    for q in pts[1:-1]:
        last = merged[-1]
        if (math.hypot(*(q[:2] - last[:2])) < horizontal_tol_m / 2
                and abs(q[2] - last[2]) < vertical_tol_m and len(merged) > 1):
            continue
        merged.append(q)
    merged.append(pts[-1])
    return _drop_straight(np.array(merged), vertical_tol_m, horizontal_tol_m)


def _drop_straight(pts: np.ndarray, vertical_tol_m: float, horizontal_tol_m: float) -> np.ndarray:
    """Drop interior vertices that lie on the way between their neighbours: within
    ``horizontal_tol_m`` of the segment joining them in plan and within ``vertical_tol_m`` of its
    altitude there (the two Douglas-Peucker views each keep vertices the other does not need: a
    wobble along a straight leg, a climb that goes on while the leg starts, an overshoot past a
    corner). A vehicle that stops at waypoints would stop at each of them."""
    pts = [q for q in pts]
    for _ in range(len(pts)):
        drop = None
        for k in range(1, len(pts) - 1):
            a, b, c = pts[k - 1], pts[k], pts[k + 1]
            d = c[:2] - a[:2]
            L2 = float(d @ d)
            f = 0.0 if L2 == 0 else min(1.0, max(0.0, float((b[:2] - a[:2]) @ d) / L2))
            off_h = math.hypot(*(a[:2] + f * d - b[:2]))
            off_v = abs(a[2] + f * (c[2] - a[2]) - b[2])
            # a vertex straight above/below its neighbour is a climb or descent end: keep it
            stacked = min(math.hypot(*(b[:2] - a[:2])), math.hypot(*(c[:2] - b[:2]))) < VERTICAL_STACK_M
            if not stacked and off_h < horizontal_tol_m and off_v < vertical_tol_m:
                drop = k
                break
        if drop is None:
            break
        pts.pop(drop)
    return np.array(pts)


def rebuild_mission(log: FlightLog, *, liftoff: int, touchdown: int, speed_mps: float | None = None,
                    payload_kg: float | None = None, ground_z_m: float | None = None, mav_type: int = 2,
                    horizontal_tol_m: float = HORIZONTAL_TOL_M,
                    vertical_tol_m: float = VERTICAL_TOL_M) -> RebuiltMission:
    """The mission ``log`` flew between samples ``liftoff`` and ``touchdown`` (inclusive), from
    its geometry only; altitudes count from ``ground_z_m`` (the log's z of the ground at lift-off;
    default: its z at sample ``liftoff``). ``speed_mps`` / ``payload_kg`` default to the log's metadata
    (``commanded_speed_mps``, ``payload_kg``); InputError (a sentence) when the mission cannot be
    rebuilt: no commanded speed, no flight, a hover with no horizontal leg (its hover time is a
    duration, which the mission view does not read)."""
    name = log.flight_id or log.source
    speed = speed_mps if speed_mps is not None else log.commanded_speed_mps
    payload = payload_kg if payload_kg is not None else (log.payload_kg or 0.0)
    if speed is None or not speed > 0:
        raise InputError(f"flight {name}: no commanded speed (give it with --parameters)")
    if not (0 <= liftoff < touchdown < len(log)):
        raise InputError(f"flight {name}: the log has no lift-off and touchdown to rebuild a mission from")
    seg = log.pos_enu_m[liftoff:touchdown + 1]
    z0 = float(log.pos_enu_m[liftoff, 2]) if ground_z_m is None else float(ground_z_m)
    rel = seg - np.array([0.0, 0.0, z0])
    if not np.nanmax(rel[:, 2]) >= MIN_FLIGHT_HEIGHT_M:
        raise InputError(f"flight {name}: the vehicle never rose {MIN_FLIGHT_HEIGHT_M:g} m above its "
                         "lift-off point, no mission to rebuild")
    pts = turn_points(rel, horizontal_tol_m=horizontal_tol_m, vertical_tol_m=vertical_tol_m)
    pts[0, 2] = 0.0
    notes: list[str] = []
    horiz = [math.hypot(*(pts[k + 1, :2] - pts[k, :2])) for k in range(len(pts) - 1)]
    if not any(h >= horizontal_tol_m for h in horiz):
        raise InputError(f"flight {name}: no horizontal leg (a hover); its mission is a hold time, "
                         "which the mission view does not take from the log")
    land_xy = pts[-1, :2]
    landing_h = float(pts[-1, 2])
    if math.hypot(*(land_xy - pts[0, :2])) < VERTICAL_STACK_M:
        landing_h = 0.0   # same spot: the same ground (a different GPS altitude there is drift)
    lat0, lon0, amsl0 = log.origin
    frame = LocalFrame(float(lat0), float(lon0), ground_elevation_m=float(amsl0) + z0)
    wind, wnote = mean_wind(log, slice(liftoff, touchdown + 1))
    if wnote:
        notes.append(wnote)

    def pos(x: float, y: float) -> tuple[int, int]:
        lat, lon = frame.to_wgs84(float(x), float(y))
        return deg_to_e7(float(lat)), deg_to_e7(float(lon))

    items: list[MissionItem] = []
    nan = float("nan")
    hx, hy = pos(*pts[0, :2])
    inner = list(pts[1:-1])
    # top of the climb straight above the lift-off point: the take-off's target altitude
    if inner and math.hypot(*(inner[0][:2] - pts[0, :2])) < VERTICAL_STACK_M:
        top = inner.pop(0)
        items.append(MissionItem(C.NAV_TAKEOFF, MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, nan, hx, hy,
                                 float(top[2])))
    else:
        first_z = float(inner[0][2]) if inner else MIN_FLIGHT_HEIGHT_M
        items.append(MissionItem(C.NAV_TAKEOFF, MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, nan, hx, hy,
                                 max(first_z, MIN_FLIGHT_HEIGHT_M)))
        notes.append("the climb does not start straight up: take-off to the first leg's altitude assumed")
    items.append(MissionItem(C.DO_CHANGE_SPEED, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                             float(C.SPEED_TYPE_GROUNDSPEED), float(speed), -1.0, 0.0))
    for q in inner:
        x, y = pos(*q[:2])
        items.append(MissionItem(C.NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, nan, x, y,
                                 float(q[2])))
    lx, ly = pos(*land_xy)
    items.append(MissionItem(C.NAV_LAND, MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, nan, lx, ly, 0.0))
    mission = Mission(home_lat_deg=hx / 1e7, home_lon_deg=hy / 1e7, home_alt_m=frame.ground_elevation_m,
                      items=tuple(items), cruise_speed_mps=float(speed), mav_type=mav_type,
                      meta={"rebuilt_from": str(log.source)}).renumbered()
    return RebuiltMission(mission=mission, frame=frame, points_m=pts, wind=wind, payload_kg=float(payload),
                          speed_mps=float(speed), landing_height_m=landing_h, notes=tuple(notes))
