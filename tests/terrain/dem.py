"""DEMs the tests write: synthetic ground h(x, y) (local metres -> m AMSL) as GeoTIFFs in a UTM CRS
or in EPSG:4326, and order files that use them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import rasterio
from pyproj import CRS, Transformer
from rasterio.transform import Affine

from groundplanner.frame import LocalFrame

LAT0, LON0 = 47.0, 8.0
BASE_M = 400.0


def hill(height_m=60.0, x0_m=750.0, y0_m=0.0, sigma_m=150.0, base_m=BASE_M):
    return lambda x, y: base_m + height_m * np.exp(-((x - x0_m) ** 2 + (y - y0_m) ** 2) / (2 * sigma_m ** 2))


def slope(grade=0.02, base_m=BASE_M):
    return lambda x, y: base_m + grade * x


def write_dem(path: Path, h, *, bounds_m=(-500.0, -600.0, 2000.0, 600.0), cell_m=20.0, crs="utm",
              nodata_box=None, dtype="float32", lat0=LAT0, lon0=LON0) -> Path:
    """Write ground h over local bounds (xmin, ymin, xmax, ymax) to a GeoTIFF; nodata_box (local
    xmin, ymin, xmax, ymax) is written as nodata."""
    frame = LocalFrame(lat0, lon0, 0.0)
    local = CRS.from_proj4(f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +ellps=WGS84 +units=m")
    if crs == "utm":
        zone = int((lon0 + 180) // 6) + 1
        dem_crs = CRS.from_epsg((32600 if lat0 >= 0 else 32700) + zone)
        step_x = step_y = cell_m
    else:
        dem_crs = CRS.from_epsg(4326)
        step_y = cell_m / 111_320.0
        step_x = cell_m / (111_320.0 * math.cos(math.radians(lat0)))
    to_dem = Transformer.from_crs(local, dem_crs, always_xy=True)
    xmin, ymin, xmax, ymax = bounds_m
    cx, cy = to_dem.transform([xmin, xmax, xmin, xmax], [ymin, ymin, ymax, ymax])
    X0, X1, Y0, Y1 = min(cx), max(cx), min(cy), max(cy)
    cols = int(math.ceil((X1 - X0) / step_x))
    rows = int(math.ceil((Y1 - Y0) / step_y))
    transform = Affine(step_x, 0.0, X0, 0.0, -step_y, Y1)
    cc, rr = np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5)
    X, Y = X0 + step_x * cc, Y1 - step_y * rr
    lx, ly = Transformer.from_crs(dem_crs, local, always_xy=True).transform(X, Y)
    z = np.asarray(h(np.asarray(lx), np.asarray(ly)), dtype=float)
    nodata = -32768.0
    if nodata_box is not None:
        a, b, c, d = nodata_box
        z[(lx >= a) & (lx <= c) & (ly >= b) & (ly <= d)] = nodata
    with rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=1, dtype=dtype,
                       crs=dem_crs, transform=transform, nodata=nodata) as ds:
        ds.write(z.astype(dtype), 1)
    del frame
    return path


def write_order(folder: Path, *, terrain: str | None = "dem.tif", pickup=(0.0, 0.0), dropoff=(1500.0, 0.0),
                extra: str = "", origin_elev: float | None = BASE_M, buildings=None, area=None,
                clearance_v_m=10.0, clearance_h_m=5.0, vehicle="wu2025-multirotor") -> Path:
    """An order in folder (buildings.geojson beside it, local coordinates) flying pickup -> dropoff."""
    if buildings is None:   # one small house off the route (a buildings file may not be empty)
        buildings = [("house", [(100, 200), (120, 200), (120, 220), (100, 220), (100, 200)], 8.0)]
    feats = [{"type": "Feature", "id": bid, "properties": {"height": hgt},
              "geometry": {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}}
             for bid, ring, hgt in buildings]
    (folder / "buildings.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    lines = ['id = "terrain-test"', f'vehicle = "{vehicle}"', 'buildings = "buildings.geojson"',
             'buildings_crs = "local"']
    if terrain is not None:
        lines.append(f'terrain = "{terrain}"')
    lines += [extra, "[origin]", f"lat = {LAT0}", f"lon = {LON0}"]
    if origin_elev is not None:
        lines.append(f"ground_elevation_m = {origin_elev}")
    lines += ["[pickup]", f"x_m = {pickup[0]}", f"y_m = {pickup[1]}",
              "[dropoff]", f"x_m = {dropoff[0]}", f"y_m = {dropoff[1]}"]
    if area is not None:
        lines += ["[flight_area]", f"rectangle = [[{area[0]}, {area[1]}], [{area[2]}, {area[3]}]]"]
    lines += ["[clearance]", f"horizontal_m = {clearance_h_m}", f"vertical_m = {clearance_v_m}"]
    p = folder / "order.toml"
    p.write_text("\n".join(lines) + "\n")
    return p
