"""The batch's order table -> one job per order, every bad row kept as a job with its reason.

ORDERS are order TOML files, folders of them, or CSV / JSON tables with one row per order (columns
in docs/batch.md). A table row only carries what differs between deliveries of one day: id,
pickup and drop-off (local x_m/y_m or WGS84 lat/lon, height_m above ground), payload_kg,
mission_time_s, vehicle (preset or vehicle TOML) and battery_wh; everything else (origin, flight
area, clearances, wind, delivery, ceiling, buildings) comes from the base order. An empty cell or
a missing column means "the base order's value".

Bad input in one row does not stop the batch: the row becomes a job whose ``error`` says what and
where (``orders.csv:14: payload_kg: ...``); only a table that cannot be read at all (no file, no
header, unknown column) raises InputError for the whole batch. Pads inside a building or outside
the flight area are found on the worker (worker.run_order, same check and message as ``plan``).

The jobs reference the scene they fly in (frame, buildings, no-fly zones) by index into a list of
:class:`Scene`; every row of a table shares the base order's scene, TOML orders share it when
their frame, buildings and no-fly zones are equal to one already seen. The scenes are what the
engines send to each worker once; a job itself is a few hundred bytes.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

from shapely.geometry import box
from shapely.geometry.base import BaseGeometry

from ..errors import GroundPlannerError, InputError
from ..frame import LocalFrame, check_latlon
from ..scenario.model import Building, NoFlyZone, Order, Pad, Scenario, Vehicle

#: Columns of a CSV / JSON order table, in the order the summary and docs/batch.md list them.
COLUMNS = (
    "id",
    "pickup_x_m", "pickup_y_m", "pickup_lat", "pickup_lon", "pickup_height_m",
    "dropoff_x_m", "dropoff_y_m", "dropoff_lat", "dropoff_lon", "dropoff_height_m",
    "payload_kg", "mission_time_s", "vehicle", "battery_wh",
)
TABLE_SUFFIXES = (".csv", ".json")
ORDER_SUFFIX = ".toml"
RESERVED_IDS = ("summary.csv", "summary.json")
_ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
#: Same ranges as the order TOML (scenario/order.py) so a row and a TOML order accept the same values.
_RANGES = {
    "pickup_height_m": (0.0, 10000.0, False), "dropoff_height_m": (0.0, 10000.0, False),
    "payload_kg": (0.0, 1000.0, False), "mission_time_s": (0.0, 86400.0, True),
    "battery_wh": (0.0, 1e6, True),
}
_DEFAULT_AREA_MARGIN_M = 300.0  # scenario/order.py DEFAULT_AREA_MARGIN_M


@dataclass(frozen=True)
class Scene:
    """What all orders over one city share: local frame, buildings and no-fly zones.

    ``fingerprint`` (sha256 of the geometry, heights and frame) goes into each order's resume
    fingerprint, so pointing a re-run at other buildings re-plans every order.
    """

    frame: LocalFrame
    buildings: tuple[Building, ...]
    no_fly: tuple[NoFlyZone, ...] = ()
    fingerprint: str = ""

    @classmethod
    def of(cls, sc: Scenario) -> "Scene":
        h = hashlib.sha256()
        h.update(repr((sc.frame.lat0_deg, sc.frame.lon0_deg, sc.frame.ground_elevation_m)).encode())
        for b in sc.buildings:
            h.update(repr((b.id, b.height_m, b.circle)).encode())
            h.update(b.footprint.wkb)
        for z in sc.no_fly:
            h.update(repr((z.id, z.floor_m, z.ceiling_m)).encode())
            h.update(z.polygon.wkb)
        return cls(sc.frame, tuple(sc.buildings), tuple(sc.no_fly), h.hexdigest()[:16])


@dataclass(frozen=True)
class OrderJob:
    """One order of the batch. ``order`` is None exactly when ``error`` says why it is bad input.

    ``where`` names the file and line / row the order came from; ``scene`` indexes the batch's
    list of :class:`Scene`.
    """

    id: str
    where: str
    order: Order | None = None
    flight_area: BaseGeometry | None = None
    scene: int = 0
    name: str = ""
    description: str = ""
    source: str = ""
    error: str | None = None
    flight_area_stated: bool = True   # False: the default box round the pads (scenario.geography)
    inputs: tuple = ()                # a TOML order's files and their sha256 (Scenario.inputs)

    def scenario(self, scenes: Sequence[Scene]) -> Scenario:
        """The full Scenario of this order over its shared scene (no copy of the buildings)."""
        if self.order is None:
            raise InputError(self.error or "bad order", where=self.where)
        s = scenes[self.scene]
        return Scenario(name=self.name or self.id, frame=s.frame, buildings=s.buildings, order=self.order,
                        flight_area=self.flight_area, no_fly=s.no_fly, description=self.description,
                        source=self.source, inputs=self.inputs, flight_area_stated=self.flight_area_stated)


@dataclass(frozen=True)
class OrderSet:
    """All jobs of a batch (input order) and the scenes they reference."""

    jobs: tuple[OrderJob, ...]
    scenes: tuple[Scene, ...]


# -------------------------------------------------------------------------------------------
def expand_order_paths(paths: Iterable[str | Path]) -> list[Path]:
    """ORDERS arguments -> files: a folder contributes its *.toml orders (sorted by name)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() == ORDER_SUFFIX and q.is_file())
            if not found:
                raise InputError("folder holds no order .toml files", where=str(p))
            out.extend(found)
        elif p.is_file():
            if p.suffix.lower() not in TABLE_SUFFIXES + (ORDER_SUFFIX,):
                raise InputError("expected an order .toml, a .csv / .json table or a folder of .toml orders",
                                 where=str(p))
            out.append(p)
        else:
            raise InputError("no such file or folder", where=str(p))
    if not out:
        raise InputError("no orders given", where="ORDERS")
    return out


