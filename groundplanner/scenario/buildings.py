"""Buildings from GeoJSON: footprints with heights, or external circles.

Accepted (RFC 7946 FeatureCollection):
- Polygon / MultiPolygon features with ``height`` (metres above ground; a number or a string such
  as "12" or "12 m", as OpenStreetMap exports carry it) or ``building:levels`` (x storey height);
- Point features with ``radius_m``: the external circles of Li & Liu 2022 (section 3.1).
Coordinates are WGS84 lon/lat, or local metres (x east, y north) when the order declares
``buildings_crs = "local"``. The id is the feature's ``id``, else properties ``id``/``@id``/``name``,
else ``#<index>``. Missing heights get ``default_height_m`` with one warning counting them.
Invalid polygons (self-intersection, ...) are rejected unless ``repair=True``, which applies
shapely.make_valid and warns.
"""

from __future__ import annotations

import json
import logging
import math
import re
from pathlib import Path

import numpy as np
from shapely import make_valid
from shapely.geometry import MultiPolygon, Point, Polygon, shape
from shapely.validation import explain_validity

from ..errors import InputError
from ..textfile import read_text
from ..frame import LocalFrame
from .model import Building

log = logging.getLogger(__name__)

MAX_HEIGHT_M = 1000.0  # taller than any building on Earth: an absurd height is an input error
CIRCLE_SEGMENTS = 64   # quarter-circle segments of the polygon standing in for a circle


def read_json(path: Path) -> object:
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"JSON syntax error: {err.msg}", where=f"{path}:{err.lineno}:{err.colno}") from None


def _parse_height(props: dict, storey_height_m: float, where: str) -> float | None:
    h = props.get("height")
    if h is not None:
        if isinstance(h, str):
            m = re.fullmatch(r"\s*([-+]?\d+(?:\.\d+)?)\s*(m|metres|meters)?\s*", h)
            if not m:
                raise InputError(f"height {h!r} is not a number of metres", where=where)
            h = float(m.group(1))
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h):
            raise InputError(f"height {h!r} is not a number of metres", where=where)
        return float(h)
    lv = props.get("building:levels")
    if lv is not None:
        try:
            lv = float(lv)
        except (TypeError, ValueError):
            raise InputError(f"building:levels {lv!r} is not a number", where=where) from None
        if not math.isfinite(lv) or lv <= 0:
            raise InputError(f"building:levels {lv!r} must be > 0", where=where)
        return lv * storey_height_m
    return None


def load_buildings(path: str | Path, frame: LocalFrame, *, crs: str = "wgs84",
                   storey_height_m: float = 3.0, default_height_m: float = 10.0,
                   repair: bool = False) -> tuple[Building, ...]:
    """Read a buildings GeoJSON into local-frame Buildings (see module docstring)."""
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise InputError('expected a GeoJSON FeatureCollection ("type": "FeatureCollection")', where=str(path))
    feats = data.get("features")
    if not isinstance(feats, list):
        raise InputError('"features" must be an array', where=str(path))
    out: list[Building] = []
    missing = 0
    seen_ids: set[str] = set()
    for i, f in enumerate(feats):
        fid = None
        if isinstance(f, dict):
            props = f.get("properties") or {}
            if not isinstance(props, dict):
                props = {}
            fid = f.get("id") or props.get("id") or props.get("@id") or props.get("name")
        bid = str(fid) if fid is not None else f"#{i}"
        where = f"{path}: feature {i} (id {bid})"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise InputError('not a GeoJSON Feature ("type": "Feature")', where=where)
        if bid in seen_ids:
            raise InputError(f"duplicate building id {bid!r}", where=where)
        seen_ids.add(bid)
        geom = f.get("geometry")
        if not isinstance(geom, dict) or "type" not in geom:
            raise InputError("missing geometry", where=where)
        height = _parse_height(props, storey_height_m, where)
        if height is None:
            missing += 1
            height = default_height_m
        if height < 0:
            raise InputError(f"negative height {height:g} m", where=where)
        if height > MAX_HEIGHT_M:
            raise InputError(f"absurd height {height:g} m (> {MAX_HEIGHT_M:g} m)", where=where)
        gtype = geom["type"]
        if gtype == "Point":
            r = props.get("radius_m")
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
                raise InputError(f"a Point building needs a positive number radius_m, got {r!r}", where=where)
            x, y = _xy(geom.get("coordinates"), frame, crs, where)
            circle = (x, y, float(r))
            fp = Point(x, y).buffer(float(r), quad_segs=CIRCLE_SEGMENTS)
            out.append(Building(id=bid, footprint=fp, height_m=height, index=i, circle=circle))
        elif gtype in ("Polygon", "MultiPolygon"):
            fp = _polygon(geom, frame, crs, where, repair)
            out.append(Building(id=bid, footprint=fp, height_m=height, index=i))
        else:
            raise InputError(f"unsupported geometry {gtype!r} (Polygon, MultiPolygon or Point with radius_m)", where=where)
    if not out:
        raise InputError("no buildings in the file (empty FeatureCollection)", where=str(path))
    if missing:
        log.warning("%s: %d of %d buildings have no height or building:levels; using %g m",
                    path, missing, len(out), default_height_m)
    return tuple(out)


