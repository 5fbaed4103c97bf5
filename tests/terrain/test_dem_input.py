"""Terrain input: DEMs in a UTM CRS and in EPSG:4326, coverage and nodata, the ground function."""

import numpy as np
import pytest
import shapely

from groundplanner.errors import InputError
from groundplanner.scenario import load_order

from .dem import BASE_M, hill, slope, write_dem, write_order

AREA = (-200.0, -300.0, 1700.0, 300.0)


@pytest.mark.parametrize("crs", ["utm", "wgs84"])
def test_hill_heights_in_both_crs(tmp_path, crs):
    write_dem(tmp_path / "dem.tif", hill(), crs=crs, cell_m=20.0)
    sc = load_order(write_order(tmp_path, area=AREA))
    assert sc.terrain is not None
    top = float(sc.ground_amsl_m(750.0, 0.0))
    assert BASE_M + 59.0 <= top <= BASE_M + 60.0
    # far from the hill: the base, and local z is height above the origin's elevation
    assert float(sc.ground_m(-150.0, 250.0)) == pytest.approx(0.0, abs=0.5)
    x = np.array([0.0, 750.0, 1500.0])
    g = sc.ground_amsl_m(x, np.zeros(3))
    assert g.shape == (3,) and g[1] > g[0] + 55
    # the highest cell a leg touches is the summit; one far from it is not
    assert sc.max_ground_m(shapely.LineString([(0, 0), (1500, 0)])) == pytest.approx(top - BASE_M, abs=1e-6)
    assert sc.max_ground_m(shapely.LineString([(0, 250), (100, 250)])) < 1.0
    # within 100 m of a point 100 m off the summit: the summit counts (whole cells, conservative)
    assert float(sc.max_ground_near_m(750.0, 100.0, 100.0)) == pytest.approx(top - BASE_M, abs=1e-6)
    assert any(f.role == "terrain" for f in sc.inputs)


def test_slope_roof_is_highest_ground_under_footprint_plus_height(tmp_path):
    write_dem(tmp_path / "dem.tif", slope(0.05), cell_m=10.0)
    ring = [(400, -20), (460, -20), (460, 20), (400, 20), (400, -20)]
    sc = load_order(write_order(tmp_path, area=AREA, buildings=[("b1", ring, 12.0)]))
    b = sc.buildings[0]
    # ground rises 0.05 per metre: the footprint's high (east) edge, 460 m, is ~23 m up
    assert sc.roof_m(b) == pytest.approx(12.0 + 0.05 * 460, abs=0.6)
    assert sc.roof_m(b) >= 12.0 + 0.05 * 460 - 0.01 - 0.5


def test_origin_elevation_defaults_to_the_dem(tmp_path):
    write_dem(tmp_path / "dem.tif", slope(0.05, base_m=250.0), cell_m=10.0)
    sc = load_order(write_order(tmp_path, area=AREA, origin_elev=None))
    assert sc.frame.ground_elevation_m == pytest.approx(250.0, abs=0.5)
    assert float(sc.ground_m(0.0, 0.0)) == pytest.approx(0.0, abs=1e-9)


def test_no_dem_is_flat_ground(tmp_path):
    sc = load_order(write_order(tmp_path, terrain=None, area=AREA))
    assert sc.terrain is None
    assert float(sc.ground_amsl_m(750.0, 0.0)) == BASE_M
    assert sc.max_ground_m(shapely.LineString([(0, 0), (1500, 0)])) == 0.0


def test_dem_not_covering_the_area_names_the_place(tmp_path):
    write_dem(tmp_path / "dem.tif", hill(), bounds_m=(-500.0, -600.0, 1000.0, 600.0))
    with pytest.raises(InputError) as ei:
        load_order(write_order(tmp_path, area=AREA))
    msg = str(ei.value)
    assert "does not cover the flight area" in msg and "dem.tif" in msg and "lat " in msg
    x = float(msg.split(" x ")[1].split()[0])
    assert x > 950.0  # the place named is in the uncovered east


def test_dem_nodata_in_area_names_the_place(tmp_path):
    write_dem(tmp_path / "dem.tif", hill(), nodata_box=(1200.0, -50.0, 1260.0, 50.0))
    with pytest.raises(InputError) as ei:
        load_order(write_order(tmp_path, area=AREA))
    msg = str(ei.value)
    assert "no data" in msg
    x, y = float(msg.split(" x ")[1].split()[0]), float(msg.split(" y ")[1].split()[0])
    assert 1170 <= x <= 1290 and -80 <= y <= 80


def test_ellipsoidal_dem_without_geoid_is_refused(tmp_path):
    write_dem(tmp_path / "dem.tif", hill())
    with pytest.raises(InputError, match="geoid_grid"):
        load_order(write_order(tmp_path, area=AREA, extra='terrain_datum = "ellipsoid"'))


def test_ellipsoidal_dem_with_geoid_grid(tmp_path):
    write_dem(tmp_path / "dem.tif", hill(base_m=BASE_M + 48.0))
    write_dem(tmp_path / "geoid.tif", lambda x, y: np.full(np.shape(x), 48.0), crs="wgs84", cell_m=200.0,
              bounds_m=(-1000.0, -1000.0, 2500.0, 1000.0))
    sc = load_order(write_order(tmp_path, area=AREA,
                                extra='terrain_datum = "ellipsoid"\ngeoid_grid = "geoid.tif"'))
    assert float(sc.ground_amsl_m(-150.0, 250.0)) == pytest.approx(BASE_M, abs=0.5)


