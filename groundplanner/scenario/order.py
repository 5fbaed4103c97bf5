"""The delivery order (TOML) -> Scenario. Every field is documented in docs/inputs.md."""

from __future__ import annotations

import datetime as dt
import logging
from dataclasses import replace
from pathlib import Path

from shapely.geometry import Polygon, box
from shapely.validation import explain_validity

from ..energy.wind import Wind
from ..errors import InputError
from ..frame import LocalFrame, check_latlon
from .buildings import load_buildings, read_json
from .fields import Table, load_toml
from .model import Delivery, NoFlyZone, Order, Pad, Scenario

log = logging.getLogger(__name__)

DEFAULT_AREA_MARGIN_M = 300.0
DELIVERY_ACTIONS = ("land", "winch", "drop")
PLANNERS = ("zones", "corridor")


def load_order(path: str | Path, buildings: str | Path | None = None, *,
               name: str | None = None, description: str = "") -> Scenario:
    """Read an order TOML and its buildings file into a validated Scenario.

    ``buildings`` overrides the order's ``buildings`` field (path relative to the CWD).
    """
    path = Path(path)
    data, text = load_toml(path)
    t = Table(data, file=path, text=text)
    base = path.parent

    oid = t.string("id", path.stem)
    desc = t.string("description", description)
    planner = t.string("planner", "zones", choices=PLANNERS)
    bfile = t.string("buildings", None)
    crs = t.string("buildings_crs", "wgs84", choices=("wgs84", "local"))
    storey = t.number("storey_height_m", 3.0, min=0, strict_min=True, max=20, unit="m")
    default_h = t.number("default_height_m", 10.0, min=0, max=1000, unit="m")
    repair = t.boolean("repair_invalid", False)
    payload = t.number("payload_kg", 0.0, min=0, max=1000, unit="kg")
    mission_time = t.number("mission_time_s", None, min=0, strict_min=True, max=86400, unit="s")
    deadline = t.raw("deadline")
    departure = t.raw("departure")
    if deadline is not None:
        if mission_time is not None:
            raise t.error("deadline", "give mission_time_s or deadline, not both")
        if not isinstance(deadline, dt.datetime) or not isinstance(departure, dt.datetime):
            raise t.error("deadline", "deadline needs a TOML datetime and a departure datetime")
        mission_time = (deadline - departure).total_seconds()
        if mission_time <= 0:
            raise t.error("deadline", "deadline must be after departure")
    elif departure is not None:
        raise t.error("departure", "departure is only used with deadline")
    ceiling = t.number("ceiling_m", 120.0, min=0, strict_min=True, max=10000, unit="m")
    rtl = t.boolean("return_to_launch", False)

    ot = t.table("origin", required=True)
    lat0 = ot.number("lat", unit="deg")
    lon0 = ot.number("lon", unit="deg")
    try:
        check_latlon(lat0, lon0)
    except InputError as err:
        raise ot.error("lat", err.message) from None
    elev = ot.number("ground_elevation_m", 0.0, min=-500, max=9000, unit="m")
    ot.finish()
    frame = LocalFrame(lat0, lon0, elev)

    pickup = _pad(t.table("pickup", required=True), frame)
    dropoff = _pad(t.table("dropoff", required=True), frame)

    ct = t.table("clearance")
    ch, cv = 5.0, 5.0
    if ct is not None:
        ch = ct.number("horizontal_m", ch, min=0, max=500, unit="m")
        cv = ct.number("vertical_m", cv, min=0, max=500, unit="m")
        ct.finish()

    wind = _wind(t.table("wind"))

    dtab = t.table("delivery")
    delivery = Delivery()
    if dtab is not None:
        delivery = Delivery(
            action=dtab.string("action", "land", choices=DELIVERY_ACTIONS),
            hover_s=dtab.number("hover_s", 10.0, min=0, max=3600, unit="s"),
            winch_height_m=dtab.number("winch_height_m", 10.0, min=0, max=100, unit="m"),
        )
        dtab.finish()

    vehicle = _vehicle(t, base)

    area = None
    at = t.table("flight_area")
    if at is not None:
        area = _area(at, frame)
    no_fly = tuple(_nfz(nt, frame, i) for i, nt in enumerate(t.tables("no_fly")))
    nfz_file = t.string("no_fly_file", None)
    t.finish()
    if nfz_file is not None:
        no_fly += _nfz_file(base / nfz_file, frame)

    if buildings is not None:
        bpath = Path(buildings)
    elif bfile is not None:
        bpath = base / bfile
    else:
        raise t.error("buildings", "missing required field (the buildings GeoJSON, relative to the order)")
    blds = load_buildings(bpath, frame, crs=crs, storey_height_m=storey, default_height_m=default_h,
                          repair=repair)

    if area is None:
        xs = (pickup.x_m, dropoff.x_m)
        ys = (pickup.y_m, dropoff.y_m)
        m = DEFAULT_AREA_MARGIN_M
        area = box(min(xs) - m, min(ys) - m, max(xs) + m, max(ys) + m)

    order = Order(
        id=oid, pickup=pickup, dropoff=dropoff, vehicle=vehicle, payload_kg=payload,
        mission_time_s=mission_time, clearance_h_m=ch, clearance_v_m=cv, wind=wind,
        delivery=delivery, ceiling_m=ceiling, return_to_launch=rtl, planner=planner,
    )
    sc = Scenario(name=name or oid, frame=frame, buildings=blds, order=order, flight_area=area,
                  no_fly=no_fly, description=desc, source=str(path))
    validate_scenario(sc, where=str(path))
    return sc


