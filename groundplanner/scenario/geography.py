"""Inputs checked against each other: buildings, pads, no-fly zones and the flight area.

Each file can be valid on its own and the scenario still wrong: a buildings file with [lat, lon]
positions lands thousands of kilometres away and a straight line through the city becomes GO;
a pad typed with a wrong digit sits 6 km from the city. These checks run in the scenario loader,
before any command writes anything, in every command that loads a scenario.

Rules (NEAR_M = 1 km; distances between shapes in the local frame, metres):
- no building within NEAR_M of the flight area: InputError giving the offset between the buildings
  and the area, and, when swapping the two coordinates of every position would put at least
  SWAP_INSIDE_FRACTION of the buildings inside the flight area, saying so;
- more than half of the buildings entirely outside the flight area: a warning with the count;
- a pad more than NEAR_M from every building: InputError naming the pad, unless the order states
  a flight area (which contains the pad: a delivery to open country is then declared, not a typo);
- a no-fly zone of the order's own [[no_fly]] tables more than NEAR_M from the flight area:
  InputError naming the zone; of a no_fly_file (which may be a national list): a warning when
  none is within NEAR_M, an InputError when swapping the coordinates would bring them in.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import shapely

from ..errors import InputError
from .model import Scenario

log = logging.getLogger(__name__)

NEAR_M = 1000.0
SWAP_INSIDE_FRACTION = 0.9


def _swapped(sc: Scenario, geoms: np.ndarray, crs: str) -> np.ndarray | None:
    """The geometries as they would be with the two coordinates of every input position swapped
    (lon <-> lat for WGS84 files, x <-> y for local ones); None when the swap is not a valid
    position (a longitude beyond +-90 cannot be a latitude)."""
    if crs == "local":
        return shapely.transform(geoms, lambda xy: xy[:, ::-1])
    coords = shapely.get_coordinates(geoms)
    lat, lon = sc.frame.to_wgs84(coords[:, 0], coords[:, 1])
    lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
    if np.any(np.abs(lon) > 90):
        return None

    def swap(xy: np.ndarray) -> np.ndarray:
        la, lo = sc.frame.to_wgs84(xy[:, 0], xy[:, 1])
        x, y = sc.frame.to_local(np.atleast_1d(lo), np.atleast_1d(la))  # new lat = old lon
        return np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])

    return shapely.transform(geoms, swap)


def _swap_note(sc: Scenario, geoms: np.ndarray, crs: str, what: str) -> str:
    sw = _swapped(sc, geoms, crs)
    if sw is None:
        return ""
    inside = int(np.count_nonzero(shapely.intersects(sw, sc.flight_area)))
    if inside < SWAP_INSIDE_FRACTION * len(geoms):
        return ""
    axes = "x and y" if crs == "local" else "longitude and latitude"
    order = "[y, x]" if crs == "local" else "[latitude, longitude]"
    want = "[x, y]" if crs == "local" else "[longitude, latitude]"
    return (f"; with {axes} swapped, {inside} of {len(geoms)} {what} lie inside it: the file looks like "
            f"it has {order} positions where GeoJSON wants {want}")


def _offset(sc: Scenario, geoms: np.ndarray, what: str) -> str:
    gx0, gy0, gx1, gy1 = shapely.total_bounds(geoms)
    c = sc.flight_area.centroid
    dx, dy = (gx0 + gx1) / 2 - c.x, (gy0 + gy1) / 2 - c.y
    return (f"the centre of the {what} is {math.hypot(dx, dy) / 1000:.1f} km from the flight area's centre "
            f"({dx / 1000:+.1f} km east, {dy / 1000:+.1f} km north)")


def check_geography(sc: Scenario, *, buildings_where: str, order_where: str, no_fly_where: str,
                    inline_no_fly: int, buildings_crs: str = "wgs84") -> None:
    """Buildings and no-fly zones against the flight area (module docstring); raises InputError.

    ``inline_no_fly`` = how many of ``sc.no_fly`` (the first ones) come from the order's own
    [[no_fly]] tables; the rest come from its no_fly_file (WGS84).
    """
    area = sc.flight_area
    fps = np.array([b.footprint for b in sc.buildings], dtype=object)
    d = shapely.distance(fps, area)
    if not np.any(d <= NEAR_M):
        k = int(np.argmin(d))
        b = sc.buildings[k]
        raise InputError(
            f"no building lies within {NEAR_M / 1000:g} km of the flight area: the nearest, {b.id} "
            f"(feature {b.index}), is {d[k] / 1000:.1f} km away and {_offset(sc, fps, 'buildings')}"
            + _swap_note(sc, fps, buildings_crs, "buildings"), where=buildings_where)
    outside = int(np.count_nonzero(~shapely.intersects(fps, area)))
    if outside > len(fps) / 2:
        log.warning("%s: %d of %d buildings lie entirely outside the flight area; check that the buildings "
                    "file and the order describe the same place", buildings_where, outside, len(fps))

    zones = sc.no_fly
    for z in zones[:inline_no_fly]:
        dz = z.polygon.distance(area)
        if dz > NEAR_M:
            raise InputError(f"no-fly zone {z.id} is {dz / 1000:.1f} km from the flight area (more than "
                             f"{NEAR_M / 1000:g} km): it cannot be meant for this order; check its coordinates",
                             where=order_where)
    filed = zones[inline_no_fly:]
    if filed:
        polys = np.array([z.polygon for z in filed], dtype=object)
        dz = shapely.distance(polys, area)
        if not np.any(dz <= NEAR_M):
            note = _swap_note(sc, polys, "wgs84", "no-fly zones")
            if note:
                raise InputError(f"none of the {len(filed)} no-fly zones lies within {NEAR_M / 1000:g} km of the "
                                 f"flight area ({_offset(sc, polys, 'zones')}){note}", where=no_fly_where)
            log.warning("%s: none of the %d no-fly zones lies within %g km of the flight area (nearest %.1f km)",
                        no_fly_where, len(filed), NEAR_M / 1000, float(dz.min()) / 1000)


def check_pads_near_buildings(sc: Scenario, *, where: str) -> None:
    """A pad more than NEAR_M from every building is an error unless the flight area was stated."""
    if sc.flight_area_stated or not sc.buildings:
        return
    fps = np.array([b.footprint for b in sc.buildings], dtype=object)
    o = sc.order
    for label, pad in (("pickup", o.pickup), ("dropoff", o.dropoff)):
        d = shapely.distance(fps, pad.point())
        k = int(np.argmin(d))
        if d[k] > NEAR_M:
            b = sc.buildings[k]
            raise InputError(
                f"{label} ({pad.x_m:.1f}, {pad.y_m:.1f}) m is {d[k] / 1000:.1f} km from the nearest building "
                f"({b.id}, feature {b.index}); a pad more than {NEAR_M / 1000:g} km from every building needs "
                "a [flight_area] in the order that contains it - or check the pad's coordinates", where=where)