def needs_base(paths: Iterable[str | Path]) -> bool:
    """True when ORDERS hold a CSV / JSON table (whose rows need a base order)."""
    return any(p.suffix.lower() in TABLE_SUFFIXES for p in expand_order_paths(paths))


def read_orders(paths: Iterable[str | Path], base: Scenario | None, *,
                buildings: str | Path | None = None) -> OrderSet:
    """Read every ORDERS argument into jobs (input order) over shared scenes.

    ``base`` supplies the fields a table row does not carry and the scene of table rows (scene 0);
    it may be None when ORDERS are only TOML orders. ``buildings`` overrides the buildings file of
    TOML orders (as ``--buildings`` does for plan). Duplicate ids: the second and later are bad input.
    """
    files = expand_order_paths(paths)
    if base is None and any(f.suffix.lower() in TABLE_SUFFIXES for f in files):
        raise InputError("an order table needs a base order (--base-order FILE or --mission NAME)", where="ORDERS")
    scenes: list[Scene] = [] if base is None else [Scene.of(base)]
    base_defaults_area = base is not None and _base_has_default_area(base)
    vehicles: dict[tuple[str, str], Vehicle] = {}
    jobs: list[OrderJob] = []
    for f in files:
        suffix = f.suffix.lower()
        if suffix == ".csv":
            rows = _csv_rows(f)
        elif suffix == ".json":
            rows = _json_rows(f)
        else:
            jobs.append(_toml_job(f, buildings, scenes))
            continue
        rows = list(rows)
        if not rows:
            raise InputError("the table has no orders" if suffix == ".json" else
                             "the table has a header but no orders", where=str(f))
        for where, row in rows:
            jobs.append(_row_job(row, where, base, base_defaults_area, f.parent, vehicles))
    return OrderSet(tuple(_dedupe(jobs)), tuple(scenes))


def _dedupe(jobs: list[OrderJob]) -> list[OrderJob]:
    seen: dict[str, str] = {}
    out = []
    for j in jobs:
        if j.id in seen:
            j = dataclasses.replace(j, order=None, error=f"{j.where}: duplicate order id {j.id!r} (first at {seen[j.id]})")
        else:
            seen[j.id] = j.where
        out.append(j)
    return out


def check_order_id(oid: str, where: str) -> str:
    """An id names the order's output folder: letters, digits, '.', '_', '-', at most 128."""
    if not _ID_RE.fullmatch(oid) or oid.lower() in RESERVED_IDS:
        raise InputError(f"order id {oid!r} must be 1-128 of A-Z a-z 0-9 . _ - starting with a letter or digit "
                         f"(it names the output folder)", where=where)
    return oid


# ---- tables ---------------------------------------------------------------------------------
def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read: {err.__class__.__name__}", where=str(path)) from None