def validate_scenario(sc: Scenario, *, where: str) -> None:
    """Checks that need the whole scenario: pads clear of buildings, inside the area, under the ceiling."""
    o = sc.order
    for label, pad in (("pickup", o.pickup), ("dropoff", o.dropoff)):
        p = pad.point()
        if not sc.flight_area.buffer(1e-6).contains(p):
            raise InputError(f"{label} ({pad.x_m:.1f}, {pad.y_m:.1f}) m is outside the flight area", where=where)
        if pad.height_m > o.ceiling_m:
            raise InputError(f"{label} height {pad.height_m:g} m is above the ceiling {o.ceiling_m:g} m", where=where)
        for b in sc.buildings:
            if pad.height_m >= b.height_m:
                continue  # on or above the roof: a rooftop pad
            d = b.footprint.distance(p)
            if d < o.clearance_h_m or b.footprint.contains(p):
                inside = "inside" if b.footprint.contains(p) else f"{d:.1f} m from"
                raise InputError(
                    f"{label} ({pad.x_m:.1f}, {pad.y_m:.1f}) m is {inside} building {b.id} "
                    f"(feature {b.index}, height {b.height_m:g} m; horizontal clearance {o.clearance_h_m:g} m)",
                    where=where,
                )
    for z in sc.no_fly:
        for label, pad in (("pickup", o.pickup), ("dropoff", o.dropoff)):
            if z.polygon.contains(pad.point()) and z.floor_m <= pad.height_m:
                raise InputError(f"{label} is inside no-fly zone {z.id}", where=where)


def _pad(t: Table, frame: LocalFrame) -> Pad:
    h = t.number("height_m", 0.0, min=0, max=10000, unit="m")
    if t.has("lat") or t.has("lon"):
        lat, lon = t.number("lat", unit="deg"), t.number("lon", unit="deg")
        try:
            check_latlon(lat, lon)
        except InputError as err:
            raise t.error("lat", err.message) from None
        x, y = frame.to_local(lat, lon)
    else:
        x, y = t.number("x_m", unit="m"), t.number("y_m", unit="m")
    t.finish()
    return Pad(float(x), float(y), h)


def _wind(t: Table | None) -> Wind:
    if t is None:
        return Wind.calm()
    if t.has("layers"):
        layers = t.raw("layers")
        if not isinstance(layers, list) or not layers:
            raise t.error("layers", "expected an array of [height_m, speed_mps, from_deg]")
        out = []
        for i, L in enumerate(layers):
            if (not isinstance(L, list) or len(L) != 3
                    or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in L)):
                raise t.error("layers", f"layer {i} must be [height_m, speed_mps, from_deg], got {L!r}")
            if L[1] < 0 or L[1] > 60:
                raise t.error("layers", f"layer {i} speed {L[1]} m/s outside [0, 60]")
            out.append((float(L[0]), float(L[1]), float(L[2]) % 360.0))
        t.finish()
        try:
            return Wind(tuple(out))
        except InputError as err:
            raise t.error("layers", err.message) from None
    speed = t.number("speed_mps", min=0, max=60, unit="m/s")
    frm = t.number("from_deg", 0.0, min=-360, max=360, unit="deg")
    t.finish()
    return Wind.steady(speed, frm % 360.0)


