"""Writes missions/terrain-sloped-city/dem.tif: the synthetic ground of the bundled sloped city.

Ground (m AMSL) at local x, y (metres east / north of the order's origin, lat 47.0, lon 8.0):
    h(x, y) = 400 + 0.03 x + 50 exp(-(x - 800)^2 / (2 * 120^2))
a 3 % slope rising east with a 50 m ridge running north-south at x = 800 m. Cells: 30 m in
UTM zone 32N (EPSG:32632), 60 x 60, int16 whole metres, deflate-compressed (a few KB).
Usage: python examples/make_terrain_sloped_city.py [OUT.tif]  (default: the bundled mission's dem.tif)
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import rasterio
from pyproj import CRS, Transformer
from rasterio.transform import Affine

LAT0, LON0 = 47.0, 8.0
CELL_M, N = 30.0, 60
X0_M, Y0_M = -300.0, -900.0   # local south-west corner of the grid


def ground_m(x, y):
    return 400.0 + 0.03 * x + 50.0 * np.exp(-((x - 800.0) ** 2) / (2 * 120.0 ** 2))


BUNDLED = Path(__file__).resolve().parents[1] / "missions" / "terrain-sloped-city" / "dem.tif"


def main(out: Path = BUNDLED) -> None:
    local = CRS.from_proj4(f"+proj=aeqd +lat_0={LAT0} +lon_0={LON0} +ellps=WGS84 +units=m")
    utm = CRS.from_epsg(32632)
    fwd = Transformer.from_crs(local, utm, always_xy=True)
    inv = Transformer.from_crs(utm, local, always_xy=True)
    ex, ny = fwd.transform(X0_M, Y0_M + N * CELL_M)
    west, north = math.floor(ex / CELL_M) * CELL_M, math.ceil(ny / CELL_M) * CELL_M
    cc, rr = np.meshgrid(np.arange(N) + 0.5, np.arange(N) + 0.5)
    lx, ly = inv.transform(west + CELL_M * cc, north - CELL_M * rr)
    z = np.round(ground_m(np.asarray(lx), np.asarray(ly))).astype(np.int16)
    with rasterio.open(out, "w", driver="GTiff", width=N, height=N, count=1, dtype="int16", crs=utm,
                       transform=Affine(CELL_M, 0.0, west, 0.0, -CELL_M, north), nodata=-32768,
                       compress="deflate") as ds:
        ds.write(z, 1)
    print(f"wrote {out} ({out.stat().st_size} bytes), ground {z.min()}..{z.max()} m AMSL")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else BUNDLED)