def _check_columns(cols: Iterable[str], where: str) -> None:
    unknown = [c for c in cols if c not in COLUMNS]
    if unknown:
        raise InputError(f"unknown column {unknown[0]!r} (known: {', '.join(COLUMNS)})", where=where)
    if "id" not in cols:
        raise InputError("the table needs an 'id' column", where=where)


def _csv_rows(path: Path) -> list[tuple[str, dict[str, Any]]]:
    """Rows of a CSV table as (where, {column: cell}); lines whose first cell starts with '#' are comments."""
    reader = csv.reader(_read_text(path).splitlines(keepends=True))
    header: list[str] | None = None
    rows = []
    try:
        for cells in reader:
            if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
                continue
            if header is None:
                header = [c.strip() for c in cells]
                if len(set(header)) != len(header):
                    raise InputError("repeated column in the header", where=f"{path}:{reader.line_num}")
                _check_columns(header, f"{path}:{reader.line_num}")
                continue
            where = f"{path}:{reader.line_num}"
            if len(cells) != len(header):
                rows.append((where, {"id": cells[0].strip() if cells else "",
                                     "__error__": f"{len(cells)} cells, the header has {len(header)}"}))
                continue
            rows.append((where, {k: v.strip() for k, v in zip(header, cells)}))
    except csv.Error as err:
        raise InputError(f"CSV syntax error: {err}", where=f"{path}:{reader.line_num}") from None
    if header is None:
        raise InputError("empty table: no header row", where=str(path))
    return rows


def _json_rows(path: Path) -> list[tuple[str, dict[str, Any]]]:
    """A JSON array of objects, or {"orders": [...]}; null means "the base order's value"."""
    text = _read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"JSON syntax error: {err.msg}", where=f"{path}:{err.lineno}:{err.colno}") from None
    if isinstance(data, dict) and set(data) == {"orders"}:
        data = data["orders"]
    if not isinstance(data, list):
        raise InputError('expected an array of order objects or {"orders": [...]}', where=str(path))
    rows = []
    for i, r in enumerate(data):
        where = f"{path}: orders[{i}]"
        if not isinstance(r, dict):
            rows.append((where, {"id": "", "__error__": "expected an object"}))
            continue
        unknown = [k for k in r if k not in COLUMNS]
        if unknown:
            rows.append((where, {"id": r.get("id", ""), "__error__": f"unknown field {unknown[0]!r} "
                                 f"(known: {', '.join(COLUMNS)})"}))
            continue
        rows.append((where, {k: v for k, v in r.items() if v is not None}))
    return rows


def _row_id(row: dict[str, Any], where: str) -> str:
    oid = row.get("id", "")
    if isinstance(oid, bool) or not isinstance(oid, (str, int)):
        raise InputError(f"id: expected a string, got {oid!r}", where=where)
    oid = str(oid).strip()
    if not oid:
        raise InputError("id: missing (every order needs an id; it names the output folder)", where=where)
    return check_order_id(oid, where)


def _fallback_id(row: dict[str, Any], where: str) -> str:
    """An id for reporting a row whose own id is unusable: the id if valid, else 'row-<line>'."""
    try:
        return _row_id(row, where)
    except InputError:
        tail = re.sub(r"[^0-9]+", "-", where.rsplit(":", 1)[-1]).strip("-") or "0"
        return f"row-{tail}"


def _num(row: dict[str, Any], key: str, default: float | None) -> float | None:
    if key not in row or row[key] == "":
        return default
    v = row[key]
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise ValueError(f"{key}: expected a number, got {row[key]!r}") from None
    elif isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{key}: expected a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{key}: expected a finite number, got {row[key]!r}")
    if key in _RANGES:
        lo, hi, strict = _RANGES[key]
        if (v <= lo if strict else v < lo) or v > hi:
            raise ValueError(f"{key}: must be {'>' if strict else '>='} {lo:g} and <= {hi:g}, got {v:g}")
    return v