def test_unreadable_dem_is_input_error(tmp_path):
    (tmp_path / "dem.tif").write_text("not a raster")
    with pytest.raises(InputError, match="cannot read the terrain model"):
        load_order(write_order(tmp_path, area=AREA))


@pytest.mark.parametrize("crs", ["utm", "wgs84"])
def test_highest_cell_within_radius_matches_brute_force(tmp_path, crs):
    """max_ground_near_m against shapely distances to every cell outline (reprojected corners):
    never lower (the check relies on it), and no more than a metre's reach higher."""
    from pyproj import Transformer

    rng = np.random.default_rng(3)
    write_dem(tmp_path / "dem.tif", lambda x, y: BASE_M + 40 * np.sin(x / 37.0) * np.cos(y / 23.0),
              crs=crs, cell_m=15.0, bounds_m=(-400.0, -400.0, 400.0, 400.0))
    sc = load_order(write_order(tmp_path, pickup=(0.0, 0.0), dropoff=(100.0, 0.0), area=(-150, -150, 150, 150)))
    ter = sc.terrain
    inv = Transformer.from_crs(ter._to_dem.target_crs, ter._to_dem.source_crs, always_xy=True)
    rows, cols = ter.heights_m.shape
    t = ter.transform
    cells, hs = [], []
    for r in range(rows):
        for c in range(cols):
            cc = np.array([c, c + 1, c + 1, c]); rr = np.array([r, r, r + 1, r + 1])
            X, Y = t.a * cc + t.c, t.e * rr + t.f
            cells.append(shapely.Polygon(np.column_stack(inv.transform(X, Y))))
            hs.append(ter.heights_m[r, c])
    cells, hs = np.array(cells, dtype=object), np.array(hs)
    x, y = rng.uniform(-120, 120, 60), rng.uniform(-120, 120, 60)
    for radius in (0.0, 5.0, 22.0):
        fast = np.asarray(sc.max_ground_near_m(x, y, radius)) + BASE_M
        for k in range(len(x)):
            d = shapely.distance(cells, shapely.Point(x[k], y[k]))
            exact = hs[d <= radius + 1e-6].max()
            reach = hs[d <= radius + 1.0].max()
            assert exact - 1e-9 <= fast[k] <= reach + 1e-9, (radius, x[k], y[k])


def test_srtm_hgt_tile(tmp_path):
    """An SRTM3 tile (1201 x 1201 int16, N47E008.hgt) read by GDAL's SRTMHGT driver."""
    import rasterio
    import rasterio.shutil
    from rasterio.transform import Affine

    from groundplanner.frame import LocalFrame

    n, step = 1201, 1.0 / 1200
    frame = LocalFrame(47.0, 8.0, 0.0)
    # cell centres on whole arc-seconds from 47 N / 8 E (.hgt: the edge rows overlap the neighbours)
    lon = 8.0 + step * np.arange(n)
    lat = 48.0 - step * np.arange(n)
    LON, LAT = np.meshgrid(lon, lat)
    sub = (LAT < 47.02) & (LON < 8.03)      # only the corner near the origin matters here
    z = np.full((n, n), 400, dtype=np.int16)
    x, y = frame.to_local(LAT[sub], LON[sub])
    z[sub] = np.round(hill(60.0)(np.asarray(x), np.asarray(y))).astype(np.int16)
    tif = tmp_path / "t.tif"
    with rasterio.open(tif, "w", driver="GTiff", width=n, height=n, count=1, dtype="int16", crs="EPSG:4326",
                       transform=Affine(step, 0, 8.0 - step / 2, 0, -step, 48.0 + step / 2), nodata=-32768) as ds:
        ds.write(z, 1)
    rasterio.shutil.copy(tif, tmp_path / "N47E008.hgt", driver="SRTMHGT")
    sc = load_order(write_order(tmp_path, terrain="N47E008.hgt", area=(5.0, 50.0, 1700.0, 300.0),
                                pickup=(10.0, 100.0), dropoff=(1500.0, 100.0)))
    assert sc.terrain.heights_m.shape[0] < 100           # a window, not the whole tile
    assert float(sc.ground_amsl_m(750.0, 100.0)) == pytest.approx(400 + 60 * np.exp(-100**2 / (2 * 150**2)), abs=3.0)
    with pytest.raises(InputError, match="does not cover"):
        load_order(write_order(tmp_path, terrain="N47E008.hgt", pickup=(0.0, -500.0), dropoff=(100.0, -400.0),
                               area=(-200.0, -700.0, 300.0, -300.0)))


def test_origin_elevation_differing_from_the_dem_warns(tmp_path, caplog):
    write_dem(tmp_path / "dem.tif", slope(0.05, base_m=250.0), cell_m=10.0)
    with caplog.at_level("WARNING"):
        sc = load_order(write_order(tmp_path, area=AREA, origin_elev=240.0))
    assert "differs from the terrain model at the origin" in caplog.text
    # z = 0 is 240 m AMSL; the ground at the origin is 10 m above it
    assert float(sc.ground_m(0.0, 0.0)) == pytest.approx(10.0, abs=0.5)
    assert sc.pad_z_m(sc.order.pickup) == pytest.approx(10.0, abs=0.5)