def _vehicle(t: Table, base: Path):
    from ..vehicles import load_vehicle  # late: vehicles imports this package

    raw = t.raw("vehicle", "li2022-evtol")
    overrides = {}
    if isinstance(raw, dict):
        vt = Table(raw, file=t.file, path="vehicle", text=t.text)
        name = vt.string("preset")
        overrides = {k: v for k, v in raw.items() if k != "preset"}
    elif isinstance(raw, str):
        name = raw
    else:
        raise t.error("vehicle", "expected a preset name, a vehicle .toml path or a [vehicle] table with preset = ...")
    bat = t.table("battery")
    if bat is not None:
        bo = {}
        for k in ("capacity_wh", "usable_fraction", "reserve_fraction"):
            if bat.has(k):
                bo[k] = bat.number(k, min=0, unit="Wh" if k == "capacity_wh" else "")
        bat.finish()
        overrides = {**overrides, "battery": {**overrides.get("battery", {}), **bo}}
    return load_vehicle(name, overrides or None, base_dir=base, where=t._where("vehicle"))


def _ring_from(t: Table, frame: LocalFrame, key_local: str, key_ll: str) -> Polygon:
    if t.has(key_ll):
        pts = t.points(key_ll, min_len=3)
        for lon, lat in pts:
            try:
                check_latlon(lat, lon)
            except InputError as err:
                raise t.error(key_ll, err.message) from None
        xy = [tuple(map(float, frame.to_local(lat, lon))) for lon, lat in pts]
        key = key_ll
    else:
        xy = t.points(key_local, min_len=3)
        key = key_local
    poly = Polygon(xy)
    if not poly.is_valid or poly.area <= 0:
        raise t.error(key, f"invalid polygon ({explain_validity(poly)})")
    return poly


def _area(t: Table, frame: LocalFrame) -> Polygon:
    if t.has("rectangle"):
        (x0, y0), (x1, y1) = _two(t, "rectangle")
        if x1 <= x0 or y1 <= y0:
            raise t.error("rectangle", "expected [[xmin, ymin], [xmax, ymax]] with xmax > xmin and ymax > ymin")
        t.finish()
        return box(x0, y0, x1, y1)
    if t.has("polygon") or t.has("polygon_lonlat"):
        poly = _ring_from(t, frame, "polygon", "polygon_lonlat")
        t.finish()
        return poly
    raise t.error(None, "flight_area needs rectangle, polygon (local m) or polygon_lonlat")


def _two(t: Table, key: str):
    pts = t.points(key, min_len=2)
    if len(pts) != 2:
        raise t.error(key, "expected exactly two corners [[xmin, ymin], [xmax, ymax]]")
    return pts


def _nfz(t: Table, frame: LocalFrame, i: int) -> NoFlyZone:
    zid = t.string("id", f"nfz{i}")
    poly = _ring_from(t, frame, "polygon", "polygon_lonlat")
    floor = t.number("floor_m", 0.0, min=0, unit="m")
    ceil = t.number("ceiling_m", float("inf"), min=0, unit="m")
    if ceil <= floor:
        raise t.error("ceiling_m", f"no-fly ceiling {ceil:g} m must be above its floor {floor:g} m")
    t.finish()
    return NoFlyZone(zid, poly, floor, ceil)


def _nfz_file(path: Path, frame: LocalFrame) -> tuple[NoFlyZone, ...]:
    """GeoJSON polygons (WGS84) with properties floor_m / ceiling_m (metres above ground)."""
    from shapely.ops import transform

    data = read_json(path)
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise InputError("expected a GeoJSON FeatureCollection", where=str(path))
    out = []
    for i, f in enumerate(data.get("features") or []):
        where = f"{path}: feature {i}"
        try:
            from shapely.geometry import shape
            g = shape(f["geometry"])
        except Exception as err:  # shapely raises several kinds for bad geometry
            raise InputError(f"bad geometry ({err})", where=where) from None
        if g.geom_type != "Polygon" or not g.is_valid:
            raise InputError("no-fly zone must be a valid Polygon", where=where)
        props = f.get("properties") or {}
        g = transform(lambda lon, lat, z=None: frame.to_local(lat, lon), g)
        floor = float(props.get("floor_m", 0.0))
        ceil = float(props.get("ceiling_m", float("inf")))
        if ceil <= floor:
            raise InputError("ceiling_m must be above floor_m", where=where)
        out.append(NoFlyZone(str(f.get("id") or props.get("id") or f"nfz-file-{i}"), g, floor, ceil))
    return tuple(out)