def _xy(coords, frame: LocalFrame, crs: str, where: str) -> tuple[float, float]:
    if (not isinstance(coords, (list, tuple)) or len(coords) < 2
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) for c in coords[:2])):
        raise InputError(f"bad coordinates {coords!r}", where=where)
    a, b = float(coords[0]), float(coords[1])
    if crs == "local":
        return a, b
    if not (-180 <= a <= 180 and -90 <= b <= 90):
        raise InputError(f"lon/lat ({a}, {b}) out of range", where=where)
    x, y = frame.to_local(b, a)
    return float(x), float(y)


def _ring(ring, frame, crs, where) -> list[tuple[float, float]]:
    if not isinstance(ring, list) or len(ring) < 4:
        raise InputError("a polygon ring needs at least 4 positions (closed)", where=where)
    arr = np.array([_check_pos(p, where) for p in ring], dtype=float)
    if crs == "local":
        return [tuple(p) for p in arr]
    lon, lat = arr[:, 0], arr[:, 1]
    bad = (np.abs(lon) > 180) | (np.abs(lat) > 90)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"lon/lat ({lon[k]}, {lat[k]}) out of range", where=where)
    x, y = frame.to_local(lat, lon)
    return list(zip(np.asarray(x).tolist(), np.asarray(y).tolist()))


def _check_pos(p, where):
    if (not isinstance(p, (list, tuple)) or len(p) < 2
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) for c in p[:2])):
        raise InputError(f"bad position {p!r}", where=where)
    return (p[0], p[1])


def _polygon(geom: dict, frame, crs, where, repair):
    coords = geom.get("coordinates")
    polys = [coords] if geom["type"] == "Polygon" else coords
    if not isinstance(polys, list) or not polys:
        raise InputError("empty polygon coordinates", where=where)
    parts = []
    for poly in polys:
        if not isinstance(poly, list) or not poly:
            raise InputError("empty polygon coordinates", where=where)
        rings = [_ring(r, frame, crs, where) for r in poly]
        parts.append(Polygon(rings[0], rings[1:]))
    fp = parts[0] if len(parts) == 1 else MultiPolygon(parts)
    if not fp.is_valid:
        reason = explain_validity(fp)
        if not repair:
            raise InputError(f"invalid polygon ({reason}); fix it or set repair_invalid = true in the order", where=where)
        fixed = make_valid(fp)
        polys_only = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, (Polygon, MultiPolygon))]
        if not polys_only:
            raise InputError(f"invalid polygon ({reason}) cannot be repaired to an area", where=where)
        fp = polys_only[0] if len(polys_only) == 1 else MultiPolygon(
            [p for g in polys_only for p in getattr(g, "geoms", [g])])
        log.warning("%s: invalid polygon (%s) repaired with shapely.make_valid", where, reason)
    if fp.area <= 0:
        raise InputError("polygon has zero area", where=where)
    return fp