def _pad(row: dict[str, Any], label: str, base: Pad, frame: LocalFrame) -> Pad:
    x, y = _num(row, f"{label}_x_m", None), _num(row, f"{label}_y_m", None)
    lat, lon = _num(row, f"{label}_lat", None), _num(row, f"{label}_lon", None)
    h = _num(row, f"{label}_height_m", base.height_m)
    if (x is None) != (y is None):
        raise ValueError(f"{label}: give both {label}_x_m and {label}_y_m")
    if (lat is None) != (lon is None):
        raise ValueError(f"{label}: give both {label}_lat and {label}_lon")
    if x is not None and lat is not None:
        raise ValueError(f"{label}: give {label}_x_m/_y_m or {label}_lat/_lon, not both")
    if lat is not None:
        try:
            check_latlon(lat, lon)
        except InputError as err:
            raise ValueError(f"{label}_lat/_lon: {err.message}") from None
        x, y = (float(c) for c in frame.to_local(lat, lon))
    if x is None:
        x, y = base.x_m, base.y_m
    return Pad(float(x), float(y), float(h))


def _vehicle(row: dict[str, Any], base: Vehicle, table_dir: Path, cache: dict, where: str) -> Vehicle:
    from ..vehicles import load_vehicle

    name = row.get("vehicle", "")
    if not isinstance(name, str):
        raise ValueError(f"vehicle: expected a preset name or a vehicle .toml path, got {name!r}")
    cap = _num(row, "battery_wh", None)
    key = (name, "" if cap is None else repr(cap))
    if key not in cache:
        v = base if not name else load_vehicle(name, base_dir=table_dir, where=f"{where}: vehicle")
        if cap is not None:
            v = dataclasses.replace(v, battery=v.battery.replace(capacity_wh=cap))
        cache[key] = v
    return cache[key]


def _base_has_default_area(base: Scenario) -> bool:
    """True when the base order gave no [flight_area]: each row then gets its own default area
    (pickup/drop-off box + 300 m) as a TOML order would."""
    try:
        with open(base.source, "rb") as f:
            return "flight_area" not in tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return False


def _row_job(row: dict[str, Any], where: str, base: Scenario, default_area: bool, table_dir: Path,
             vehicles: dict) -> OrderJob:
    """Parse one row. The whole-scenario checks (pads clear of buildings, inside the area, under
    the ceiling: scenario.validate_scenario) run on the worker, in parallel: they cost
    O(buildings) per order, too much for one coordinating process over a city and a day."""
    oid = _fallback_id(row, where)
    try:
        if "__error__" in row:
            raise ValueError(row["__error__"])
        oid = _row_id(row, where)
        o = base.order
        pickup = _pad(row, "pickup", o.pickup, base.frame)
        dropoff = _pad(row, "dropoff", o.dropoff, base.frame)
        order = dataclasses.replace(
            o, id=oid, pickup=pickup, dropoff=dropoff,
            payload_kg=_num(row, "payload_kg", o.payload_kg),
            mission_time_s=_num(row, "mission_time_s", o.mission_time_s),
            vehicle=_vehicle(row, o.vehicle, table_dir, vehicles, where),
        )
        area = base.flight_area
        if default_area:
            m = _DEFAULT_AREA_MARGIN_M
            xs, ys = (pickup.x_m, dropoff.x_m), (pickup.y_m, dropoff.y_m)
            area = box(min(xs) - m, min(ys) - m, max(xs) + m, max(ys) + m)
    except InputError as err:
        return OrderJob(id=oid, where=where, error=str(err))
    except ValueError as err:  # a cell's message, located here
        return OrderJob(id=oid, where=where, error=f"{where}: {err}")
    return OrderJob(id=oid, where=where, order=order, flight_area=area, scene=0, name=oid,
                    description=base.description, source=where,
                    flight_area_stated=not default_area and base.flight_area_stated)


def _toml_job(path: Path, buildings: str | Path | None, scenes: list[Scene]) -> OrderJob:
    from ..scenario.order import load_order

    where = str(path)
    try:
        sc = load_order(path, buildings=buildings)
        oid = check_order_id(sc.order.id, where)
    except GroundPlannerError as err:
        return OrderJob(id=_fallback_id({"id": path.stem}, where), where=where, error=str(err))
    scene = Scene.of(sc)
    for i, s in enumerate(scenes):
        if s.fingerprint == scene.fingerprint:
            break
    else:
        scenes.append(scene)
        i = len(scenes) - 1
    return OrderJob(id=oid, where=where, order=sc.order, flight_area=sc.flight_area, scene=i, name=sc.name,
                    description=sc.description, source=sc.source, inputs=sc.inputs,
                    flight_area_stated=sc.flight_area_stated)
